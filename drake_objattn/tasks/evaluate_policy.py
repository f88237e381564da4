"""`objattn evaluate`: pour success of a trained policy, closed loop.

Each rollout is the paper's loop in one Diagram (closed_loop.py): the head
camera at 10 Hz, RegionProposer, ObjectFeaturizer, the frozen TaskAttention
(nu latched on the first frame), the 4x80 PolicyMlp at 20 Hz, TorqueOutput,
and the PR2 with the bottle and its 8 simulated almonds. The mug stands at
held-out positions drawn uniformly over the whole pouring region from their
own seed (conditions.heldout_positions); each row records how far that is
from the nearest training position of the policy. After the 5 s horizon the
almonds are counted
(tasks/pour/success.py): success = more almonds in the mug than spilled.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np


def rollout(scenario, *, policy, attention_model, perception, meshcat=None,
            duration: float | None = None, hold_below: float | None = None) -> dict:
    """One closed-loop episode; returns the outcome (pour: almond counts;
    sweep: where the orange ended, tasks/sweep/success.py), timing and nu.
    `hold_below`: the sweep's nu hold (closed_loop.MakeClosedLoopDiagram)."""
    from pydrake.systems.analysis import Simulator

    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.tasks.pour.conditions import target_container
    from drake_objattn.tasks.pour.success import count_almonds
    from drake_objattn.timing import CONTROL_DT, HORIZON

    duration = HORIZON * CONTROL_DT if duration is None else float(duration)
    loop = MakeClosedLoopDiagram(scenario, perception=perception,
                                 attention_model=attention_model, policy=policy, meshcat=meshcat,
                                 hold_below=hold_below)
    station = loop.station
    simulator = Simulator(station.diagram)
    if meshcat is not None:
        from drake_objattn.replay_view import frame_on_object

        frame_on_object(meshcat, station.world, replay_focus(scenario))
        station.meshcat_visualizer.StartRecording(set_transforms_while_recording=True)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    context = simulator.get_context()
    plant_context = station.plant.GetMyContextFromRoot(context)
    extra = {}
    if scenario.task == "sweep":
        from drake_objattn.tasks.sweep.success import sweep_objects, sweep_outcome

        fruit, pan = sweep_objects(scenario)
        counts = sweep_outcome(station.plant, plant_context, station.world, fruit=fruit,
                               dustpan=pan)
    else:
        mug = target_container(scenario).name
        counts = count_almonds(station.plant, plant_context, station.world, mug_name=mug,
                               almond_radius=scenario.held.almond_radius)
        extra = {"received": counts.received(mug)} if counts.in_others else {}
    out = {**counts.as_dict(), **extra, "simulated_s": round(context.get_time(), 3),
           "wall_s": round(wall, 2), "realtime_factor": round(context.get_time() / wall, 3),
           "terminated": bool(station.diagram.GetOutputPort("policy.terminated").Eval(context)[0])}
    if loop.attention is not None:
        nu = station.diagram.GetOutputPort("attention.nu").Eval(context)
        out["nu"] = np.round(np.asarray(nu), 3).tolist()
    if meshcat is not None:
        station.meshcat_visualizer.StopRecording()
        station.meshcat_visualizer.PublishRecording()
    return out


def replay_focus(scenario) -> str:
    """The object a rollout's replay opens on: the pour's target container,
    the sweep's fruit (the object the first attention vector follows)."""
    from drake_objattn.tasks.pour.conditions import target_container

    if scenario.task == "sweep":
        from drake_objattn.tasks.sweep.success import sweep_objects

        return sweep_objects(scenario)[0]
    return target_container(scenario).name


@dataclasses.dataclass(frozen=True)
class RolloutJob:
    """One evaluation rollout, self-contained so that any worker can run it."""

    policy: str
    attention: str | None
    scenario: object  # the episode's Scenario (mug fixed)
    mug: str
    position: int
    mug_xy_yaw: tuple
    nearest_training_mm: float | None = None  # to the policy's training positions
    replay: str | None = None  # write a Meshcat replay here
    overlay: str | None = None  # write the first frame's attention overlay here
    hold_below: float | None = None  # the sweep's nu hold (None: its default)


_MODELS: dict = {}


