"""`objattn evaluate`: pour success of a trained policy, closed loop.

Each rollout is the paper's loop in one Diagram (closed_loop.py): the head
camera at 10 Hz, RegionProposer, ObjectFeaturizer, the frozen TaskAttention
(nu latched on the first frame), the 4x80 PolicyMlp at 20 Hz, TorqueOutput,
and the PR2 with the bottle and its 8 simulated almonds. The mug stands at
held-out positions: the same grid over the pouring region as training, but
drawn with another seed (EVAL_POSITION_OFFSET), so no position repeats a
training condition. After the 5 s horizon the almonds are counted
(tasks/pour_success.py): success = more almonds in the mug than spilled.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

#: Seed offset of the evaluation positions (training uses 0).
EVAL_POSITION_OFFSET = 10_000


def rollout(scenario, *, policy, attention_model, perception, meshcat=None,
            duration: float | None = None) -> dict:
    """One closed-loop episode; returns almond counts, timing and nu."""
    from pydrake.systems.analysis import Simulator

    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.tasks.pour_gps import CONTROL_DT, HORIZON
    from drake_objattn.tasks.pour_success import count_almonds

    duration = HORIZON * CONTROL_DT if duration is None else float(duration)
    loop = MakeClosedLoopDiagram(scenario, perception=perception,
                                 attention_model=attention_model, policy=policy, meshcat=meshcat)
    station = loop.station
    simulator = Simulator(station.diagram)
    if meshcat is not None:
        meshcat.SetCameraPose(camera_in_world=[1.9, -1.6, 1.7], target_in_world=[0.6, -0.1, 0.7])
        station.meshcat_visualizer.StartRecording(set_transforms_while_recording=True)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    context = simulator.get_context()
    plant_context = station.plant.GetMyContextFromRoot(context)
    mug = next(p.name for p in scenario.objects if p.kind == "mug" and p.role == "target")
    counts = count_almonds(station.plant, plant_context, station.world, mug_name=mug,
                           almond_radius=scenario.held.almond_radius)
    out = {**counts.as_dict(), "simulated_s": round(context.get_time(), 3),
           "wall_s": round(wall, 2), "realtime_factor": round(context.get_time() / wall, 3),
           "terminated": bool(station.diagram.GetOutputPort("policy.terminated").Eval(context)[0])}
    if loop.attention is not None:
        nu = station.diagram.GetOutputPort("attention.nu").Eval(context)
        out["nu"] = np.round(np.asarray(nu), 3).tolist()
    if meshcat is not None:
        station.meshcat_visualizer.StopRecording()
        station.meshcat_visualizer.PublishRecording()
    return out


def evaluate_policy(policy_path, scenario, *, mugs, positions: int = 8, attention=None,
                    replay_dir=None, overlay=None, progress: bool = True,
                    perception=None) -> dict:
    """Success per mug preset over `positions` held-out mug positions.

    `replay_dir`: a Meshcat HTML replay of the first rollout of each mug.
    `overlay`: a PNG of the first rollout's first frame with the proposals
    (blue) and the attention (red); it is also drawn into that replay."""
    from tqdm import tqdm

    from drake_objattn.atomic_io import atomic_write
    from drake_objattn.learning.attention_model import load_attention
    from drake_objattn.learning.policy_net import load_policy
    from drake_objattn.systems.perception import Perception
    from drake_objattn.tasks.pour_gps import condition_positions, condition_scenario
    from drake_objattn.world import shapes

    unknown = [m for m in mugs if m not in shapes.MUG_PRESETS]
    if unknown or not mugs:
        raise ValueError(f"unknown mug(s) {unknown or mugs!r}; choose from "
                         f"{', '.join(shapes.MUG_PRESETS)}")
    if int(positions) != positions or positions < 1:
        raise ValueError(f"--positions {positions!r} must be a positive integer")
    policy = load_policy(policy_path)
    gps = policy.extra.get("gps", {})
    attention_model = None
    if policy.config.num_vectors > 0:
        attention = attention if attention is not None else gps.get("attention")
        if attention is None:
            raise ValueError(f"{policy_path}: the policy needs an attention file; pass --attention")
        attention_model = load_attention(attention)
        perception = perception or Perception()
    if scenario.task != "pour":
        raise ValueError(f"evaluate supports pour scenarios, got task {scenario.task!r}")
    spots = condition_positions(scenario, positions, seed_offset=EVAL_POSITION_OFFSET)
    per_mug, rows = {}, []
    bar = tqdm(total=len(mugs) * len(spots), desc="evaluate", unit="rollout", disable=not progress)
    for mug in mugs:
        wins = 0
        for k, spot in enumerate(spots):
            meshcat = None
            if replay_dir is not None and k == 0:
                from pydrake.geometry import Meshcat

                meshcat = Meshcat()
            episode = condition_scenario(scenario, spot, mug_variant=mug)
            if overlay is not None and not rows and attention_model is not None:
                from drake_objattn.overlays import show_attention

                show_attention(episode, attention=attention, out=overlay, meshcat=meshcat)
            row = {"mug": mug, "position": k, "mug_xy_yaw": [round(v, 4) for v in spot],
                   **rollout(episode, policy=policy, attention_model=attention_model,
                             perception=perception, meshcat=meshcat)}
            if meshcat is not None:
                path = Path(replay_dir) / f"pour_{mug}.html"
                row["replay"] = str(atomic_write(path, meshcat.StaticHtml()))
            wins += row["success"]
            rows.append(row)
            bar.update(1)
        per_mug[mug] = round(wins / len(spots), 4)
    bar.close()
    return {
        "benchmark": "evaluate_policy", "policy": str(policy_path),
        "no_vision": policy.config.num_vectors == 0, "attention": None if attention is None
        else str(attention), "positions": len(spots), "success": per_mug,
        "success_overall": round(float(np.mean([r["success"] for r in rows])), 4),
        "almonds_in_mug_mean": round(float(np.mean([r["in_mug"] for r in rows])), 2),
        "realtime_factor_mean": round(float(np.mean([r["realtime_factor"] for r in rows])), 3),
        "overlay": None if overlay is None or attention_model is None else str(overlay),
        "rollouts": rows,
    }
