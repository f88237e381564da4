"""The closed loop of the paper as one Diagram:

    head camera -> RegionProposer -> ObjectFeaturizer -> TaskAttention (W frozen)
      -> PolicyMlp (4x80) -> TorqueOutput (limits, NaN guard) -> PR2 arm

RobotFeatures gives the policy (q, v, tool position, tool velocity). The
camera and perception run at the camera's rate (10 Hz), TaskAttention and the
policy at the control rate (20 Hz), each a sample-and-hold system offset just
after the stage it reads. Trained models are loaded by the caller.

The raw-pixel baseline (a policy with feature_dim > 0) replaces the
proposer, featurizer and attention with one FeaturePoints system (frozen
conv layers + spatial softmax, latched on the first frame as nu is):

    head camera -> FeaturePoints -> PolicyMlp (2x40) -> TorqueOutput -> PR2 arm
"""

from __future__ import annotations

import dataclasses

from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_objattn.diagram import (
    AddObjAttnWorld,
    AddPerception,
    ObjAttnStation,
    export_world_ports,
    make_station,
)
from drake_objattn.systems.policy_mlp import PolicyMlp
from drake_objattn.systems.robot_features import RobotFeatures
from drake_objattn.systems.task_attention import TaskAttention
from drake_objattn.systems.torque_output import TorqueOutput
from drake_objattn.timing import CONTROL_DT


def AddFeaturePoints(builder, parts, perception, *, latch: bool = True):
    """The FeaturePoints system on the head camera at the camera's rate; with
    an on-demand camera a CameraSampler holds its colour image and, with
    `latch`, stops rendering once the points are latched."""
    from drake_objattn.diagram import AddSampledCamera
    from drake_objattn.systems.feature_points import FeaturePoints

    width, height = parts.camera_info.width(), parts.camera_info.height()
    camera, sampler = AddSampledCamera(builder, parts)
    points = FeaturePoints.AddToBuilder(builder=builder, perception=perception,
                                        camera_port=camera.color_image_output_port(),
                                        width=width, height=height, period=camera.period(),
                                        latch=latch)
    if sampler is not None and latch:
        builder.Connect(points.get_latched_output_port(), sampler.get_hold_input_port())
    return points


@dataclasses.dataclass(frozen=True)
class ClosedLoop:
    station: ObjAttnStation
    diagram: Diagram
    attention: TaskAttention | None
    policy: PolicyMlp
    torque_output: TorqueOutput


def MakeClosedLoopDiagram(scenario, *, perception, attention_model, policy,
                          meshcat=None, lazy_perception: bool = True,
                          hold_below: float | None = None) -> ClosedLoop:
    """The world with perception, attention and policy closing the loop.
    With a no-vision policy (num_vectors = 0) the perception chain is left
    out and the policy sees only the robot. With a raw-pixel policy
    (policy.config.feature_dim > 0) `perception` is the
    perception.loaded_models.RawPixelPerception its file carries and
    `attention_model` must be None.

    `lazy_perception` (default): the camera renders on demand and only its
    colour image, and the camera, proposer and attention stop once nu is
    latched (the same nu, the same rollout: benchmarks/closed_loop_profile.py
    measures the difference). False is the loop as first built: a discrete
    camera rendering colour, depth and label at every frame and the proposer
    running on every frame (benchmarks' baseline).

    nu's timing follows the task: latched on the first frame for the pour
    (the scene is static), following every frame for the sweep (the orange
    rolls), with TaskAttention's hold of the last confident box below
    `hold_below` (default tasks/sweep/gps.HOLD_BELOW, the threshold the
    policy's training nu used; 0: no hold, the raw argmax of every frame)."""
    builder = DiagramBuilder()
    # The camera renders on demand: its colour image is sampled at the
    # camera's rate only until nu is latched (diagram.AddPerception), and
    # nothing renders for a no-vision policy.
    parts = AddObjAttnWorld(builder, scenario, meshcat=meshcat,
                            camera="on_demand" if lazy_perception else "discrete")
    export_world_ports(builder, parts, export_actuation=False)
    arm_state = parts.plant.get_state_output_port(parts.world.pr2.arm_instance)
    features = RobotFeatures.AddToBuilder(builder=builder, scenario=scenario,
                                          arm_state_port=arm_state)
    mlp = builder.AddNamedSystem("policy", PolicyMlp(policy=policy, period=CONTROL_DT))
    builder.Connect(features.get_robot_features_output_port(),
                    mlp.get_robot_features_input_port())
    attention = None
    if policy.config.raw_pixels:
        if attention_model is not None:
            raise ValueError("a raw-pixel policy sees feature points, not an attention's nu")
        points = AddFeaturePoints(builder, parts, perception, latch=True)
        builder.Connect(points.get_feature_points_output_port(),
                        mlp.get_feature_points_input_port())
        builder.ExportOutput(points.get_feature_points_output_port(), "feature_points")
    if policy.config.num_vectors > 0:
        if attention_model is None or attention_model.config.num_vectors != policy.config.num_vectors:
            raise ValueError("the policy needs an attention model with "
                             f"{policy.config.num_vectors} vectors")
        from drake_objattn.attention.pipeline import attention_featurizer_spec

        wanted, have = attention_featurizer_spec(attention_model), perception.featurizer_spec()
        if wanted != have:
            raise ValueError(f"the attention was trained on f(o) {wanted}, the perception "
                             f"computes {have}; build it with attention.pipeline.perception_for")
        latch = scenario.task != "sweep"
        if not latch and hold_below is None:
            from drake_objattn.systems.task_attention import SWEEP_HOLD_BELOW as HOLD_BELOW

            hold_below = HOLD_BELOW
        _, featurizer = AddPerception(builder, parts, perception, latch=latch,
                                      latch_proposals=lazy_perception and latch)
        attention = builder.AddNamedSystem("task_attention", TaskAttention(
            model=attention_model, width=parts.camera_info.width(),
            height=parts.camera_info.height(), period=CONTROL_DT, latch=latch,
            hypotheses_held=lazy_perception and latch,
            hold_below=None if latch or not hold_below else hold_below))
        builder.Connect(featurizer.get_object_hypotheses_output_port(),
                        attention.get_object_hypotheses_input_port())
        builder.Connect(attention.get_nu_output_port(), mlp.get_nu_input_port())
        builder.ExportOutput(attention.get_nu_output_port(), "attention.nu")
        builder.ExportOutput(featurizer.get_object_hypotheses_output_port(),
                             "perception.object_hypotheses")
    # The command changes only at the policy's updates: the non-finite check
    # runs then, not at every plant step.
    period, offset = mlp.update_times
    torque = TorqueOutput.AddToBuilder(builder=builder, effort_limits=parts.world.pr2.effort_limits,
                                       check_period=period, check_offset=offset)
    builder.Connect(mlp.get_torque_command_output_port(), torque.get_torque_command_input_port())
    builder.Connect(torque.get_actuation_output_port(), parts.actuation_input)
    builder.ExportOutput(torque.get_terminated_output_port(), "policy.terminated")
    builder.ExportOutput(torque.get_actuation_output_port(), "pr2.actuation_applied")
    diagram = builder.Build()
    diagram.set_name(f"objattn_closed_loop_{scenario.task}")
    station = make_station(diagram, parts, scenario)
    return ClosedLoop(station=station, diagram=diagram, attention=attention, policy=mlp,
                      torque_output=torque)
