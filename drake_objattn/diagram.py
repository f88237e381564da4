"""MakeObjAttnDiagram: the PR2 tabletop world as one Drake Diagram.

Subsystems (all named): ``plant`` (MultibodyPlant, discrete), ``scene_graph``,
``camera`` (the head RgbdSensor, sample-and-hold at scenario.camera.fps) and,
when a Meshcat is given, ``meshcat_visualizer``.

Exported ports (stable names used by later issues and the CLI):

* inputs: ``pr2.actuation`` (7 right-arm torques [N m], chain order; the
  plant clips them to the effort limits; the ``counterbalance`` torque is
  applied beside them as a generalized force, outside those limits)
* outputs: ``camera.rgb_image`` (ImageRgba8U), ``camera.depth_image``
  (ImageDepth32F), ``camera.label_image`` (ImageLabel16I), ``camera.body_pose``
  (X_WB of the camera body), ``pr2.state`` (q, v of the 7 arm joints),
  ``plant.state``, ``plant.body_poses``, ``query_object``,
  ``contact_results``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    RenderCameraCore,
    RenderEngineVtkParams,
    Role,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain
from pydrake.systems.sensors import CameraInfo, RgbdSensor, RgbdSensorDiscrete

from drake_objattn.scenario import CameraConfig, LightingConfig, Scenario
from drake_objattn.systems.counterbalance import Counterbalance
from drake_objattn.systems.dustpan_mover import DustpanMover
from drake_objattn.world.counterbalance import payload_in_bottle
from drake_objattn.world.dustpan_move import world_dustpan_move
from drake_objattn.world.pr2 import RIGHT_ARM_JOINTS, filter_collisions_within
from drake_objattn.world.scene import World, add_world, filter_table_contacts

RENDERER_NAME = "objattn_vtk"
#: [m/s] The contact solver's friction regularization: slip below it is
#: treated as stiction. Drake's default is 1e-4; at 1e-3 the solver needs 6.2
#: Newton iterations per step of a pour instead of 13.1 (the almonds' sliding
#: contacts set the count: 2 without them), 41 % fewer instructions, with the
#: pour and sweep outcomes unchanged within their intervals
#: (benchmarks/plant_instructions.py, docs/speed.md). Nothing here is held
#: by friction (the bottle and brush are welded to the gripper); what rests
#: on a slope may creep at up to this speed.
STICTION_TOLERANCE = 1e-3


def make_lights(lighting: LightingConfig) -> list:
    """A key light fixed in the world plus a light along the camera's view.
    The default key comes from the robot's right and above. Measured on our
    mug renders (7 mugs x 3 yaws, Kinect frame): a mug/cup ImageNet class was
    in EfficientNet-Lite0's top 5 for 11 of 21 crops, against 5 of 21 with
    Drake's default headlight alone (which renders objects flat)."""
    from pydrake.geometry import LightParameter

    return [
        LightParameter(type="directional", direction=list(lighting.key_direction),
                       intensity=lighting.key_intensity, frame="world"),
        LightParameter(type="directional", direction=[0.0, 0.0, 1.0],
                       intensity=lighting.camera_intensity, frame="camera"),
    ]