def _models(policy_path, attention_path, policy=None):
    """(policy, attention model, perception), loaded once per process
    (`policy`: the already loaded policy file, to reuse)."""
    from drake_objattn.attention.pipeline import attention_and_perception
    from drake_objattn.executor import file_key
    from drake_objattn.gps.policy_net import load_policy

    # Workers are kept between calls: a file rewritten at the same path is reloaded.
    key = (file_key(policy_path), file_key(attention_path))
    if key not in _MODELS:
        policy = policy if policy is not None else load_policy(policy_path)
        if attention_path is None and policy.config.raw_pixels:
            _MODELS[key] = (policy, None, raw_pixel_perception(policy, policy_path))
        elif attention_path is None:
            _MODELS[key] = (policy, None, None)
        else:
            _MODELS[key] = (policy, *attention_and_perception(attention_path))
    return _MODELS[key]


def raw_pixel_perception(policy, policy_path):
    """The frozen conv layers a raw-pixel policy file carries (train-policy --rawpixels)."""
    from drake_objattn.perception.loaded_models import RawPixelPerception

    payload = policy.extra.get("rawpixels")
    if payload is None:
        raise ValueError(f"{policy_path}: a raw-pixel policy without its conv layers "
                         "(extra.rawpixels); retrain it with train-policy --rawpixels")
    return RawPixelPerception.from_payload(payload, f"{policy_path}: its raw-pixel model")


def wilson_interval(k: int, n: int, z: float = 1.959964) -> list[float]:
    """The Wilson score interval (95 % by default) of k successes in n trials."""
    if n <= 0:
        raise ValueError(f"n={n!r} trials: an interval needs at least one")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [round(float(max(0.0, centre - half)), 4), round(float(min(1.0, centre + half)), 4)]


def success_cell(rows) -> dict:
    """k/n successes with their Wilson 95 % interval and the mean almond counts.

    With other containers on the table (rows with `in_others`, e.g. a
    distractor mug) also: `in_distractor_mean`, the mean almonds per
    container (`in_others_mean`, by name), `correct_mug` (k/n and ci95 of the
    rollouts whose target got strictly more almonds than every other mug) and
    `received` (how many rollouts each container got the most almonds in;
    "none" for no almonds anywhere or a tie).

    A rollout whose simulation went non-finite (`diverged`, see
    diverged_outcome) is a failure in k/n and every k/n above, is left out of
    the means, and is counted in `diverged`."""
    k, n = int(sum(bool(r["success"]) for r in rows)), len(rows)
    cell = {"k": k, "n": n, "ci95": wilson_interval(k, n),
            **{f"{key}_mean": _mean(rows, key)
               for key in ("in_mug", "spilled", "in_bottle") if rows and key in rows[0]}}
    diverged = sum(bool(r.get("diverged")) for r in rows)
    if diverged:
        cell["diverged"] = diverged
    if rows and all("in_others" in r for r in rows if not r.get("diverged")) and any(
            "in_others" in r for r in rows):
        rows = [r for r in rows if not r.get("diverged")]
        names = sorted({name for r in rows for name in r["in_others"]})
        cell["in_distractor_mean"] = round(float(np.mean([r["in_distractor"] for r in rows])), 2)
        cell["in_others_mean"] = {name: round(float(np.mean([r["in_others"].get(name, 0)
                                                             for r in rows])), 2)
                                  for name in names}
        kc = int(sum(bool(r["correct_mug"]) for r in rows))
        cell["correct_mug"] = {"k": kc, "n": n, "ci95": wilson_interval(kc, n)}
        received: dict = {}
        for r in rows:
            key = r.get("received") or "none"
            received[key] = received.get(key, 0) + 1
        if diverged:
            received["diverged"] = diverged
        cell["received"] = dict(sorted(received.items()))
    return cell


def _summary(values, scale: float = 1.0) -> dict | None:
    """min / median / max of `values` x `scale`, rounded (None when empty)."""
    if not values:
        return None
    v = np.asarray(values, float) * scale
    return {"min": round(float(v.min()), 1), "median": round(float(np.median(v)), 1),
            "max": round(float(v.max()), 1)}


def _beside_policy(path, policy_path) -> Path:
    """A relative attention path recorded at training time (relative to the
    project root, e.g. attention/pour_brown.pt) also works from another
    directory: tried as given, then from the policy file's project root."""
    path = Path(path)
    if path.is_absolute() or path.exists():
        return path
    candidate = Path(policy_path).resolve().parent.parent / path
    return candidate if candidate.exists() else path


def diverged_outcome(task: str, error) -> dict:
    """The row of a rollout whose simulation went non-finite (a SceneGraph
    NaN): a failed rollout, marked `diverged`, its almond counts unknown
    (None; the cell's means leave it out and count it in `diverged`)."""
    counts = {} if task == "sweep" else {"in_mug": None, "spilled": None, "in_bottle": None}
    return {**counts, "success": False, "diverged": True,
            "error": " ".join(str(error).split())[:200]}


