"""RobotFeatures: the policy's view of the robot."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_objattn.world.pr2 import TOOL_FRAME


class RobotFeatures(LeafSystem):
    """arm_state (q, v) -> robot_features (q, v, p_WT, v_WT): 20 numbers.

    .. pydrake_system::

        name: RobotFeatures
        input_ports:
        - arm_state
        output_ports:
        - robot_features

    p_WT and v_WT are the position and translational velocity of
    r_gripper_tool_frame in the world, computed on the arm model (a scratch
    context in a cache entry). Direct feedthrough (kinematics only).
    """

    def __init__(self, *, arm_model, pr2):
        super().__init__()
        if arm_model.num_positions() != 7:
            raise ValueError(f"the arm model must have 7 positions, got {arm_model.num_positions()}")
        self._plant = arm_model
        self._tool = pr2.frame(TOOL_FRAME)
        self._arm_state_port = self.DeclareVectorInputPort("arm_state", 14)
        self._scratch = self.DeclareCacheEntry(
            description="arm model scratch context",
            value_producer=ValueProducer(
                allocate=AbstractValue.Make(arm_model.CreateDefaultContext()).Clone,
                calc=lambda context, value: None),
            prerequisites_of_calc={self.nothing_ticket()})
        self._features_port = self.DeclareVectorOutputPort(
            "robot_features", 20, self._calc, prerequisites_of_calc={self._arm_state_port.ticket()})

    @staticmethod
    def AddToBuilder(*, builder, scenario, arm_state_port, name="robot_features"):
        from drake_objattn.world.counterbalance import make_counterbalance_plant

        arm_model, pr2 = make_counterbalance_plant(scenario, payload=False)
        system = builder.AddNamedSystem(name, RobotFeatures(arm_model=arm_model, pr2=pr2))
        builder.Connect(arm_state_port, system.get_arm_state_input_port())
        return system

    def get_arm_state_input_port(self):
        return self._arm_state_port

    def get_robot_features_output_port(self):
        return self._features_port

    def _calc(self, context, output: BasicVector):
        x = self._arm_state_port.Eval(context)
        scratch = self._scratch.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()
        self._plant.SetPositionsAndVelocities(scratch, x)
        p = self._plant.CalcRelativeTransform(scratch, self._plant.world_frame(),
                                              self._tool).translation()
        v = self._tool.CalcSpatialVelocityInWorld(scratch).translational()
        output.SetFromVector(np.concatenate([x, p, v]))