@dataclasses.dataclass(frozen=True)
class ObjAttnStation:
    """The built diagram and handles into it."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    world: World
    camera_info: CameraInfo
    X_WC: RigidTransform  # head camera (optical frame) in the world at the default state
    meshcat_visualizer: MeshcatVisualizer | None
    scenario: Scenario


def make_camera_info(camera: CameraConfig) -> CameraInfo:
    """Ideal pinhole with the configured horizontal FOV, square pixels and the
    principal point at the image centre."""
    focal = camera.width / (2.0 * np.tan(np.deg2rad(camera.horizontal_fov_deg) / 2.0))
    return CameraInfo(width=camera.width, height=camera.height, focal_x=focal, focal_y=focal,
                      center_x=camera.width / 2.0 - 0.5, center_y=camera.height / 2.0 - 0.5)


def _add_camera(builder, plant, scene_graph, world: World, camera: CameraConfig, *,
                on_demand: bool = False):
    info = make_camera_info(camera)
    core = RenderCameraCore(RENDERER_NAME, info, ClippingRange(camera.clip_near, camera.clip_far),
                            RigidTransform())
    color = ColorRenderCamera(core, False)
    depth = DepthRenderCamera(core, DepthRange(camera.clip_near, camera.clip_far))
    frame = world.pr2.frame(camera.frame)
    X_BC = frame.GetFixedPoseInBodyFrame()
    parent_id = plant.GetBodyFrameIdOrThrow(frame.body().index())
    sensor = RgbdSensor(parent_id=parent_id, X_PB=X_BC, color_camera=color, depth_camera=depth)
    if on_demand:  # renders when an output is evaluated (see AddPerception)
        builder.AddNamedSystem("camera", sensor)
        builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
        return sensor, info
    discrete = builder.AddNamedSystem(
        "camera", RgbdSensorDiscrete(sensor=sensor, period=1.0 / camera.fps,
                                     render_label_image=True))
    builder.Connect(scene_graph.get_query_output_port(), discrete.query_object_input_port())
    return discrete, info


def _set_default_arm_and_almonds(plant: MultibodyPlant, world: World) -> None:
    """Arm at q0; almonds at their start offsets in the bottle at that posture."""
    for name, q in zip(RIGHT_ARM_JOINTS, world.pr2.q0):
        plant.GetJointByName(name, world.pr2.arm_instance).set_default_angle(q)
    if not world.almonds:
        return
    context = plant.CreateDefaultContext()
    X_WB = plant.EvalBodyPoseInWorld(context, world.held_body)
    for body, p_BA in zip(world.almonds, world.almond_offsets):
        plant.SetDefaultFloatingBaseBodyPose(body, X_WB @ RigidTransform(p_BA))


def needs_counterbalance(scenario: Scenario) -> bool:
    """The torque term is needed to compensate gravity, or to carry almonds
    when the arm itself is gravity-free."""
    mode = scenario.pr2.counterbalance
    return mode == "compensation" or (mode == "gravity_off" and payload_in_bottle(scenario)[0] > 0)


def arm_velocity_selector(plant: MultibodyPlant, arm_instance) -> np.ndarray:
    """(nv, 7) matrix placing the arm's 7 generalized forces in the plant's
    full generalized-force vector."""
    B = np.zeros((plant.num_velocities(), plant.num_velocities(arm_instance)))
    for column, name in enumerate(RIGHT_ARM_JOINTS):
        B[plant.GetJointByName(name, arm_instance).velocity_start(), column] = 1.0
    return B


@dataclasses.dataclass(frozen=True)
class WorldParts:
    """Handles of the world's systems inside a DiagramBuilder (before Build)."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    world: World
    camera: RgbdSensorDiscrete
    camera_info: CameraInfo
    actuation_input: object  # the input port taking the 7 arm torques
    meshcat_visualizer: MeshcatVisualizer | None
    scenario_camera_fps: float = 10.0
    # The scenario's dustpan move (world/dustpan_move.DustpanMovePlan), if any.
    dustpan_move: object = None


