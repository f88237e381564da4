"""Counterbalance: the torque the PR2's spring counterbalance adds to the arm."""

from __future__ import annotations

from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder


class Counterbalance(Diagram):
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

    A Diagram around Drake's InverseDynamics in gravity-compensation mode
    (C++): the plant steps 200 times per simulated second and evaluates this
    torque at each step, which as a Python output calculation cost more than
    the rest of the arm's statics (benchmarks/closed_loop_profile.py). The
    torque is the same number, -CalcGravityGeneralizedForces(q), bit for bit.
    """

    def __init__(self, *, controller_plant, arm_instance):
        super().__init__()
        nq = controller_plant.num_positions(arm_instance)
        if nq != 7 or controller_plant.num_positions() != 7:
            raise ValueError(
                f"the controller plant must have exactly the 7 arm positions, "
                f"got {controller_plant.num_positions()}")
        self._plant = controller_plant  # InverseDynamics keeps a pointer to it
        builder = DiagramBuilder()
        gravity = builder.AddNamedSystem("gravity_compensation", InverseDynamics(
            controller_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
        arm_state = builder.ExportInput(gravity.get_input_port_estimated_state(), "arm_state")
        torque = builder.ExportOutput(gravity.get_output_port_generalized_force(), "torque")
        builder.BuildInto(self)
        self._arm_state_port = self.get_input_port(arm_state)
        self._torque_port = self.get_output_port(torque)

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