def _mean(rows, key, digits: int = 2):
    """Mean of `key` over the rows that have a number there (None: none has)."""
    values = [r[key] for r in rows if r.get(key) is not None]
    return round(float(np.mean(values)), digits) if values else None


def run_rollout_job(job: RolloutJob) -> dict:
    """A RolloutJob -> its result row (see `rollout`)."""
    import torch

    from drake_objattn.atomic_io import atomic_write

    torch.set_num_threads(1)
    policy, attention_model, perception = _models(job.policy, job.attention)
    meshcat = None
    if job.replay is not None:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    if job.overlay is not None and attention_model is not None:
        from drake_objattn.overlays import show_attention

        show_attention(job.scenario, attention=job.attention, out=Path(job.overlay),
                       meshcat=meshcat)
    where = "layout" if job.scenario.task == "sweep" else "mug_xy_yaw"
    try:
        outcome = rollout(job.scenario, policy=policy, attention_model=attention_model,
                          perception=perception, meshcat=meshcat, hold_below=job.hold_below)
    except RuntimeError as error:  # the simulation went non-finite: a failed rollout
        if "non-finite" not in str(error):
            raise
        outcome = diverged_outcome(job.scenario.task, error)
    row = {"mug": job.mug, "position": job.position,
           where: [round(v, 4) for v in job.mug_xy_yaw],
           "layout_seed": int(job.scenario.random_seed),
           "nearest_training_mm": job.nearest_training_mm, **outcome}
    if meshcat is not None:
        row["replay"] = str(atomic_write(job.replay, meshcat.StaticHtml()))
    return row


def check_pour_scenario(scenario) -> None:
    """A scenario the pour success check can judge (ValueError naming the key)."""
    if scenario.task != "pour":
        raise ValueError(f"task: {scenario.task!r}: only pour scenarios can be judged (the "
                         "success check counts almonds in the mug)")
    if scenario.held.kind != "bottle":
        raise ValueError(f"held.kind: {scenario.held.kind!r}: the pour success check counts the "
                         "almonds poured from the held bottle; needs held.kind bottle")
    if scenario.held.num_almonds < 1:
        raise ValueError(f"held.num_almonds: {scenario.held.num_almonds!r}: the pour success check "
                         "cannot judge a pour without almonds (more in the mug than spilled); "
                         "needs >= 1")


def check_sweep_scenario(scenario) -> None:
    """A scenario the sweep success check can judge (ValueError naming the key)."""
    from drake_objattn.tasks.sweep.success import sweep_objects

    if scenario.task != "sweep":
        raise ValueError(f"task: {scenario.task!r}: the sweep success check needs task sweep")
    if scenario.held.kind != "sweeper":
        raise ValueError(f"held.kind: {scenario.held.kind!r}: the sweep pushes the orange with "
                         "the held brush; needs held.kind sweeper")
    sweep_objects(scenario)  # one fruit and one dustpan, role target


def check_task_scenario(scenario) -> None:
    """check_pour_scenario or check_sweep_scenario, by the scenario's task."""
    if scenario.task == "sweep":
        check_sweep_scenario(scenario)
    else:
        check_pour_scenario(scenario)


#: Second entry of the per-position layout seeds (evaluate --redraw_layout).
LAYOUT_STREAM = 23


def layout_seed(scenario_seed: int, position: int) -> int:
    """The random_seed of held-out position `position`'s scene with
    --redraw_layout: the other objects (distractors, clutter) drawn afresh for
    each position, from (scenario seed, LAYOUT_STREAM, position)."""
    state = np.random.SeedSequence([int(scenario_seed), LAYOUT_STREAM, int(position)])
    return int(state.generate_state(1)[0] % (2**31 - 1))


