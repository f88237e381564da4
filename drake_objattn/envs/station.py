"""The environment's Diagram: the closed loop of closed_loop.py with the
policy cut out.

    head camera -> CameraSampler (10 Hz, never held: the observation's frame
                   and, for obs_mode "rgbd" or a perception that reads depth, its depth)
      [-> RegionProposer -> ObjectFeaturizer -> TaskAttention]  (obs_mode "attention")
    action (fixed input) -> ActionHold (20 Hz, PolicyMlp's offset) -> TorqueOutput -> PR2 arm

The world is diagram.AddObjAttnWorld's, with the on-demand camera of
MakeClosedLoopDiagram; the perception chain has the same systems, rates,
offsets and latching as there (nu latched on the first frame with
hypotheses for the pour, following every frame with the hold rule for the
sweep). Unlike the closed loop the camera keeps sampling after nu is
latched: the observation carries every frame.
"""

from __future__ import annotations

import dataclasses

from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_objattn.diagram import AddObjAttnWorld, AddSampledCamera
from drake_objattn.envs.action_hold import ActionHold
from drake_objattn.systems.torque_output import TorqueOutput
from drake_objattn.timing import CONTROL_DT


@dataclasses.dataclass(frozen=True)
class EnvStation:
    """The built diagram and the handles the environment reads and writes."""

    diagram: Diagram
    plant: object
    world: object
    camera_info: object
    sampler: object  # CameraSampler: the observation's frame
    action_hold: ActionHold
    torque_output: TorqueOutput
    attention: object | None  # TaskAttention (obs_mode "attention")


def sweep_hold_below(scenario, hold_below):
    """The TaskAttention hold of the closed loop (None for a latched pour)."""
    if scenario.task != "sweep":
        return None
    if hold_below is None:
        from drake_objattn.systems.task_attention import SWEEP_HOLD_BELOW as HOLD_BELOW

        hold_below = HOLD_BELOW
    return hold_below or None


def make_env_station(scenario, *, perception=None, attention_model=None,
                     hold_below: float | None = None, depth: bool = False) -> EnvStation:
    """The diagram of one environment (`attention_model` with its
    `perception`: the TaskAttention chain whose nu the observation carries;
    `depth`: the sampler holds the depth image too)."""
    from drake_objattn.systems.object_featurizer import ObjectFeaturizer
    from drake_objattn.systems.region_proposer import RegionProposer
    from drake_objattn.systems.task_attention import TaskAttention

    builder = DiagramBuilder()
    parts = AddObjAttnWorld(builder, scenario, camera="on_demand")
    uses_depth = bool(getattr(perception, "uses_depth", False))
    uses_depth = uses_depth and attention_model is not None
    sampler, _ = AddSampledCamera(builder, parts, depth=depth or uses_depth)
    attention = None
    if attention_model is not None:
        latch = scenario.task != "sweep"
        width, height = parts.camera_info.width(), parts.camera_info.height()
        rgb = sampler.color_image_output_port()
        proposer = RegionProposer.AddToBuilder(
            builder=builder, perception=perception, camera_port=rgb, width=width, height=height,
            period=sampler.period(), latch=latch,
            depth_port=sampler.depth_image_output_port() if uses_depth else None)
        featurizer = ObjectFeaturizer.AddToBuilder(
            builder=builder, perception=perception, camera_port=rgb, proposer=proposer,
            width=width, height=height, period=sampler.period(), latch=latch)
        attention = builder.AddNamedSystem("task_attention", TaskAttention(
            model=attention_model, width=width, height=height, period=CONTROL_DT, latch=latch,
            hypotheses_held=latch, hold_below=sweep_hold_below(scenario, hold_below)))
        builder.Connect(featurizer.get_object_hypotheses_output_port(),
                        attention.get_object_hypotheses_input_port())
    hold = builder.AddNamedSystem("action_hold", ActionHold())
    torque = TorqueOutput.AddToBuilder(builder=builder, effort_limits=parts.world.pr2.effort_limits)
    builder.Connect(hold.get_torque_command_output_port(), torque.get_torque_command_input_port())
    builder.Connect(torque.get_actuation_output_port(), parts.actuation_input)
    diagram = builder.Build()
    diagram.set_name(f"objattn_env_{scenario.task}")
    return EnvStation(diagram=diagram, plant=parts.plant, world=parts.world,
                      camera_info=parts.camera_info, sampler=sampler, action_hold=hold,
                      torque_output=torque, attention=attention)
