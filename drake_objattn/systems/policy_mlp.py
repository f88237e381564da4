"""PolicyMlp: the global policy pi_theta as a sample-and-hold Drake system."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_objattn.timing import CONTROL_DT


class PolicyMlp(LeafSystem):
    """(robot_features, nu) -> torque_command, held between control ticks.

    .. pydrake_system::

        name: PolicyMlp
        input_ports:
        - robot_features
        - nu
        - feature_points
        output_ports:
        - torque_command

    ``robot_features`` is (q, v, tool position, tool velocity) (20,), ``nu``
    the TaskAttention output (M * 5: box + probability per vector; the
    probabilities are not fed to the network). With ``num_vectors = 0`` (the
    no-vision baseline) the ``nu`` port has size 0. ``feature_points`` is
    the raw-pixel baseline's input in place of nu (the FeaturePoints output,
    feature_dim numbers; size 0 for the other policies). A periodic unrestricted
    update at ``period`` (offset after the perception chain of the same
    tick) evaluates the 4x80 network; the output is a state port (no direct
    feedthrough: the network runs 20 times per simulated second, not at
    every output evaluation).
    """

    def __init__(self, *, policy, period: float = CONTROL_DT, offset: float = 4e-3):
        super().__init__()
        if period <= 0:
            raise ValueError(f"period={period!r} must be > 0")
        self._policy = policy
        self._period, self._offset = float(period), float(offset)
        self._m = int(policy.config.num_vectors)
        self._features_port = self.DeclareVectorInputPort("robot_features", 20)
        self._nu_port = self.DeclareVectorInputPort("nu", 5 * self._m)
        self._k = int(policy.config.feature_dim)
        self._points_port = self.DeclareVectorInputPort("feature_points", self._k)
        self._torque_state = self.DeclareDiscreteState(policy.config.num_torques)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self._torque_port = self.DeclareStateOutputPort("torque_command", self._torque_state)

    @property
    def update_times(self) -> tuple[float, float]:
        """(period, offset) [s] of the network's update: when the command changes."""
        return self._period, self._offset

    def get_robot_features_input_port(self):
        return self._features_port

    def get_nu_input_port(self):
        return self._nu_port

    def get_feature_points_input_port(self):
        return self._points_port

    def get_torque_command_output_port(self):
        return self._torque_port

    def _update(self, context, state):
        features = self._features_port.Eval(context)
        nu = (np.asarray(self._nu_port.Eval(context)).reshape(self._m, 5)[:, :4] if self._m
              else np.zeros((0, 4)))  # the no-vision policy's nu port is empty and may float
        points = self._points_port.Eval(context) if self._k else None  # empty: may float
        torque = self._policy.act(features, nu, points)
        state.get_mutable_discrete_state(self._torque_state).SetFromVector(torque)
