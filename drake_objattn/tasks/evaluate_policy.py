"""`objattn evaluate`: pour success of a trained policy, closed loop, per mug.

The mug stands at placements of an evaluation split (tasks/pour/conditions:
"heldout" for design and tuning, "test" for the paper table alone), drawn
uniformly over the whole pouring region from the split's own seed; each row
records how far that is from the nearest training position of the policy.
Each rollout is tasks/rollout.py's; success = more almonds in the mug than
spilled (tasks/pour/success.py). A sweep scenario is handed to
tasks/evaluate_sweep.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_objattn.tasks.rollout import RolloutJob, run_rollout_job
from drake_objattn.tasks.scenario_checks import check_pour_scenario
from drake_objattn.tasks.success_cells import mean_of, success_cell, summary


def evaluate_policy(policy_path, scenario, *, mugs=None, positions: int = 8, attention=None,
                    replay_dir=None, overlay=None, progress: bool = True,
                    workers: int = 1, hold_below: float | None = None,
                    redraw_layout: bool = False, first_position: int = 0,
                    training_layouts: bool = False, split: str = "heldout") -> dict:
    """Success per mug preset over `positions` held-out mug positions.

    `split`: "heldout" (the default, for design, tuning and checkpoints) or
    "test" (the paper table's own placements, drawn from a seed stream no
    other command uses: tasks/pour/conditions.TEST_STREAM).

    `first_position`: evaluate positions first_position .. first_position +
    positions - 1 of the same held-out draw (the draw's first n positions do
    not depend on how many follow), e.g. layouts the paper table does not
    use (it takes 0..15), to rank checkpoints without choosing on its cells.

    `mugs`: mug presets that replace the scenario's target mug in turn; None
    or empty = the scenario's own target: a mug's `variant` preset, or a
    container mesh, whose rows ("mug") and cell are keyed by its name.

    `replay_dir`: a Meshcat HTML replay of the first rollout of each mug.
    `overlay`: a PNG of the first rollout's first frame with the proposals
    (blue) and the attention (red); it is also drawn into that replay.
    `workers`: rollouts run in that many processes (executor.map_jobs); the
    rows do not depend on it.
    `redraw_layout`: each position's scene also draws the other objects
    (distractor mugs, clutter) afresh, from its own seed (`layout_seed`,
    recorded in the row); otherwise they keep the scenario's one layout.
    `training_layouts` (sweep only): the policy's own GPS training layouts
    instead of held-out ones, to tell what the policy fails to learn from
    what it fails to generalise."""
    from tqdm import tqdm

    from drake_objattn.tasks.pour.conditions import (
        LAYOUT_STREAMS,
        condition_scenario,
        heldout_positions,
        layout_seed,
        nearest_distance_m,
        split_stream,
        target_container,
    )
    from drake_objattn.world import shapes

    stream = split_stream(split)  # a bad --split fails first
    if int(positions) != positions or positions < 1:
        raise ValueError(f"--positions {positions!r} must be a positive integer")
    if int(first_position) != first_position or first_position < 0:
        raise ValueError(f"--first_position {first_position!r} must be a non-negative integer")
    first_position = int(first_position)
    if scenario.task == "sweep":
        if mugs:
            raise ValueError(f"--mugs {','.join(mugs)}: a sweep scenario has no mug; leave "
                             "--mugs out")
        from drake_objattn.tasks.evaluate_sweep import evaluate_sweep

        return evaluate_sweep(policy_path, scenario, positions=positions, attention=attention,
                              replay_dir=replay_dir, overlay=overlay, progress=progress,
                              workers=workers, hold_below=hold_below,
                              first_position=first_position, training_layouts=training_layouts,
                              split=split, redraw_layout=redraw_layout)
    if training_layouts:
        raise ValueError("--training_layouts: only the sweep evaluates on its training layouts; "
                         "leave it out for a pour scenario")
    check_pour_scenario(scenario)
    target = target_container(scenario)
    if not mugs and target.kind == "mug":
        labels = {target.variant: target.variant}  # its own preset (its `variant`)
    elif not mugs:
        labels = {target.name: None}  # a container mesh, keyed by its name
    elif target.kind != "mug":
        raise ValueError(f"--mugs {','.join(mugs)}: the scenario's target {target.name!r} is a "
                         f"{target.kind}, not a mug; leave --mugs out to evaluate it")
    else:
        unknown = [m for m in mugs if m not in shapes.MUG_PRESETS]
        if unknown:
            raise ValueError(f"unknown mug(s) {unknown!r}; choose from "
                             f"{', '.join(shapes.MUG_PRESETS)}")
        labels = {m: m for m in mugs}
    mugs = list(labels)
    from drake_objattn.executor import map_jobs
    from drake_objattn.tasks.loaded_policy import load_policy_for  # torch: after the cheap checks

    # every file check, once; the workers load their own perception
    loaded = load_policy_for(policy_path, scenario, attention, with_perception=workers == 1)
    policy, attention = loaded.policy, loaded.attention_path
    spots = heldout_positions(scenario, first_position + positions,
                              split=split)[first_position:]
    trained_at = [c["mug_xy_yaw"] for c in policy.extra.get("gps", {}).get("conditions", [])]
    nearest = [nearest_distance_m(spot, trained_at) for spot in spots]

    def episode(spot, k, mug):
        out = condition_scenario(scenario, spot, mug_variant=labels[mug])
        if redraw_layout:
            out.random_seed = layout_seed(scenario.random_seed, first_position + k, split)
        return out

    jobs = [RolloutJob(
        policy=str(policy_path), attention=attention,
        scenario=episode(spot, k, mug), mug=mug,
        position=first_position + k,
        mug_xy_yaw=tuple(spot),
        nearest_training_mm=None if nearest[k] is None else round(1000 * nearest[k], 1),
        replay=(str(Path(replay_dir) / f"pour_{mug}.html")
                if replay_dir is not None and k == 0 else None),
        overlay=str(overlay) if overlay is not None and m == 0 and k == 0 else None)
        for m, mug in enumerate(mugs) for k, spot in enumerate(spots)]
    bar = tqdm(total=len(jobs), desc="evaluate", unit="rollout", disable=not progress)
    # a worker runs one mug's rollouts in turn, on the diagram it built for the mug
    rows = map_jobs(run_rollout_job, jobs, workers=workers, on_done=lambda _: bar.update(1),
                    groups=[job.mug for job in jobs])
    bar.close()
    from drake_objattn import executor

    failed = executor.failures(rows)  # jobs whose worker died twice: reported, left out
    rows = [r for r in rows if not isinstance(r, executor.JobFailure)]
    per_mug = {mug: round(float(np.mean([r["success"] for r in rows if r["mug"] == mug])), 4)
               for mug in mugs}
    cells = {mug: success_cell([r for r in rows if r["mug"] == mug]) for mug in mugs}
    return {
        "benchmark": "evaluate_policy", "policy": str(policy_path),
        "no_vision": policy.config.num_vectors == 0 and not policy.config.raw_pixels,
        "raw_pixels": policy.config.raw_pixels, "attention": None if attention is None
        else str(attention), "positions": len(spots), "first_position": first_position,
        "split": split, "position_seed": [int(scenario.random_seed), stream],
        "redraw_layout": bool(redraw_layout),
        "layout_seed": ([int(scenario.random_seed), LAYOUT_STREAMS[split], "position"]
                        if redraw_layout else int(scenario.random_seed)),
        "nearest_training_mm": summary([n for n in nearest if n is not None], 1000.0),
        "success": per_mug,
        "success_overall": round(float(np.mean([r["success"] for r in rows])), 4),
        "cells": cells,
        "almonds_in_mug_mean": mean_of(rows, "in_mug"),
        "almonds_spilled_mean": mean_of(rows, "spilled"),
        "almonds_in_bottle_mean": mean_of(rows, "in_bottle"),
        "realtime_factor_mean": mean_of(rows, "realtime_factor", 3),
        "diverged": sum(bool(r.get("diverged")) for r in rows),
        "overlay": None if overlay is None or attention is None else str(overlay),
        **executor.describe(workers),
        "failed_jobs": failed,
        "rollouts": rows,
    }

