"""TorqueOutput: the PR2 arm motors' effort limits and a non-finite-command guard."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

#: The PR2 right-arm motor effort limits [N m], shoulder pan to wrist roll.
PR2_ARM_EFFORT_LIMITS = (30.0, 30.0, 30.0, 30.0, 30.0, 10.0, 10.0)


class TorqueOutput(LeafSystem):
    """torque_command -> actuation clipped to +/- effort_limits, zero once non-finite.

    .. pydrake_system::

        name: TorqueOutput
        input_ports:
        - torque_command
        output_ports:
        - actuation
        - terminated

    ``actuation`` (7,) [N m] is ``torque_command`` clipped element-wise to
    +/- ``effort_limits`` (direct feedthrough). If any entry of the command is
    NaN or inf the whole actuation is zero, at once (the output calculation
    checks the command it is given), and a per-step discrete update latches
    the one-element discrete state behind ``terminated`` to 1 and returns
    ``EventStatus.ReachedTermination``, so ``Simulator.AdvanceTo`` returns
    with ``reason() == kReachedTerminationCondition``. From then on the
    actuation stays zero whatever the command, and every later step reports
    the termination again; only a fresh (default) state clears the latch.

    The per-step discrete update runs after the step's unrestricted updates,
    so a command held by a periodic unrestricted update (the
    LinearGaussianController's ``action``) is caught at the very update time
    it turns non-finite.

    With ``check_period`` the check is a periodic discrete update at
    (``check_period``, ``check_offset``) instead of one per step: give it the
    update times of the system that holds the command (the PolicyMlp's 20 Hz
    and its offset), and the check still runs at the very time the command
    changes (after that update, which is unrestricted), but 20 times per
    simulated second instead of at each of the plant's 200 steps and the
    other systems' events. The command must then change only at those times;
    after a termination, each later check reports it again.

    Only the motor limits are enforced here. The counterbalance torque (the
    world's ``Counterbalance`` system, a spring on the real PR2) is added to
    the plant's actuation separately, beside the motors and outside these
    limits; do not route it through this system.
    """

    def __init__(self, *, effort_limits=PR2_ARM_EFFORT_LIMITS, check_period: float | None = None,
                 check_offset: float = 0.0):
        super().__init__()
        limits = np.asarray(effort_limits, dtype=float)
        if limits.shape != (7,):
            raise ValueError(
                f"effort_limits={effort_limits!r} must have shape (7,), got {limits.shape}")
        if not np.all(np.isfinite(limits)) or np.any(limits <= 0):
            raise ValueError(f"effort_limits={effort_limits!r} must be finite and > 0")
        if check_period is not None and not check_period > 0:
            raise ValueError(f"check_period={check_period!r} must be > 0 (or None: every step)")
        if check_period is not None and not 0 <= check_offset < check_period:
            raise ValueError(f"check_offset={check_offset!r} must be in [0, {check_period!r})")
        self._limits = limits
        self._command_port = self.DeclareVectorInputPort("torque_command", 7)
        self._terminated_state = self.DeclareDiscreteState(1)
        if check_period is None:
            self.DeclarePerStepDiscreteUpdateEvent(self._check_command)
        else:
            self.DeclarePeriodicDiscreteUpdateEvent(check_period, check_offset,
                                                    self._check_command)
        self._actuation_port = self.DeclareVectorOutputPort(
            "actuation", 7, self._calc_actuation,
            prerequisites_of_calc={
                self._command_port.ticket(),
                self.discrete_state_ticket(self._terminated_state)})
        self._terminated_port = self.DeclareStateOutputPort(
            "terminated", self._terminated_state)

    @staticmethod
    def AddToBuilder(*, builder, effort_limits=PR2_ARM_EFFORT_LIMITS, name="torque_output",
                     check_period: float | None = None, check_offset: float = 0.0):
        """Adds a TorqueOutput named `name` to `builder` and returns it."""
        return builder.AddNamedSystem(name, TorqueOutput(
            effort_limits=effort_limits, check_period=check_period, check_offset=check_offset))

    @property
    def effort_limits(self) -> np.ndarray:
        return self._limits.copy()

    def get_torque_command_input_port(self):
        return self._command_port

    def get_actuation_output_port(self):
        return self._actuation_port

    def get_terminated_output_port(self):
        return self._terminated_port

    def is_terminated(self, context) -> bool:
        """Whether the non-finite-command latch is set in `context`."""
        return bool(context.get_discrete_state(self._terminated_state).GetAtIndex(0))

    def _calc_actuation(self, context, output: BasicVector):
        command = self._command_port.Eval(context)
        if self.is_terminated(context) or not np.all(np.isfinite(command)):
            output.SetFromVector(np.zeros(7))
            return
        output.SetFromVector(np.clip(command, -self._limits, self._limits))

    def _check_command(self, context, discrete_state):
        if self.is_terminated(context):
            return EventStatus.ReachedTermination(
                self, f"non-finite torque command latched earlier (t={context.get_time()})")
        command = self._command_port.Eval(context)
        if np.all(np.isfinite(command)):
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._terminated_state).SetAtIndex(0, 1.0)
        return EventStatus.ReachedTermination(
            self, f"non-finite torque command {np.asarray(command)} "
                  f"at t={context.get_time()}; actuation zeroed")
