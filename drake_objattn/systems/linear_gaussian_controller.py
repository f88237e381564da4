"""LinearGaussianController: GPS's time-varying local controller u_t = K_t x_t + k_t + noise_t."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_objattn.gps.noise import smoothed_noise  # noqa: F401  (re-exported)
from drake_objattn.timing import CONTROL_DT


def _frozen(array) -> np.ndarray:
    array = np.array(array, dtype=float)  # always a copy
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class LinearGaussianGains:
    """One sample's controller: K (T, m, n), k (T, m), noise (T, m); read-only arrays."""

    K: np.ndarray
    k: np.ndarray
    noise: np.ndarray

    def __deepcopy__(self, memo):
        return self  # immutable: Context clones share it


@dataclass(frozen=True)
class ControllerRecord:
    """The (t, x_t, u_t) of every update so far, oldest first.

    Immutable: an update builds a new record (tuples of read-only arrays share
    their entries), so a Context clone or a discarded trial step never sees a
    later update's entries, and copies share it (Drake copies the abstract
    state at every unrestricted update; a deep copy made the 100-step
    episode O(N^2), ~8x slower).
    """

    times: tuple[float, ...] = ()
    states: tuple[np.ndarray, ...] = ()
    actions: tuple[np.ndarray, ...] = ()

    def appended(self, t: float, x: np.ndarray, u: np.ndarray) -> ControllerRecord:
        return ControllerRecord(self.times + (float(t),), self.states + (_frozen(x),),
                                self.actions + (_frozen(u),))

    def __deepcopy__(self, memo):
        return self


