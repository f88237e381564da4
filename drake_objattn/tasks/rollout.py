"""One closed-loop rollout, and the job that runs it in any worker.

Each rollout is the paper's loop in one Diagram (closed_loop.py): the head
camera at 10 Hz, RegionProposer, ObjectFeaturizer, the frozen TaskAttention
(the pour latches nu on its first frame, the sweep follows the rolling
orange with a hold), the PolicyMlp at 20 Hz, TorqueOutput and the PR2 with
its scene. After the 5 s horizon the outcome is judged: the almonds counted
(tasks/pour/success.py) or where the orange ended (tasks/sweep/success.py).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from drake_objattn.tasks.success_cells import diverged_outcome


def rollout(scenario, *, policy, attention_model, perception, meshcat=None,
            duration: float | None = None, hold_below: float | None = None,
            judge_attention: bool = True, reuse: bool = False) -> dict:
    """One closed-loop episode; returns the outcome (pour: almond counts;
    sweep: where the orange ended, tasks/sweep/success.py), timing and nu.
    `hold_below`: the sweep's nu hold (closed_loop.MakeClosedLoopDiagram).
    `judge_attention` (a sweep with attention): the attention judged at every
    control step along the rollout (`attention_along_rollout`).
    `reuse` (without a Meshcat): the diagram this process built for another
    placement of the scenario is reused (tasks/built_loops.py; the same
    outcome as a diagram built for this one)."""
    from pydrake.systems.analysis import Simulator

    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.tasks.built_loops import closed_loop_and_context
    from drake_objattn.tasks.pour.conditions import target_container
    from drake_objattn.tasks.pour.success import count_almonds
    from drake_objattn.timing import CONTROL_DT, HORIZON

    duration = HORIZON * CONTROL_DT if duration is None else float(duration)
    if meshcat is None:
        loop, station, context = closed_loop_and_context(
            scenario, policy=policy, attention_model=attention_model, perception=perception,
            hold_below=hold_below, reuse=reuse)
        simulator = Simulator(station.diagram, context)
    else:
        loop = MakeClosedLoopDiagram(scenario, perception=perception,
                                     attention_model=attention_model, policy=policy,
                                     meshcat=meshcat, hold_below=hold_below)
        station = loop.station
        simulator = Simulator(station.diagram)
    if meshcat is not None:
        from drake_objattn.replay_view import frame_on_object

        frame_on_object(meshcat, station.world, replay_focus(scenario))
        station.meshcat_visualizer.StartRecording(set_transforms_while_recording=True)
    simulator.Initialize()
    start = time.perf_counter()
    judged = None
    if judge_attention and scenario.task == "sweep" and loop.attention is not None:
        judged = attention_along_rollout(simulator, station, scenario, attention_model,
                                         duration)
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
        if scenario.dustpan_move is not None:
            from drake_objattn.world.dustpan_move import world_dustpan_move

            extra = {"dustpan_move": world_dustpan_move(scenario, station.world).as_dict()}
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
    if judged is not None:
        out["attention_frames"] = judged
    if meshcat is not None:
        station.meshcat_visualizer.StopRecording()
        station.meshcat_visualizer.PublishRecording()
    return out


def attention_along_rollout(simulator, station, scenario, attention_model, duration: float
                            ) -> dict:
    """Advances `simulator` to `duration` one control period at a time and
    judges the attention at every step, as the sweep's policy reads it
    (TaskAttention's held nu): {object: {"on": frames whose attended box
    centre lies inside the object's visible-pixel box, "seen": frames with
    the object visible (>= 20 pixels in the label image), "hidden": frames
    without}} per vector's object (tasks/sweep/success.vector_targets).
    Stepping changes nothing in the simulation (every event is periodic)."""
    from drake_objattn.perception.boxes import gt_boxes_from_label
    from drake_objattn.systems.task_attention import nu_from_vector
    from drake_objattn.tasks.sweep.success import sweep_objects, vector_targets
    from drake_objattn.timing import CONTROL_DT

    fruit, pan = sweep_objects(scenario)
    m = attention_model.config.num_vectors
    targets = vector_targets(attention_model.extra.get("vector_names"), fruit, pan, m)
    objects = {n: station.world.objects[n] for n in set(targets)}
    nu_port = station.diagram.GetOutputPort("attention.nu")
    label_port = station.diagram.GetOutputPort("camera.label_image")
    context = simulator.get_context()
    counts = {n: {"on": 0, "seen": 0, "hidden": 0} for n in objects}
    W, H = station.camera_info.width(), station.camera_info.height()
    steps = int(round(duration / CONTROL_DT))
    for k in range(steps):
        simulator.AdvanceTo(min(k * CONTROL_DT + 4e-3, duration))  # after the attention's update
        nu = nu_from_vector(nu_port.Eval(context), m)
        boxes = gt_boxes_from_label(np.asarray(label_port.Eval(context).data[..., 0]), objects)
        for j, name in enumerate(targets):
            box = boxes[name]
            if np.isnan(box[0]):
                counts[name]["hidden"] += 1
                continue
            counts[name]["seen"] += 1
            cx, cy = 0.5 * (nu[j, 0] + nu[j, 2]) * W, 0.5 * (nu[j, 1] + nu[j, 3]) * H
            counts[name]["on"] += int(box[0] <= cx <= box[2] and box[1] <= cy <= box[3])
    return counts


def attention_frames_cell(rows) -> dict | None:
    """The share of seen frames, pooled over the rollouts, whose attended box
    is on each object, and the lowest share of any one rollout."""
    judged = [r["attention_frames"] for r in rows if "attention_frames" in r]
    if not judged:
        return None
    out = {}
    for name in judged[0]:
        on = sum(j[name]["on"] for j in judged)
        seen = sum(j[name]["seen"] for j in judged)
        per = [j[name]["on"] / j[name]["seen"] for j in judged if j[name]["seen"]]
        out[name] = {"on": on, "seen": seen, "hidden": sum(j[name]["hidden"] for j in judged),
                     "share": round(on / seen, 4) if seen else None,
                     "lowest_rollout_share": round(min(per), 4) if per else None}
    return out


def replay_focus(scenario) -> str:
    """The object a rollout's replay opens on: the pour's target container,
    the sweep's fruit (the object the first attention vector follows)."""
    from drake_objattn.tasks.pour.conditions import target_container

    if scenario.task == "sweep":
        from drake_objattn.tasks.sweep.success import sweep_objects

        return sweep_objects(scenario)[0]
    return target_container(scenario).name