def evaluate_policy(policy_path, scenario, *, mugs=None, positions: int = 8, attention=None,
                    replay_dir=None, overlay=None, progress: bool = True,
                    workers: int = 1, hold_below: float | None = None,
                    redraw_layout: bool = False, first_position: int = 0,
                    training_layouts: bool = False) -> dict:
    """Success per mug preset over `positions` held-out mug positions.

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
        HELDOUT_STREAM,
        condition_scenario,
        heldout_positions,
        nearest_distance_m,
        target_container,
    )
    from drake_objattn.world import shapes

    if int(positions) != positions or positions < 1:
        raise ValueError(f"--positions {positions!r} must be a positive integer")
    if int(first_position) != first_position or first_position < 0:
        raise ValueError(f"--first_position {first_position!r} must be a non-negative integer")
    first_position = int(first_position)
    if scenario.task == "sweep":
        if mugs:
            raise ValueError(f"--mugs {','.join(mugs)}: a sweep scenario has no mug; leave "
                             "--mugs out")
        return evaluate_sweep(policy_path, scenario, positions=positions, attention=attention,
                              replay_dir=replay_dir, overlay=overlay, progress=progress,
                              workers=workers, hold_below=hold_below,
                              first_position=first_position, training_layouts=training_layouts)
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
    from drake_objattn.gps.policy_net import load_policy  # torch: after the cheap checks

    policy = load_policy(policy_path)
    _check_policy_task(policy, policy_path, scenario)
    if policy.config.raw_pixels and attention is not None:
        raise ValueError(f"--attention {attention}: {policy_path} is a raw-pixel policy (it sees "
                         "the feature points of its own conv layers, no nu); leave --attention out")
    if policy.config.raw_pixels:
        raw_pixel_perception(policy, policy_path)  # a bad copy fails here, before any rollout
    if policy.config.num_vectors == 0 and attention is not None:
        raise ValueError(f"--attention {attention}: {policy_path} is a no-vision policy (it sees "
                         "no attention box nu); leave --attention out")
    if policy.config.num_vectors > 0:
        attention = attention if attention is not None else policy.extra.get("gps", {}).get(
            "attention")
        if attention is None:
            raise ValueError(f"{policy_path}: the policy needs an attention file; pass --attention")
        attention = str(_beside_policy(attention, policy_path))
    else:
        attention = None
    # With one worker the models are loaded once, here, and the jobs reuse them.
    models = _models(str(policy_path), attention, policy) if workers == 1 else None
    if attention is not None:
        from drake_objattn.attention.model import load_attention

        model = models[1] if models is not None else load_attention(attention)  # fails here
        vectors = model.config.num_vectors
        if vectors != policy.config.num_vectors:
            raise ValueError(f"attention file {attention} has {vectors} vector(s); the policy "
                             f"{policy_path} was trained on {policy.config.num_vectors}")
    spots = heldout_positions(scenario, first_position + positions)[first_position:]
    trained_at = [c["mug_xy_yaw"] for c in policy.extra.get("gps", {}).get("conditions", [])]
    nearest = [nearest_distance_m(spot, trained_at) for spot in spots]

    def episode(spot, k, mug):
        out = condition_scenario(scenario, spot, mug_variant=labels[mug])
        if redraw_layout:
            out.random_seed = layout_seed(scenario.random_seed, first_position + k)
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
    rows = map_jobs(run_rollout_job, jobs, workers=workers, on_done=lambda _: bar.update(1))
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
        "position_seed": [int(scenario.random_seed), HELDOUT_STREAM],
        "redraw_layout": bool(redraw_layout),
        "layout_seed": ([int(scenario.random_seed), LAYOUT_STREAM, "position"] if redraw_layout
                        else int(scenario.random_seed)),
        "nearest_training_mm": _summary([n for n in nearest if n is not None], 1000.0),
        "success": per_mug,
        "success_overall": round(float(np.mean([r["success"] for r in rows])), 4),
        "cells": cells,
        "almonds_in_mug_mean": _mean(rows, "in_mug"),
        "almonds_spilled_mean": _mean(rows, "spilled"),
        "almonds_in_bottle_mean": _mean(rows, "in_bottle"),
        "realtime_factor_mean": _mean(rows, "realtime_factor", 3),
        "diverged": sum(bool(r.get("diverged")) for r in rows),
        "overlay": None if overlay is None or attention is None else str(overlay),
        **executor.describe(workers),
        "failed_jobs": failed,
        "rollouts": rows,
    }


def _check_policy_task(policy, policy_path, scenario) -> None:
    """The policy file's task (extra["task"]; pour for files from before it
    was recorded) must be the scenario's."""
    task = policy.extra.get("task", "pour")
    if task != scenario.task:
        raise ValueError(f"{policy_path} is a {task} policy, the scenario is a {scenario.task} "
                         f"scenario; give a {task} --scenario_file (or a {scenario.task} policy)")


def _policy_attention(policy, policy_path, attention):
    """The attention file a vision policy needs (None for a no-vision one)."""
    if policy.config.num_vectors == 0 and attention is not None:
        raise ValueError(f"--attention {attention}: {policy_path} is a no-vision policy (it sees "
                         "no attention box nu); leave --attention out")
    if policy.config.num_vectors == 0:
        return None
    attention = attention if attention is not None else policy.extra.get("gps", {}).get(
        "attention")
    if attention is None:
        raise ValueError(f"{policy_path}: the policy needs an attention file; pass --attention")
    return str(_beside_policy(attention, policy_path))


