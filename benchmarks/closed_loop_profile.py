"""Where the closed loop's time goes: ms per simulated second for each stage.

    python benchmarks/closed_loop_profile.py --json [--duration 5] [--policy policies/pour.pt]
        [--scenario_text "plant_time_step: 0.002"]

One closed-loop pour (closed_loop.py: camera 10 Hz -> RegionProposer ->
ObjectFeaturizer -> TaskAttention -> PolicyMlp 20 Hz -> TorqueOutput -> PR2)
with the shipped vision policy and its attention, timed per stage:

* the Python LeafSystems (RegionProposer, ObjectFeaturizer, TaskAttention,
  PolicyMlp, RobotFeatures, TorqueOutput, and the Counterbalance while it
  was one; it is now Drake's InverseDynamics and reads 0): their calc and
  update methods wrapped with timers (CPU time, `time.process_time`, which
  other jobs on the machine inflate less than wall time, and wall time);
* camera render: with the closed loop's on-demand camera, the CPU time of
  the CameraSampler's updates (each renders the colour image, until nu is
  latched); with a discrete camera (RgbdSensorDiscrete, C++, rendering
  colour, depth and label at every tick) the number of its events times the
  CPU time of one render of each image type, measured apart (the cache
  invalidated by moving the arm);
* plant step (discrete solver, contact): the same world simulated for the
  same time without the camera and perception, the arm driven by the torques
  the closed loop recorded (replayed at the policy's rate), minus the
  Counterbalance's own time there;
* the rest (total CPU minus all of the above): the diagram's Python/C++
  event dispatch, ports, caching, and whatever the plant costs more in the
  closed loop than in its replay (on a busy machine the two runs see
  different loads: a callgrind count of the closed loop puts 98 % of its
  instructions in the plant's step, docs/speed.md);
* contact (`contact`): the plant-only run again, sampled at the control
  rate (untimed): point contacts per step by pair of bodies, the CPU time
  of the plant's geometry query (the one its contact model calls) at those
  states times the steps per simulated second, the proximity geometries per
  body and the collision candidates (pairs not filtered) per pair of bodies.
  The plant step less the query is the discrete solver and the dynamics.

Every figure is per simulated second; `os.getloadavg()` is recorded, since
the machine is shared.
"""

import argparse
import functools
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's package, whatever is installed

#: (module, class, method names) of the Python systems of the loop.
PY_SYSTEMS = [
    ("drake_objattn.systems.region_proposer", "RegionProposer", ["_update"], "proposals"),
    ("drake_objattn.systems.object_featurizer", "ObjectFeaturizer", ["_update"], "featurizer"),
    ("drake_objattn.systems.task_attention", "TaskAttention", ["_update"], "attention"),
    ("drake_objattn.systems.policy_mlp", "PolicyMlp", ["_update"], "policy"),
    ("drake_objattn.systems.robot_features", "RobotFeatures", ["_calc"], "robot_features"),
    ("drake_objattn.systems.torque_output", "TorqueOutput",
     ["_calc_actuation", "_check_command"], "torque_output"),
    ("drake_objattn.systems.counterbalance", "Counterbalance", ["_calc_torque"], "counterbalance"),
]
#: The on-demand camera's sampler: its update *is* the colour render (+ a copy).
SAMPLER = ("drake_objattn.systems.camera_sampler", "CameraSampler", ["_update"], "camera_render")


class StageTimer:
    """Accumulates CPU and wall seconds and call counts per stage."""

    def __init__(self):
        self.cpu, self.wall, self.calls = {}, {}, {}

    def wrap(self, stage, fn):
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            c0, w0 = time.process_time(), time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.cpu[stage] = self.cpu.get(stage, 0.0) + time.process_time() - c0
                self.wall[stage] = self.wall.get(stage, 0.0) + time.perf_counter() - w0
                self.calls[stage] = self.calls.get(stage, 0) + 1
        return timed

    def reset(self):
        self.cpu.clear(), self.wall.clear(), self.calls.clear()