def AddObjAttnWorld(builder: DiagramBuilder, scenario: Scenario, *,
                    meshcat: Meshcat | None = None, camera: bool | str = True) -> WorldParts:
    """Adds plant + scene graph + head camera (+ Meshcat) + counterbalance.

    `camera`: True (or "discrete") is RgbdSensorDiscrete, rendering colour,
    depth and label at every tick of scenario.camera.fps; "on_demand" is the
    bare RgbdSensor, rendering only what is evaluated (AddPerception then
    samples its colour image with a CameraSampler); False leaves the camera
    out (the parts' camera and camera_info are None: the plant alone)."""
    if camera not in (True, False, "discrete", "on_demand"):
        raise ValueError(f"camera={camera!r} must be True, False, 'discrete' or 'on_demand'")
    plant_config = MultibodyPlantConfig(time_step=scenario.plant_time_step,
                                        discrete_contact_approximation="lagged",
                                        stiction_tolerance=STICTION_TOLERANCE)
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(
        RenderEngineVtkParams(lights=make_lights(scenario.lighting))))

    world = add_world(plant, scenario)
    arm_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(world.pr2.arm_instance)]
    filter_collisions_within(plant, scene_graph, [*world.pr2.collision_bodies, *arm_bodies])
    filter_table_contacts(plant, scene_graph, world)
    plant.Finalize()
    _set_default_arm_and_almonds(plant, world)

    camera, info = (_add_camera(builder, plant, scene_graph, world, scenario.camera,
                                on_demand=camera == "on_demand")
                    if camera else (None, None))

    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat,
            MeshcatVisualizerParams(role=Role.kIllustration, prefix="visual"))
        visualizer.set_name("meshcat_visualizer")

    if needs_counterbalance(scenario):
        # The spring acts beside the motors, so its torque enters as an applied
        # generalized force: the plant's actuator effort limits do not clip it.
        counterbalance = Counterbalance.AddToBuilder(builder=builder, scenario=scenario)
        to_generalized = builder.AddNamedSystem(
            "counterbalance_to_generalized_force",
            MatrixGain(arm_velocity_selector(plant, world.pr2.arm_instance)))
        builder.Connect(plant.get_state_output_port(world.pr2.arm_instance),
                        counterbalance.get_arm_state_input_port())
        builder.Connect(counterbalance.get_torque_output_port(), to_generalized.get_input_port())
        builder.Connect(to_generalized.get_output_port(),
                        plant.get_applied_generalized_force_input_port())
    move = world_dustpan_move(scenario, world)
    if move is not None:
        (pan,) = [o for o in world.objects.values() if o.kind == "dustpan" and o.role == "target"]
        DustpanMover.AddToBuilder(builder=builder, plant=plant, dustpan=pan.body.name(), plan=move)
    return WorldParts(plant=plant, scene_graph=scene_graph, world=world, camera=camera,
                      camera_info=info,
                      actuation_input=plant.get_actuation_input_port(world.pr2.arm_instance),
                      meshcat_visualizer=visualizer, scenario_camera_fps=scenario.camera.fps,
                      dustpan_move=move)


def AddSampledCamera(builder: DiagramBuilder, parts: WorldParts, *, depth: bool = False):
    """(camera, sampler): the head camera as a system with a colour image
    port and a period. An on-demand camera (RgbdSensor) gets a CameraSampler
    that holds its colour image (and with `depth` its depth image) at the
    camera's rate (`sampler`, whose hold input stops the rendering); a
    discrete camera is used as it is (sampler None)."""
    from drake_objattn.systems.camera_sampler import CameraSampler

    if not isinstance(parts.camera, RgbdSensor):
        return parts.camera, None
    sampler = builder.AddNamedSystem("camera_sampler", CameraSampler(
        width=parts.camera_info.width(), height=parts.camera_info.height(),
        period=1.0 / parts.scenario_camera_fps, depth=depth))
    builder.Connect(parts.camera.color_image_output_port(), sampler.get_rgb_image_input_port())
    if depth:
        builder.Connect(parts.camera.depth_image_32F_output_port(),
                        sampler.get_depth_image_input_port())
    return sampler, sampler


