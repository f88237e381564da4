"""`objattn collect-demos`: scripted demonstrations recorded at 20 Hz.

Each demonstration k builds the scenario with seed (random_seed, k), so the
objects stand at new spots of their regions; the expert (tasks/pour/expert.py, tasks/sweep/expert.py)
plans from the privileged poses; an inverse-dynamics controller makes the
torque-controlled arm track the plan while the head camera, the
RegionProposer and the ObjectFeaturizer run in the same diagram. At every
control step (dt = 0.05 s) the recorder keeps the object hypotheses (boxes,
scores, features), q, v, the tool frame's position and velocity, the torques,
and, for evaluation only, each task object's ground-truth box from the label
image.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from drake_objattn.perception.boxes import gt_boxes_from_label
from drake_objattn.timing import CONTROL_DT

#: Inverse-dynamics gains (acceleration units: kp [1/s^2], kd [1/s]).
KP, KD = 120.0, 22.0


def episode_scenario(scenario, index: int):
    """The scenario of demonstration `index`: the same file, its own seed."""
    episode = copy.deepcopy(scenario)
    episode.random_seed = int(np.random.default_rng([scenario.random_seed, index])
                              .integers(2**31))
    return episode


def _holds_almonds(placed) -> bool:
    """A mug, or a container mesh (it has a cavity)."""
    return placed.kind == "mug" or placed.cavity is not None


def _task_objects(world, task: str) -> dict:
    """name -> PlacedObject of the objects the expert acts on."""
    targets = {n: o for n, o in world.objects.items() if o.role == "target"}
    if task == "pour" and not any(_holds_almonds(o) for o in targets.values()):
        raise ValueError("a pour scenario needs a target that holds things: a mug, or a mesh "
                         "with mesh.container: true, with role target")
    if task == "sweep" and not ({"fruit", "dustpan"} <= {o.kind for o in targets.values()}):
        raise ValueError("a sweep scenario needs a fruit and a dustpan with role target")
    return targets


def plan_for(scenario, world, *, pour_style=None, clear_table: bool = False,
             orange_error: tuple[float, float] = (0.0, 0.0), sweep_variant=None):
    """The expert's plan (pour: `pour_style`, default the demonstrations'
    DEMO_POUR; sweep: `clear_table` and `orange_error`, see
    tasks/sweep/expert.plan_sweep, or a `sweep_variant`
    (tasks/sweep/plan_variants.SweepPlanVariant: the cleared plan with its
    keyword arguments)."""
    from drake_objattn.tasks.pour.expert import DEMO_POUR, plan_pour
    from drake_objattn.tasks.sweep.expert import plan_sweep
    from drake_objattn.world import shapes

    targets = _task_objects(world, scenario.task)
    q0 = np.asarray(scenario.pr2.right_arm_q0, dtype=float)
    if scenario.task == "pour":
        mug = next(o for o in targets.values() if _holds_almonds(o))
        if mug.kind == "mug":
            height = shapes.MUG_PRESETS[mug.variant].height * next(
                p.scale for p in scenario.objects if p.name == mug.name)
        else:  # a container mesh: its frame is the mesh's, the rim its top
            height = mug.cavity.rim_z
        return plan_pour(scenario, mug.X_WO, height, q0, pour_style or DEMO_POUR)
    if scenario.task == "sweep":
        fruit = next(o for o in targets.values() if o.kind == "fruit")
        pan = next(o for o in targets.values() if o.kind == "dustpan")
        options = ({"clear_table": True, **sweep_variant.plan_kwargs()}
                   if sweep_variant is not None else
                   {"clear_table": clear_table, "orange_error": orange_error})
        return plan_sweep(scenario, fruit.X_WO.translation()[:2], pan.X_WO,
                          world.table_top_z, q0, **options)
    raise ValueError(f"no expert for task {scenario.task!r} (pour or sweep)")


@dataclasses.dataclass
class ExpertRig:
    """A built diagram: world + perception + expert controller."""

    diagram: object
    parts: object
    featurizer: object
    controller: object
    plan: object


def build_expert_rig(scenario, perception, *, meshcat=None, pour_style=None,
                     clear_table: bool = False,
                     orange_error: tuple[float, float] = (0.0, 0.0), sweep_variant=None,
                     camera: bool = True, torque_noise: float = 0.0) -> ExpertRig:
    """The expert tracking plan_for's plan (`pour_style`, `clear_table`,
    `orange_error`, `sweep_variant`). `camera=False` (no perception): the
    world without the head camera, the same physics at less cost.
    `torque_noise` > 0: Gaussian torque of that share of each joint's effort
    limit added to the controller's, drawn by Drake's RandomSource and held
    for each control period (CONTROL_DT); seed it with the diagram's
    SetRandomContext."""
    from pydrake.systems.controllers import InverseDynamicsController
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource

    from drake_objattn.diagram import AddObjAttnWorld, AddPerception, export_world_ports
    from drake_objattn.world.counterbalance import make_counterbalance_plant

    builder = DiagramBuilder()
    if perception is not None and not camera:
        raise ValueError("perception needs the camera: camera=False takes perception=None")
    parts = AddObjAttnWorld(builder, scenario, meshcat=meshcat, camera=camera)
    export_world_ports(builder, parts, export_actuation=False)
    featurizer = None if perception is None else AddPerception(builder, parts, perception)[1]
    plan = plan_for(scenario, parts.world, pour_style=pour_style, clear_table=clear_table,
                    orange_error=orange_error, sweep_variant=sweep_variant)
    arm_model, _ = make_counterbalance_plant(scenario, payload=False)
    controller = builder.AddNamedSystem("expert_controller", InverseDynamicsController(
        arm_model, kp=np.full(7, KP), ki=np.zeros(7), kd=np.full(7, KD),
        has_reference_acceleration=False))
    reference = builder.AddNamedSystem(
        "expert_reference", TrajectorySource(plan.trajectory, output_derivative_order=1))
    arm_state = parts.plant.get_state_output_port(parts.world.pr2.arm_instance)
    builder.Connect(arm_state, controller.get_input_port_estimated_state())
    builder.Connect(reference.get_output_port(), controller.get_input_port_desired_state())
    if torque_noise > 0.0:
        from pydrake.common import RandomDistribution
        from pydrake.systems.primitives import Adder, Gain, RandomSource

        from drake_objattn.systems.torque_output import PR2_ARM_EFFORT_LIMITS
        from drake_objattn.timing import CONTROL_DT

        source = builder.AddNamedSystem("torque_noise", RandomSource(
            RandomDistribution.kGaussian, 7, CONTROL_DT))
        scale = builder.AddSystem(Gain(float(torque_noise) * np.asarray(PR2_ARM_EFFORT_LIMITS)))
        total = builder.AddSystem(Adder(2, 7))
        builder.Connect(source.get_output_port(0), scale.get_input_port())
        builder.Connect(controller.get_output_port_control(), total.get_input_port(0))
        builder.Connect(scale.get_output_port(), total.get_input_port(1))
        builder.Connect(total.get_output_port(), parts.actuation_input)
    else:
        builder.Connect(controller.get_output_port_control(), parts.actuation_input)
    if featurizer is not None:
        builder.ExportOutput(featurizer.get_object_hypotheses_output_port(),
                             "perception.object_hypotheses")
    builder.ExportOutput(controller.get_output_port_control(), "pr2.actuation_command")
    diagram = builder.Build()
    diagram.set_name(f"expert_{scenario.task}")
    return ExpertRig(diagram, parts, featurizer, controller, plan)


def record_episode(scenario, perception, *, with_rgb: bool = False, meshcat=None):
    """Runs one demonstration and returns a DemoEpisode."""
    from pydrake.systems.analysis import Simulator

    from drake_objattn.attention.demo_episode import DemoEpisode
    from drake_objattn.timing import EPISODE_S
    from drake_objattn.world.pr2 import TOOL_FRAME

    rig = build_expert_rig(scenario, perception, meshcat=meshcat)
    diagram, plant, world = rig.diagram, rig.parts.plant, rig.parts.world
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    tool = world.pr2.frame(TOOL_FRAME)
    objects = {n: o for n, o in world.objects.items() if o.role in ("target", "distractor")}
    ports = {name: diagram.GetOutputPort(name) for name in (
        "perception.object_hypotheses", "pr2.actuation_command", "camera.label_image",
        "camera.rgb_image")}
    steps = int(round(EPISODE_S / CONTROL_DT))
    rows = {k: [] for k in ("hypotheses", "q", "v", "ee_pos", "ee_vel", "actions", "rgb")}
    gt = {name: [] for name in objects}
    simulator.Initialize()
    for k in range(steps):
        # Just after the control tick: the camera and perception of tick k
        # (at +1, +2 ms) have run.
        simulator.AdvanceTo(k * CONTROL_DT + 3e-3)
        rows["hypotheses"].append(ports["perception.object_hypotheses"].Eval(context))
        x = plant.GetPositionsAndVelocities(plant_context, world.pr2.arm_instance)
        rows["q"].append(x[:7])
        rows["v"].append(x[7:])
        X_WT = plant.CalcRelativeTransform(plant_context, plant.world_frame(), tool)
        V_WT = tool.CalcSpatialVelocityInWorld(plant_context)
        rows["ee_pos"].append(X_WT.translation())
        rows["ee_vel"].append(V_WT.translational())
        rows["actions"].append(np.array(ports["pr2.actuation_command"].Eval(context)))
        label = np.asarray(ports["camera.label_image"].Eval(context).data[..., 0])
        for name, box in gt_boxes_from_label(label, objects).items():
            gt[name].append(box)
        if with_rgb:
            rows["rgb"].append(np.array(ports["camera.rgb_image"].Eval(context).data[..., :3]))
    ee = np.asarray(rows["ee_pos"])
    displacement = np.vstack([ee[1:] - ee[:-1], np.zeros((1, 3))])
    attrs = {
        "task": scenario.task,
        "objects": {n: {"kind": o.kind, "variant": o.variant, "role": o.role,
                        "xyz": o.X_WO.translation().round(4).tolist()}
                    for n, o in world.objects.items()},
        "scenario_seed": int(scenario.random_seed),
    }
    # Judged at the episode's end, as objattn evaluate judges a rollout.
    simulator.AdvanceTo(EPISODE_S)
    outcome = episode_outcome(scenario, plant, world, plant_context)
    if outcome is not None:  # the demo file's rewards (attention/demo_robomimic.py)
        attrs.update(success=bool(outcome["success"]), outcome=outcome)
    return DemoEpisode(
        hypotheses=rows["hypotheses"], q=np.asarray(rows["q"]), v=np.asarray(rows["v"]),
        ee_pos=ee, ee_vel=np.asarray(rows["ee_vel"]), actions=np.asarray(rows["actions"]),
        next_ee_displacement=displacement,
        gt_boxes={n: np.asarray(b, np.float32) for n, b in gt.items()},
        rgb=np.asarray(rows["rgb"], np.uint8) if with_rgb else None, attrs=attrs)


def episode_outcome(scenario, plant, world, plant_context) -> dict | None:
    """The task's success check at the end of a demonstration (envs/outcome.py:
    the almond counts or where the orange lies, with "success"; None for a
    scenario it cannot judge, e.g. a pour without almonds)."""
    from drake_objattn.envs.outcome import Judge
    from drake_objattn.tasks.scenario_checks import check_task_scenario

    try:
        check_task_scenario(scenario)
    except ValueError:
        return None
    return Judge(scenario, plant, world)(plant_context)


_PERCEPTIONS: dict = {}  # PerceptionConfig repr -> Perception, once per process


def record_job(job):
    """(scenario, index, PerceptionConfig, with_rgb) -> DemoEpisode of
    demonstration `index`, or the PlanningError's message (a str) when its
    draw is not reachable. Runs in any worker (executor.map_jobs)."""
    import torch

    from drake_objattn.perception.loaded_models import Perception
    from drake_objattn.tasks.planning import PlanningError

    scenario, index, config, with_rgb = job
    torch.set_num_threads(1)
    key = repr(config)
    if key not in _PERCEPTIONS:
        _PERCEPTIONS[key] = Perception(config)
    try:
        return record_episode(episode_scenario(scenario, index), _PERCEPTIONS[key],
                              with_rgb=with_rgb)
    except PlanningError as e:
        return f"{index}: {e}"


def collect_demos(scenario, *, num: int, out, scenario_text: str, perception=None,
                  with_rgb: bool = False, progress: bool = True, workers: int = 1) -> dict:
    """Records `num` demonstrations and writes them atomically to `out`.

    Draws 0, 1, 2, ... are recorded (through executor.map_jobs, `workers`)
    in rounds of the draws still needed; the demos are the first `num`
    reachable draws in order, whatever ran them."""
    from tqdm import tqdm

    from drake_objattn import __version__, executor
    from drake_objattn.attention.demo_writer import write_demos
    from drake_objattn.perception.loaded_models import Perception

    if num <= 0:
        raise ValueError(f"num={num!r} must be > 0")
    perception = perception or Perception()
    _PERCEPTIONS[repr(perception.config)] = perception
    episodes, skipped, failed = [], [], []
    index = 0
    bar = tqdm(total=num, desc=f"demos {scenario.task}", unit="demo", disable=not progress)
    while len(episodes) < num:
        if index >= 4 * num:
            raise RuntimeError(f"only {len(episodes)} of {num} demonstrations were reachable "
                               f"after {index} draws (skipped: {skipped[:5]})")
        draws = range(index, min(4 * num, index + num - len(episodes)))
        jobs = [(scenario, i, perception.config, with_rgb) for i in draws]
        results = executor.map_jobs(record_job, jobs, workers=workers)
        for i, result in zip(draws, results):
            if len(episodes) == num:
                break
            index = i + 1
            if isinstance(result, str):
                skipped.append(result)
            elif isinstance(result, executor.JobFailure):
                failed.append({**result.as_dict(), "draw": i})
            else:
                episodes.append(result)
                bar.update(1)
    bar.close()
    write_demos(out, episodes, scenario_text=scenario_text, seed=int(scenario.random_seed),
                code_version=__version__, env_meta={"task": scenario.task,
                                                    "control_dt": CONTROL_DT,
                                                    "featurizer": perception.featurizer_spec()})
    return {"demos": len(episodes), "skipped": skipped, "out": str(out),
            "steps_per_demo": int(len(episodes[0].q)), **executor.describe(workers),
            "failed_jobs": failed}
