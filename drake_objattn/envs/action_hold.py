"""ActionHold: the environment's action, held as PolicyMlp holds its torques."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_objattn.timing import CONTROL_DT

#: PolicyMlp's offset after each control tick [s] (its default `offset`): the
#: environment's steps start there, so that an action enters the plant at the
#: same instants as the closed loop's torques (tests/test_envs.py checks the two agree).
POLICY_OFFSET = 4e-3


class ActionHold(LeafSystem):
    """action (fixed by the environment) -> torque_command, sampled at the control rate.

    .. pydrake_system::

        name: ActionHold
        input_ports:
        - action
        output_ports:
        - torque_command

    A periodic unrestricted update at (CONTROL_DT, POLICY_OFFSET) copies the
    action into a discrete state, which the output port reads: PolicyMlp's
    timing, with the network replaced by whatever the caller fixed on the
    input. The state starts at zero torque (PolicyMlp's too).
    """

    def __init__(self, *, size: int = 7, period: float = CONTROL_DT,
                 offset: float = POLICY_OFFSET):
        super().__init__()
        self._action_port = self.DeclareVectorInputPort("action", size)
        self._state = self.DeclareDiscreteState(size)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self._torque_port = self.DeclareStateOutputPort("torque_command", self._state)

    def get_action_input_port(self):
        return self._action_port

    def get_torque_command_output_port(self):
        return self._torque_port

    def _update(self, context, state):
        action = np.asarray(self._action_port.Eval(context), dtype=float)
        state.get_mutable_discrete_state(self._state).SetFromVector(action)
