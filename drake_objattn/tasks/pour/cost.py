"""The pour's GPS cost l(x, u) (`PourCost`): the bottle mouth's position
against the nominal's mouth path relative to the mug, the bottle axis (its
tilt) against the nominal's, joint velocity while pouring and torque;
expanded to second order (Gauss-Newton, with Drake's frame Jacobians)
around any trajectory."""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.tasks.pour.kinematics import ArmKinematics
from drake_objattn.tasks.pour.nominal import Nominal
from drake_objattn.timing import CONTROL_DT


@dataclasses.dataclass(frozen=True)
class PourCostWeights:
    """l_t = w_p(t) |p_m - p*_t|^2 + w_a(t) |a - a*_t|^2 + w_v(t) |v|^2
           + w_q |q - q*_t|^2 + w_qd |v - v*_t|^2 + w_u |u|^2.

    The pour weights apply from `pour_start` [s] (the bottle tilting over
    the mug) to the end; the approach weights before. The small joint-space
    terms toward the nominal (q*, v*) pin the arm's null space (7 joints,
    5 task coordinates) and its light wrist, which the task terms leave
    free; without them the LQR's gains excite the wrist at the 20 Hz step.
    The torque weight sets the local controllers' stiffness: at 1e-3 their
    gains reached 128 N m s/rad and the network could not follow them
    (40-97 mm mouth error after iteration 0), at 0.03 it is 18-60 mm.
    """

    mouth_approach: float = 300.0
    mouth_pour: float = 3000.0
    axis_approach: float = 30.0
    axis_pour: float = 300.0
    velocity_pour: float = 1.0
    joint: float = 10.0
    joint_velocity: float = 0.1
    torque: float = 0.03
    pour_start: float = 2.4


class PourCost:
    """The GPS cost of one condition (see PourCostWeights): the mouth pose
    relative to the mug, from the nominal's mouth path and tilt (planned
    relative to the condition's mug), plus effort."""

    def __init__(self, kinematics: ArmKinematics, nominal: Nominal,
                 weights: PourCostWeights | None = None, *, dt: float = CONTROL_DT):
        self.kin = kinematics
        self.weights = w = weights or PourCostWeights()
        T = len(nominal.x)
        targets = [kinematics.mouth_and_axis(x[:7])[:2] for x in nominal.x]
        self.p_target = np.array([p for p, _ in targets])
        self.a_target = np.array([a for _, a in targets])
        pour = np.arange(T) * dt >= w.pour_start
        self.w_p = np.where(pour, w.mouth_pour, w.mouth_approach)
        self.w_a = np.where(pour, w.axis_pour, w.axis_approach)
        self.w_v = np.where(pour, w.velocity_pour, 0.0)
        self.x_target = np.asarray(nominal.x, float)

    def evaluate(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """(T,) cost of one trajectory."""
        out = np.zeros(len(X))
        for t, (x, u) in enumerate(zip(X, U)):
            p, a, _, _ = self.kin.mouth_and_axis(x[:7])
            out[t] = (self.w_p[t] * np.sum((p - self.p_target[t]) ** 2)
                      + self.w_a[t] * np.sum((a - self.a_target[t]) ** 2)
                      + self.w_v[t] * np.sum(x[7:] ** 2) + self.weights.torque * np.sum(u ** 2)
                      + self.weights.joint * np.sum((x[:7] - self.x_target[t, :7]) ** 2)
                      + self.weights.joint_velocity * np.sum((x[7:] - self.x_target[t, 7:]) ** 2))
        return out

    def mouth_error(self, X: np.ndarray) -> np.ndarray:
        """(T,) |p_m - p*_t| [m]."""
        return np.array([np.linalg.norm(self.kin.mouth_and_axis(x[:7])[0] - self.p_target[t])
                         for t, x in enumerate(X)])

    def expand(self, X: np.ndarray, U: np.ndarray):
        """(C (T, 21, 21), c (T, 21)): l_t(xu) ~ 1/2 xu^T C xu + c^T xu near
        (X, U) (Gauss-Newton: residual Jacobians, no second derivatives)."""
        T = len(X)
        n, m = X.shape[1], U.shape[1]
        C = np.zeros((T, n + m, n + m))
        c = np.zeros((T, n + m))
        for t in range(T):
            q = X[t, :7]
            p, a, Jp, Ja = self.kin.mouth_and_axis(q)
            rp, ra = p - self.p_target[t], a - self.a_target[t]
            H = np.zeros((n + m, n + m))
            g = np.zeros(n + m)
            H[:7, :7] = 2 * (self.w_p[t] * Jp.T @ Jp + self.w_a[t] * Ja.T @ Ja)
            g[:7] = 2 * (self.w_p[t] * Jp.T @ rp + self.w_a[t] * Ja.T @ ra)
            wq, wqd = self.weights.joint, self.weights.joint_velocity
            H[:7, :7] += 2 * wq * np.eye(7)
            g[:7] += 2 * wq * (q - self.x_target[t, :7])
            H[7:14, 7:14] = 2 * (self.w_v[t] + wqd) * np.eye(7)
            g[7:14] = 2 * self.w_v[t] * X[t, 7:] + 2 * wqd * (X[t, 7:] - self.x_target[t, 7:])
            H[n:, n:] = 2 * self.weights.torque * np.eye(m)
            g[n:] = 2 * self.weights.torque * U[t]
            xu = np.concatenate([X[t], U[t]])
            C[t] = H
            c[t] = g - H @ xu
        return C, c