#: run_rollout_job reuses the diagram its process built for another placement
#: of the same scenario (tasks/built_loops.py); False builds one per rollout.
REUSE_DIAGRAMS = True


def one_torch_thread(torch) -> None:
    """One intra-op and one inter-op torch thread in a rollout's process,
    whatever the worker count: a rollout runs the network on one frame (nu
    is latched) and the 4x80 policy at 20 Hz, too little to split, and the
    workers already fill the cores (executor_spawn gives each one OpenMP
    thread). One thread also keeps every engine's rows bit-identical."""
    torch.set_num_threads(1)
    if torch.get_num_interop_threads() != 1:
        try:
            torch.set_num_interop_threads(1)
        except RuntimeError:  # the inter-op pool already started in this process
            pass


#: The modules a rollout worker imports (executor.prestart's preload).
WORKER_MODULES = ("torch", "pydrake.systems.analysis", "drake_objattn.closed_loop",
                  "drake_objattn.tasks.pour.success", "drake_objattn.tasks.rollout",
                  "drake_objattn.tasks.loaded_policy", "drake_objattn.gps.policy_net")


def warm_rollout_worker(policy_path: str, attention: str | None = None) -> None:
    """What a worker does before its first rollout job, ahead of it
    (executor.prestart, while the parent makes the jobs): the imports of a
    rollout (WORKER_MODULES), one torch thread, the models of `policy_path`
    with its attention (`attention`, else the file's own, resolved as
    loaded_policy.load_policy_for does) and the PR2 facts table a build
    reads, kept for the jobs. Run once in the forkserver the workers are
    forked from (executor.prestart), so they start with all of it."""
    import importlib

    for module in WORKER_MODULES:
        importlib.import_module(module)
    import torch

    from drake_objattn.gps.policy_net import load_policy
    from drake_objattn.tasks.loaded_policy import loaded_policy, policy_attention_path
    from drake_objattn.world.pr2_facts import load_pr2_facts

    one_torch_thread(torch)
    policy = load_policy(policy_path)
    loaded_policy(policy_path, policy_attention_path(policy, policy_path, attention))
    load_pr2_facts()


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


def run_rollout_job(job: RolloutJob) -> dict:
    """A RolloutJob -> its result row (see `rollout`)."""
    import torch

    from drake_objattn.atomic_io import atomic_write
    from drake_objattn.tasks.loaded_policy import loaded_policy

    one_torch_thread(torch)
    loaded = loaded_policy(job.policy, job.attention)
    attention_model = loaded.attention_model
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
        outcome = rollout(job.scenario, policy=loaded.policy, attention_model=attention_model,
                          perception=loaded.perception, meshcat=meshcat,
                          hold_below=job.hold_below, reuse=REUSE_DIAGRAMS)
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