def install_timers(timer: StageTimer) -> None:
    """Wraps the methods on the classes (before any system is built: the
    systems bind them at declaration)."""
    import importlib

    for module, cls, methods, stage in [*PY_SYSTEMS, SAMPLER]:
        klass = getattr(importlib.import_module(module), cls)
        for name in methods:
            if hasattr(klass, name):  # a system built from Drake's own has none
                setattr(klass, name, timer.wrap(stage, getattr(klass, name)))


def render_cost(loop, simulator, *, repeats: int = 6) -> dict:
    """CPU ms of one render of each image type of the head camera, at the
    current state with the arm nudged between repeats (no cached image)."""
    station = loop.station
    from drake_objattn.diagram import camera_sensor

    sensor = camera_sensor(station.diagram)
    context = simulator.get_context().Clone()
    sensor_context = sensor.GetMyContextFromRoot(context)
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    arm = station.world.pr2.arm_instance
    q = station.plant.GetPositions(plant_context, arm)
    ports = {"rgb": sensor.color_image_output_port(),
             "depth": sensor.depth_image_32F_output_port(),
             "label": sensor.label_image_output_port()}
    out = {}
    for name, port in ports.items():
        cpu = []
        for k in range(repeats):
            station.plant.SetPositions(plant_context, arm, q + 1e-4 * (k + 1))
            c0 = time.process_time()
            port.Eval(sensor_context)
            cpu.append(time.process_time() - c0)
        out[name] = float(np.median(cpu[1:]) * 1000)  # first: warm-up
    return out


