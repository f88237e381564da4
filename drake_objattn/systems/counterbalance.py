"""Counterbalance: the torque the PR2's spring counterbalance adds to the arm."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer


class Counterbalance(LeafSystem):
    """tau_cb(q) = -tau_g(q) of a controller plant (see world/counterbalance.py).

    .. pydrake_system::

        name: Counterbalance
        input_ports:
        - arm_state
        output_ports:
        - torque

    ``arm_state`` is (q, v) of the 7 right-arm joints; ``torque`` (7,) [N m]
    is added to the commanded torque outside the effort limits. Direct
    feedthrough (a statics term, like a spring), evaluated only from q.
    """

    def __init__(self, *, controller_plant, arm_instance):
        super().__init__()
        self._plant = controller_plant
        self._arm = arm_instance
        self._nq = controller_plant.num_positions(arm_instance)
        if self._nq != 7 or controller_plant.num_positions() != 7:
            raise ValueError(
                f"the controller plant must have exactly the 7 arm positions, "
                f"got {controller_plant.num_positions()}")
        self._arm_state_port = self.DeclareVectorInputPort("arm_state", 2 * self._nq)
        # Scratch plant context in a cache entry (all state stays in the Context).
        model_context = controller_plant.CreateDefaultContext()
        self._scratch = self.DeclareCacheEntry(
            description="controller plant scratch context",
            value_producer=ValueProducer(
                allocate=AbstractValue.Make(model_context).Clone,
                calc=lambda context, value: None),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self._torque_port = self.DeclareVectorOutputPort(
            "torque", self._nq, self._calc_torque,
            prerequisites_of_calc={self._arm_state_port.ticket()})

    @staticmethod
    def AddToBuilder(*, builder, scenario, name="counterbalance"):
        """Builds the controller plant for `scenario` and adds the system."""
        from drake_objattn.world.counterbalance import make_counterbalance_plant

        plant, pr2 = make_counterbalance_plant(scenario)
        return builder.AddNamedSystem(
            name, Counterbalance(controller_plant=plant, arm_instance=pr2.arm_instance))

    def get_arm_state_input_port(self):
        return self._arm_state_port

    def get_torque_output_port(self):
        return self._torque_port

    def _calc_torque(self, context, output: BasicVector):
        x = self._arm_state_port.Eval(context)
        scratch = self._scratch.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()
        self._plant.SetPositions(scratch, x[: self._nq])
        tau_g = self._plant.CalcGravityGeneralizedForces(scratch)
        output.SetFromVector(-np.asarray(tau_g))