def evaluate_sweep(policy_path, scenario, *, positions: int = 16, attention=None,
                   replay_dir=None, overlay=None, progress: bool = True, workers: int = 1,
                   hold_below: float | None = None, first_position: int = 0,
                   training_layouts: bool = False) -> dict:
    """Sweep success of a policy at `positions` held-out layouts (orange and
    dustpan each uniform over its region from its own seed,
    tasks/sweep/conditions.heldout_poses), closed loop with the orange
    rolling under real contact; success = the orange's centre ends inside
    the dustpan, behind its lip (tasks/sweep/success.py). One cell, keyed by
    the fruit's variant. `hold_below`: the nu hold (None: the default the
    policy was trained with; 0: none). `first_position`: as evaluate_policy's.
    `training_layouts`: the layouts of the policy's GPS conditions (as its
    file records them, first_position on) instead of held-out ones."""
    from tqdm import tqdm

    from drake_objattn import executor
    from drake_objattn.gps.policy_net import load_policy
    from drake_objattn.tasks.pour.conditions import HELDOUT_STREAM
    from drake_objattn.tasks.sweep.conditions import (
        flat_pose,
        heldout_poses,
        sweep_scenario,
        training_poses,
    )
    from drake_objattn.tasks.sweep.success import sweep_objects

    check_sweep_scenario(scenario)
    fruit, _ = sweep_objects(scenario)
    label = next(p.variant for p in scenario.objects if p.name == fruit)
    policy = load_policy(policy_path)
    _check_policy_task(policy, policy_path, scenario)
    attention = _policy_attention(policy, policy_path, attention)
    models = _models(str(policy_path), attention, policy) if workers == 1 else None
    if attention is not None:
        from drake_objattn.attention.model import load_attention

        model = models[1] if models is not None else load_attention(attention)
        if model.config.num_vectors != policy.config.num_vectors:
            raise ValueError(f"attention file {attention} has {model.config.num_vectors} "
                             f"vector(s); the policy {policy_path} was trained on "
                             f"{policy.config.num_vectors}")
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
        layouts = heldout_poses(scenario, first_position + positions)[first_position:]

    def nearest(row):
        if not trained:
            return None
        t = np.asarray(trained, float)[:, [0, 1, 3, 4]]
        return round(1000 * float(np.linalg.norm(t - np.asarray(row)[[0, 1, 3, 4]],
                                                 axis=1).min()), 1)

    jobs = [RolloutJob(
        policy=str(policy_path), attention=attention, scenario=sweep_scenario(scenario, poses),
        mug=label, position=first_position + k, mug_xy_yaw=tuple(flat_pose(poses, scenario)),
        nearest_training_mm=nearest(flat_pose(poses, scenario)),
        replay=(str(Path(replay_dir) / f"sweep_{label}.html")
                if replay_dir is not None and k == 0 else None),
        overlay=str(overlay) if overlay is not None and k == 0 else None,
        hold_below=hold_below)
        for k, poses in enumerate(layouts)]
    bar = tqdm(total=len(jobs), desc="evaluate sweep", unit="rollout", disable=not progress)
    rows = executor.map_jobs(run_rollout_job, jobs, workers=workers,
                             on_done=lambda _: bar.update(1))
    bar.close()
    failed = executor.failures(rows)
    rows = [r for r in rows if not isinstance(r, executor.JobFailure)]
    cell = success_cell(rows)
    return {
        "benchmark": "evaluate_policy", "task": "sweep", "policy": str(policy_path),
        "no_vision": policy.config.num_vectors == 0,
        "attention": None if attention is None else str(attention),
        "hold_below": hold_below, "positions": len(layouts), "first_position": first_position,
        "layouts": "training" if training_layouts else "held_out",
        "position_seed": (None if training_layouts
                          else [int(scenario.random_seed), HELDOUT_STREAM, "per object"]),
        "nearest_training_mm": _summary([j.nearest_training_mm for j in jobs
                                         if j.nearest_training_mm is not None]),
        "success": {label: round(cell["k"] / max(cell["n"], 1), 4)},
        "success_overall": round(cell["k"] / max(cell["n"], 1), 4),
        "cells": {label: cell},
        "behind_lip_m_median": (round(float(np.median([r["behind_lip_m"] for r in rows])), 4)
                                if rows else None),
        "realtime_factor_mean": (round(float(np.mean([r["realtime_factor"] for r in rows])), 3)
                                 if rows else None),
        "overlay": None if overlay is None or attention is None else str(overlay),
        **executor.describe(workers),
        "failed_jobs": failed,
        "rollouts": rows,
    }