def camera_samples_images(camera) -> list[str]:
    """Which images the camera's sample-and-hold renders at each event
    (RgbdSensorDiscrete holds all three; a camera with only a colour output
    renders rgb only)."""
    names = []
    for i in range(camera.num_output_ports()):
        port = camera.get_output_port(i).get_name()
        for key, image in (("color", "rgb"), ("depth_image_32f", "depth"), ("label", "label")):
            if key in port.lower() and image not in names:
                names.append(image)
    return names


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--scenario_text", default=None,
                        help="YAML merged over the scenario file, e.g. 'plant_time_step: 0.002'")
    parser.add_argument("--policy", type=Path, default=ROOT / "policies" / "pour.pt")
    parser.add_argument("--position", type=int, default=0, help="held-out mug position")
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--baseline", action="store_true",
                        help="the loop as first built (MakeClosedLoopDiagram(lazy_perception="
                             "False): discrete camera, perception on every frame)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    timer = StageTimer()
    install_timers(timer)

    import torch
    import yaml
    from pydrake.systems.analysis import Simulator

    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.loaded_policy import load_policy_for
    from drake_objattn.tasks.pour.conditions import condition_scenario, heldout_positions

    torch.set_num_threads(1)
    text = Path(args.scenario_file).read_text()
    if args.scenario_text:
        merged = {**yaml.safe_load(text), **yaml.safe_load(args.scenario_text)}
        text = yaml.safe_dump(merged)
    scenario = load_scenario(text=text)
    spot = heldout_positions(scenario, args.position + 1)[args.position]
    episode = condition_scenario(scenario, spot)
    loaded = load_policy_for(args.policy, episode)
    policy, attention, perception = loaded.policy, loaded.attention_model, loaded.perception

    build_c0 = time.process_time()
    loop = MakeClosedLoopDiagram(episode, perception=perception, attention_model=attention,
                                 policy=policy, lazy_perception=not args.baseline)
    build_cpu = time.process_time() - build_c0
    simulator = Simulator(loop.diagram)
    simulator.Initialize()
    # The arm torques, recorded at the policy's rate for the replay below.
    torque_port = loop.diagram.GetOutputPort("pr2.actuation_applied")
    camera = loop.diagram.GetSubsystemByName("camera")
    from drake_objattn.timing import CONTROL_DT

    timer.reset()
    recorded = []
    cpu0, wall0 = time.process_time(), time.perf_counter()
    steps = int(round(args.duration / CONTROL_DT))
    for k in range(steps):
        # Sampled just after the policy's update of this period (offset 4 ms).
        simulator.AdvanceTo(k * CONTROL_DT + 0.0045)
        recorded.append(np.array(torque_port.Eval(simulator.get_context()), copy=True))
    simulator.AdvanceTo(args.duration)
    total_cpu, total_wall = time.process_time() - cpu0, time.perf_counter() - wall0
    steps_taken = simulator.get_num_steps_taken()
    py_cpu, py_wall, py_calls = dict(timer.cpu), dict(timer.wall), dict(timer.calls)

    render = render_cost(loop, simulator)
    from pydrake.systems.sensors import RgbdSensorDiscrete

    if isinstance(camera, RgbdSensorDiscrete):
        images = camera_samples_images(camera)
        events = int(np.floor(args.duration * episode.camera.fps)) + 1
        render_cpu = events * sum(render[i] for i in images) / 1000
        camera_kind = "discrete (RgbdSensorDiscrete)"
    else:
        images, render_cpu = ["rgb"], py_cpu.get("camera_render", 0.0)
        camera_kind = "on demand (CameraSampler, until latched)"

    # Plant alone: the same world, no camera events, the recorded torques.
    plant_cpu, plant_wall, plant_counterbalance, plant_sim = plant_only(
        episode, recorded, args.duration, timer)
    contact = contact_split(plant_sim, args.duration, episode.plant_time_step)
    plant_step_cpu = plant_cpu - plant_counterbalance

    per_s = 1000.0 / args.duration
    stages = {
        "plant_step": plant_step_cpu * per_s,
        "camera_render": render_cpu * per_s,
        **{stage: py_cpu.get(stage, 0.0) * per_s for _, _, _, stage in PY_SYSTEMS},
    }
    stages["diagram_overhead"] = total_cpu * per_s - sum(stages.values())
    result = {
        "benchmark": "closed_loop_profile",
        "scenario": str(Path(args.scenario_file).name),
        "scenario_text": args.scenario_text,
        "plant_time_step": episode.plant_time_step,
        "policy": str(args.policy.name), "attention": loaded.attention_path,
        "lazy_perception": not args.baseline,
        "mug_xy_yaw": [round(v, 4) for v in spot],
        "simulated_s": args.duration,
        "camera_hz": episode.camera.fps,
        "camera": camera_kind,
        "camera_images_sampled": images,
        "camera_size": [episode.camera.width, episode.camera.height],
        "loadavg": [round(v, 2) for v in os.getloadavg()],
        "cpu_ms_per_sim_s": {k: round(v, 1) for k, v in stages.items()},
        "cpu_share": {k: round(v / (total_cpu * per_s), 3) for k, v in stages.items()},
        "total_cpu_ms_per_sim_s": round(total_cpu * per_s, 1),
        "total_wall_ms_per_sim_s": round(total_wall * per_s, 1),
        "realtime_factor_cpu": round(args.duration / total_cpu, 3),
        "realtime_factor_wall": round(args.duration / total_wall, 3),
        "python_wall_ms_per_sim_s": {k: round(v * per_s, 1) for k, v in py_wall.items()},
        "python_calls_per_sim_s": {k: round(v / args.duration, 1) for k, v in py_calls.items()},
        "render_cpu_ms_each": {k: round(v, 2) for k, v in render.items()},
        "plant_only": {"cpu_ms_per_sim_s": round(plant_cpu * per_s, 1),
                       "wall_ms_per_sim_s": round(plant_wall * per_s, 1),
                       "counterbalance_cpu_ms_per_sim_s": round(plant_counterbalance * per_s, 1)},
        "contact": contact,
        "simulator_steps_per_sim_s": round(steps_taken / args.duration, 1),
        "build_cpu_s": round(build_cpu, 2),
        "made_by": made_by(),
    }
    print(json.dumps(result, indent=None if args.json else 2))