class LinearGaussianController(LeafSystem):
    """state -> action = K_i x + k_i + noise_i, sample-and-hold at dt.

    .. pydrake_system::

        name: LinearGaussianController
        input_ports:
        - state
        output_ports:
        - action

    The guided-policy-search local controller. A periodic unrestricted update
    at t = 0, dt, 2 dt, ... reads ``state`` x (num_states,), takes the step
    index i = round(t / dt) clamped to [0, horizon - 1] (the last gains are
    held past the horizon), computes u = K[i] x + k[i] + noise[i], clips it
    to +/- ``effort_limits`` if those are given, holds it in a discrete state
    and appends (t, x, u) to an abstract-state record. ``action``
    (num_inputs,) is a state output port: no direct feedthrough, zero before
    the first update.

    ``noise`` is the action noise itself (in GPS, chol(Sigma_t)^T eps_t for
    pre-drawn, possibly smoothed, eps; see `smoothed_noise`). The gains and
    noise live in an abstract parameter of the Context, so one Diagram serves
    every sample of a worker: `set_controller` swaps them (and clears the
    record and the held action) between simulations. Until it is called the
    controller is all zeros. The recorded u is the applied (clipped) action.
    Resetting a context's parameters (``SetDefaultContext``,
    ``SetTimeStateAndParametersFrom(default_context)``) also resets the gains
    to zero, so per sample: reset the root context, then `set_controller`,
    then ``Simulator.Initialize`` and ``AdvanceTo(T * dt)`` (T updates).
    """

    def __init__(self, *, num_states: int, num_inputs: int, horizon: int, dt: float = CONTROL_DT,
                 effort_limits=None):
        super().__init__()
        for label, value in (("num_states", num_states), ("num_inputs", num_inputs),
                             ("horizon", horizon)):
            if int(value) != value or value < 1:
                raise ValueError(f"{label}={value!r} must be a positive integer")
        if not dt > 0 or not np.isfinite(dt):
            raise ValueError(f"dt={dt!r} must be finite and > 0")
        self._n, self._m, self._T = int(num_states), int(num_inputs), int(horizon)
        self._dt = float(dt)
        self._limits = None
        if effort_limits is not None:
            limits = np.asarray(effort_limits, dtype=float)
            if limits.shape != (self._m,):
                raise ValueError(f"effort_limits={effort_limits!r} must have shape "
                                 f"({self._m},), got {limits.shape}")
            if not np.all(np.isfinite(limits)) or np.any(limits <= 0):
                raise ValueError(f"effort_limits={effort_limits!r} must be finite and > 0")
            self._limits = limits
        self._state_port = self.DeclareVectorInputPort("state", self._n)
        self._gains_param = self.DeclareAbstractParameter(AbstractValue.Make(
            self._make_gains(np.zeros((self._T, self._m, self._n)),
                             np.zeros((self._T, self._m)), None)))
        self._action_state = self.DeclareDiscreteState(self._m)
        self._record_state = self.DeclareAbstractState(AbstractValue.Make(ControllerRecord()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self._update)
        self._action_port = self.DeclareStateOutputPort("action", self._action_state)

    @staticmethod
    def AddToBuilder(*, builder, num_states: int, num_inputs: int, horizon: int,
                     dt: float = CONTROL_DT, effort_limits=None, name="controller"):
        """Adds a LinearGaussianController named `name` to `builder` and returns it."""
        return builder.AddNamedSystem(name, LinearGaussianController(
            num_states=num_states, num_inputs=num_inputs, horizon=horizon, dt=dt,
            effort_limits=effort_limits))

    @property
    def num_states(self) -> int:
        return self._n

    @property
    def num_inputs(self) -> int:
        return self._m

    @property
    def horizon(self) -> int:
        return self._T

    @property
    def dt(self) -> float:
        return self._dt

    def get_state_input_port(self):
        return self._state_port

    def get_action_output_port(self):
        return self._action_port

    def step_index(self, t: float) -> int:
        """round(t / dt) clamped to [0, horizon - 1]: the gains used at time t."""
        return min(max(round(t / self._dt), 0), self._T - 1)

    def set_controller(self, context, K, k, noise=None) -> None:
        """Puts one sample's K (T, m, n), k (T, m), noise (T, m) into `context`.

        ``noise=None`` means zero noise (the nominal controller). Also clears
        the record and the held action. `context` is this system's context
        (use ``GetMyMutableContextFromRoot`` inside a Diagram).
        """
        context.get_mutable_abstract_parameter(self._gains_param).set_value(
            self._make_gains(K, k, noise))
        self.reset_record(context)
        context.get_mutable_discrete_state(self._action_state).SetFromVector(np.zeros(self._m))

    def get_controller(self, context) -> LinearGaussianGains:
        return context.get_abstract_parameter(self._gains_param).get_value()

    def reset_record(self, context) -> None:
        context.get_mutable_abstract_state(self._record_state).set_value(ControllerRecord())

    def get_record(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times (N,), X (N, n), U (N, m)) of the N updates since the last reset."""
        record = context.get_abstract_state(self._record_state).get_value()
        times = np.asarray(record.times, dtype=float)
        X = np.array(record.states).reshape(len(times), self._n)
        U = np.array(record.actions).reshape(len(times), self._m)
        return times, X, U

    def _make_gains(self, K, k, noise) -> LinearGaussianGains:
        T, m, n = self._T, self._m, self._n
        if noise is None:
            noise = np.zeros((T, m))
        arrays = {}
        for label, value, shape in (("K", K, (T, m, n)), ("k", k, (T, m)),
                                    ("noise", noise, (T, m))):
            array = np.asarray(value, dtype=float)
            if array.shape != shape:
                raise ValueError(f"{label} has shape {array.shape}, expected {shape} "
                                 f"(horizon={T}, num_inputs={m}, num_states={n})")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{label} has non-finite entries: {array!r}")
            arrays[label] = _frozen(array)
        return LinearGaussianGains(**arrays)

    def _update(self, context, state):
        t = context.get_time()
        x = np.array(self._state_port.Eval(context), dtype=float)
        gains = self.get_controller(context)
        i = self.step_index(t)
        u = gains.K[i] @ x + gains.k[i] + gains.noise[i]
        if self._limits is not None:
            u = np.clip(u, -self._limits, self._limits)
        state.get_mutable_discrete_state(self._action_state).SetFromVector(u)
        record = state.get_abstract_state(self._record_state).get_value()
        state.get_mutable_abstract_state(self._record_state).set_value(record.appended(t, x, u))