def AddPerception(builder: DiagramBuilder, parts: WorldParts, perception, *,
                  period: float | None = None, latch: bool = False,
                  latch_proposals: bool | None = None):
    """RegionProposer + ObjectFeaturizer on the head camera (and its depth
    image, when the perception reads depth), at the camera's rate by default (`latch`: proposals and f(o) held from the first frame
    with hypotheses). With an on-demand camera a CameraSampler holds its
    colour image at the camera's rate, and with `latch` it stops rendering
    once the proposals are latched (`latch_proposals`, default `latch`: the
    proposer holds its first frame with hypotheses too). Returns (proposer,
    featurizer)."""
    from drake_objattn.systems.object_featurizer import ObjectFeaturizer
    from drake_objattn.systems.region_proposer import RegionProposer

    width, height = parts.camera_info.width(), parts.camera_info.height()
    uses_depth = bool(getattr(perception, "uses_depth", False))
    camera, sampler = AddSampledCamera(builder, parts, depth=uses_depth)
    period = period or camera.period()
    rgb = camera.color_image_output_port()
    depth = None
    if uses_depth:
        depth = (sampler.depth_image_output_port() if sampler is not None
                 else camera.depth_image_32F_output_port())
    latch_proposals = latch if latch_proposals is None else latch_proposals
    proposer = RegionProposer.AddToBuilder(builder=builder, perception=perception,
                                           camera_port=rgb, width=width, height=height,
                                           period=period, latch=latch_proposals,
                                           depth_port=depth)
    featurizer = ObjectFeaturizer.AddToBuilder(builder=builder, perception=perception,
                                               camera_port=rgb, proposer=proposer, width=width,
                                               height=height, period=period, latch=latch)
    if sampler is not None and latch_proposals:
        builder.Connect(proposer.get_latched_output_port(), sampler.get_hold_input_port())
    return proposer, featurizer


def export_world_ports(builder: DiagramBuilder, parts: WorldParts, *,
                       export_actuation: bool = True) -> None:
    """The stable port names listed in this module's docstring."""
    plant, arm = parts.plant, parts.world.pr2.arm_instance
    if export_actuation:
        builder.ExportInput(parts.actuation_input, "pr2.actuation")
    builder.ExportOutput(plant.get_state_output_port(arm), "pr2.state")
    builder.ExportOutput(plant.get_state_output_port(), "plant.state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "plant.body_poses")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(parts.scene_graph.get_query_output_port(), "query_object")
    camera = parts.camera
    if camera is None:  # AddObjAttnWorld(camera=False): the plant alone
        return
    builder.ExportOutput(camera.color_image_output_port(), "camera.rgb_image")
    builder.ExportOutput(camera.depth_image_32F_output_port(), "camera.depth_image")
    builder.ExportOutput(camera.label_image_output_port(), "camera.label_image")
    builder.ExportOutput(camera.body_pose_in_world_output_port(), "camera.body_pose")


def camera_sensor(diagram):
    """The RgbdSensor of a diagram's head camera ("camera": discrete or on demand)."""
    camera = diagram.GetSubsystemByName("camera")
    return camera if isinstance(camera, RgbdSensor) else camera.sensor()


def make_station(diagram: Diagram, parts: WorldParts, scenario: Scenario) -> ObjAttnStation:
    context = parts.plant.CreateDefaultContext()
    frame = parts.world.pr2.frame(scenario.camera.frame)
    X_WC = parts.plant.CalcRelativeTransform(context, parts.plant.world_frame(), frame)
    return ObjAttnStation(diagram=diagram, plant=parts.plant, scene_graph=parts.scene_graph,
                          world=parts.world, camera_info=parts.camera_info, X_WC=X_WC,
                          meshcat_visualizer=parts.meshcat_visualizer, scenario=scenario)


def MakeObjAttnDiagram(scenario: Scenario, *, meshcat: Meshcat | None = None,
                       perception=None) -> ObjAttnStation:
    """Builds plant + scene graph + head camera (+ Meshcat) for `scenario`.
    With a `perception` (perception.loaded_models.Perception), the RegionProposer
    and ObjectFeaturizer run on the head camera and their hypotheses are
    exported as ``perception.object_hypotheses``."""
    builder = DiagramBuilder()
    parts = AddObjAttnWorld(builder, scenario, meshcat=meshcat)
    export_world_ports(builder, parts)
    if perception is not None:
        _, featurizer = AddPerception(builder, parts, perception)
        builder.ExportOutput(featurizer.get_object_hypotheses_output_port(),
                             "perception.object_hypotheses")
    diagram = builder.Build()
    diagram.set_name(f"objattn_{scenario.task}")
    return make_station(diagram, parts, scenario)
