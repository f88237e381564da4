"""`objattn evaluate` of a sweep policy: the orange swept into the dustpan,
closed loop, at the layouts of an evaluation split (or the policy's own GPS
training layouts), with the attention judged at every frame the policy reads
(tasks/rollout.attention_along_rollout)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_objattn.tasks.rollout import RolloutJob, attention_frames_cell, run_rollout_job
from drake_objattn.tasks.scenario_checks import check_sweep_scenario
from drake_objattn.tasks.success_cells import success_cell, summary


def sweep_episode(scenario, poses: dict, position: int, *, split: str = "heldout",
                  redraw_layout: bool = False):
    """Evaluation layout `position`'s scenario and its fruit's variant: the
    fruit and the dustpan fixed at `poses`; a fruit with `variant_choices`
    gets one drawn from the layout's own seed (`layout_seed`); with
    `redraw_layout` the other objects are drawn from that seed too."""
    from drake_objattn.tasks.pour.conditions import layout_seed
    from drake_objattn.tasks.sweep.conditions import sweep_scenario
    from drake_objattn.tasks.sweep.success import sweep_objects

    out = sweep_scenario(scenario, poses)
    seed = layout_seed(scenario.random_seed, position, split)
    if redraw_layout:
        out.random_seed = seed
    fruit, _ = sweep_objects(out)
    placed = next(p for p in out.objects if p.name == fruit)
    if placed.variant_choices:
        choices = placed.variant_choices
        placed.variant = str(choices[np.random.default_rng(seed).integers(len(choices))])
        placed.variant_choices = []
    return out, placed.variant


def evaluate_sweep(policy_path, scenario, *, positions: int = 16, attention=None,
                   replay_dir=None, overlay=None, progress: bool = True, workers: int = 1,
                   hold_below: float | None = None, first_position: int = 0,
                   training_layouts: bool = False, split: str = "heldout",
                   redraw_layout: bool = False) -> dict:
    """Sweep success of a policy at `positions` held-out layouts (orange and
    dustpan each uniform over its region from its own seed,
    tasks/sweep/conditions.heldout_poses), closed loop with the orange
    rolling under real contact; success = the orange's centre ends inside
    the dustpan, behind its lip (tasks/sweep/success.py). One cell per fruit
    variant: a fruit with `variant_choices` (lemon or lime) gets one drawn
    for each layout from the layout's own seed (`layout_seed`), so that the
    variants do not depend on how many layouts follow. `redraw_layout`: each
    layout's scene also draws the other objects (distractors) afresh from
    that seed; otherwise they keep the scenario's one layout. `hold_below`: the nu hold (None: the default the
    policy was trained with; 0: none). `first_position`: as evaluate_policy's.
    `training_layouts`: the layouts of the policy's GPS conditions (as its
    file records them, first_position on) instead of held-out ones. `split`:
    as evaluate_policy's."""
    from tqdm import tqdm

    from drake_objattn import executor
    from drake_objattn.tasks.loaded_policy import load_policy_for
    from drake_objattn.tasks.pour.conditions import LAYOUT_STREAMS, split_stream
    from drake_objattn.tasks.sweep.conditions import (
        flat_pose,
        heldout_poses,
        training_poses,
    )
    from drake_objattn.tasks.sweep.success import sweep_objects

    stream = split_stream(split)
    check_sweep_scenario(scenario)
    fruit, _ = sweep_objects(scenario)
    # every file check, once; the workers load their own perception
    loaded = load_policy_for(policy_path, scenario, attention, with_perception=workers == 1)
    policy, attention = loaded.policy, loaded.attention_path
    trained_poses = training_poses(policy, scenario)
    trained = [flat_pose(poses, scenario) for poses in trained_poses]
    if training_layouts:
        if first_position + positions > len(trained_poses):
            raise ValueError(f"--training_layouts: {policy_path} records {len(trained_poses)} "
                             f"GPS training layout(s); --first_position {first_position} "
                             f"--positions {positions} asks for up to layout "
                             f"{first_position + positions - 1}")
        layouts = trained_poses[first_position:first_position + positions]
    else:
        layouts = heldout_poses(scenario, first_position + positions,
                                split=split)[first_position:]

    def nearest(row):
        if not trained:
            return None
        t = np.asarray(trained, float)[:, [0, 1, 3, 4]]
        return round(1000 * float(np.linalg.norm(t - np.asarray(row)[[0, 1, 3, 4]],
                                                 axis=1).min()), 1)

    episodes = [sweep_episode(scenario, poses, first_position + k, split=split,
                              redraw_layout=redraw_layout)
                for k, poses in enumerate(layouts)]
    jobs = [RolloutJob(
        policy=str(policy_path), attention=attention, scenario=sc,
        mug=label, position=first_position + k, mug_xy_yaw=tuple(flat_pose(poses, scenario)),
        nearest_training_mm=nearest(flat_pose(poses, scenario)),
        replay=(str(Path(replay_dir) / f"sweep_{label}.html")
                if replay_dir is not None and k == 0 else None),
        overlay=str(overlay) if overlay is not None and k == 0 else None,
        hold_below=hold_below)
        for k, (poses, (sc, label)) in enumerate(zip(layouts, episodes))]
    bar = tqdm(total=len(jobs), desc="evaluate sweep", unit="rollout", disable=not progress)
    rows = executor.map_jobs(run_rollout_job, jobs, workers=workers,
                             on_done=lambda _: bar.update(1))
    bar.close()
    failed = executor.failures(rows)
    rows = [r for r in rows if not isinstance(r, executor.JobFailure)]
    cell = success_cell(rows)
    frames = attention_frames_cell(rows)
    if frames is not None:
        cell["attention_frames"] = frames
    labels = list(dict.fromkeys(label for _, label in episodes))
    cells = {labels[0]: cell}
    if len(labels) > 1:  # one cell per variant, the whole beside them
        cells = {}
        for label in labels:
            mine = [r for r in rows if r["mug"] == label]
            cells[label] = success_cell(mine)
            mine_frames = attention_frames_cell(mine)
            if mine_frames is not None:
                cells[label]["attention_frames"] = mine_frames
    return {
        "benchmark": "evaluate_policy", "task": "sweep", "policy": str(policy_path),
        "no_vision": policy.config.num_vectors == 0,
        "attention": None if attention is None else str(attention),
        "hold_below": hold_below, "positions": len(layouts), "first_position": first_position,
        "layouts": "training" if training_layouts else "held_out",
        "split": None if training_layouts else split,
        "position_seed": (None if training_layouts
                          else [int(scenario.random_seed), stream, "per object"]),
        "nearest_training_mm": summary([j.nearest_training_mm for j in jobs
                                         if j.nearest_training_mm is not None]),
        "success": {name: round(c["k"] / max(c["n"], 1), 4) for name, c in cells.items()},
        "success_overall": round(cell["k"] / max(cell["n"], 1), 4),
        "cells": cells,
        **({"overall": cell} if len(cells) > 1 else {}),
        "layout_seed": ([int(scenario.random_seed), LAYOUT_STREAMS[split], "position"]
                        if redraw_layout else int(scenario.random_seed)),
        "behind_lip_m_median": (round(float(np.median([r["behind_lip_m"] for r in rows])), 4)
                                if rows else None),
        "realtime_factor_mean": (round(float(np.mean([r["realtime_factor"] for r in rows])), 3)
                                 if rows else None),
        "overlay": None if overlay is None or attention is None else str(overlay),
        **executor.describe(workers),
        "failed_jobs": failed,
        "rollouts": rows,
    }