def plant_only(episode, torques, duration: float, timer: StageTimer):
    """(cpu s, wall s, counterbalance cpu s, (diagram, parts)) of the world
    without camera, perception or policy, the arm torques replayed from
    `torques` (zero-order hold at the control rate)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from drake_objattn.diagram import AddObjAttnWorld
    from drake_objattn.timing import CONTROL_DT

    builder = DiagramBuilder()
    parts = AddObjAttnWorld(builder, episode, camera=False)
    times = np.arange(len(torques) + 1) * CONTROL_DT + 0.004
    values = np.array([*torques, torques[-1]]).T
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        np.concatenate([[0.0], times]), np.hstack([np.zeros((7, 1)), values]))))
    builder.Connect(source.get_output_port(), parts.actuation_input)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    timer.reset()
    c0, w0 = time.process_time(), time.perf_counter()
    simulator.AdvanceTo(duration)
    return (time.process_time() - c0, time.perf_counter() - w0,
            timer.cpu.get("counterbalance", 0.0), (diagram, parts))


def _body_group(plant, inspector, geometry_id) -> str:
    """The body a geometry is on, the almonds as one group."""
    name = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id)).name()
    return "almond" if name.startswith("almond") else name


def contact_split(plant_sim, duration: float, time_step: float, *, samples: int = 100) -> dict:
    """Contacts and geometry-query cost of the plant-only run, replayed
    untimed and sampled `samples` times (see the module docstring)."""
    from collections import Counter

    from pydrake.geometry import HydroelasticContactRepresentation, Role
    from pydrake.multibody.plant import ContactModel
    from pydrake.systems.analysis import Simulator

    diagram, parts = plant_sim
    plant, scene_graph = parts.plant, parts.scene_graph
    inspector = scene_graph.model_inspector()
    geometries = Counter(_body_group(plant, inspector, g)
                         for g in inspector.GetAllGeometryIds(Role.kProximity))
    candidates = Counter("/".join(sorted((_body_group(plant, inspector, a),
                                          _body_group(plant, inspector, b))))
                         for a, b in inspector.GetCollisionCandidates())
    hydroelastic = plant.get_contact_model() != ContactModel.kPoint
    simulator = Simulator(diagram)
    simulator.Initialize()
    context = simulator.get_context()
    query_port = scene_graph.get_query_output_port()
    scene_context = scene_graph.GetMyContextFromRoot(context)
    pairs, counts, query_cpu = Counter(), [], []
    for k in range(1, samples + 1):
        simulator.AdvanceTo(k * duration / samples)
        query = query_port.Eval(scene_context)
        c0 = time.process_time()
        points = (query.ComputeContactSurfacesWithFallback(
            HydroelasticContactRepresentation.kPolygon)[1] if hydroelastic
            else query.ComputePointPairPenetration())
        query_cpu.append(time.process_time() - c0)
        counts.append(len(points))
        for p in points:
            pairs["/".join(sorted((_body_group(plant, inspector, p.id_A),
                                   _body_group(plant, inspector, p.id_B))))] += 1
    steps_per_s = 1.0 / time_step
    return {
        "contact_model": str(plant.get_contact_model()).split(".")[-1],
        "discrete_contact_approximation": str(
            plant.get_discrete_contact_approximation()).split(".")[-1],
        "point_contacts_per_step_mean": round(float(np.mean(counts)), 2),
        "point_contacts_per_step_max": int(max(counts)),
        "point_contacts_per_step_by_pair": {k: round(v / samples, 2)
                                            for k, v in sorted(pairs.items(), key=lambda x: -x[1])},
        "geometry_query_cpu_ms_per_sim_s": round(float(np.mean(query_cpu)) * steps_per_s * 1000, 1),
        "proximity_geometries": sum(geometries.values()),
        "proximity_geometries_by_body": dict(sorted(geometries.items(), key=lambda x: -x[1])),
        "collision_candidates": sum(candidates.values()),
        "collision_candidates_by_pair": dict(sorted(candidates.items(),
                                                    key=lambda x: -x[1])[:12]),
    }


def made_by() -> dict:
    """The command that printed this (as scripts/reproduce_speed.sh runs it)
    and the checkout's commit."""
    from drake_objattn.provenance import script_made_by

    return script_made_by(__file__, sys.argv[1:])


if __name__ == "__main__":
    main()
