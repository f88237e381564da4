"""The sweep's GPS cost on the task state (tasks/sweep/task_state.py): the
brush's push re-aimed at where the orange is.

Before the push it is the plan-tracking cost of tasks/sweep/gps.py (PourCost
on the brush's front edge and heading). From the push's start the front
edge's target is the plan's, moved with the orange across the push: the
planned path shifted sideways by how far the orange's centre is, across the
push, from where the plan expects it (o*_t: its start, carried along the
push direction u by the plan's brush once that touches it; n the
horizontal normal to u),

    l_t = w_push (|p_xy - p*_xy - a_t n n^T (o_xy - o*_xy)|^2 + (p_z - p*_z)^2) + ...,

with a_t = 1 until the planned orange reaches the dustpan's lip, falling to
0 over LIP_FADE beyond it (an orange rolling on inside the pan does not pull
the brush in after it). Along the push the target stays the plan's: with
the whole offset (n n^T replaced by the identity) the initial controllers
chased an orange that the push had set rolling, which rolled faster (in a
first trial it went off the table). The term is quadratic in (q, o) with
the front edge's Jacobian, so the LQR's gains get object columns: an orange off the
push moves the commanded brush the same way.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.tasks.pour.cost import PourCost
from drake_objattn.tasks.sweep.task_state import ARM, NUM_STATES, ORANGE_P
from drake_objattn.timing import CONTROL_DT

#: a_t falls from 1 to 0 while the planned orange goes this far [m] past the lip.
LIP_FADE = 0.03


def planned_orange(p_front: np.ndarray, orange0: np.ndarray, direction: np.ndarray, *,
                   touch: float, push_start: int) -> np.ndarray:
    """(T, 3) o*_t: the orange's start, pushed along `direction` (unit, xy)
    as far as the planned front edge p_front (T, 3) has passed the point
    `touch` behind it (never back), from step `push_start` on (before it the
    brush passes over the orange, in the air: along the push it can be
    anywhere)."""
    u = np.array([*np.asarray(direction, float)[:2], 0.0])
    u /= max(np.linalg.norm(u), 1e-9)
    ahead = (p_front - orange0) @ u + touch  # > 0: the front edge pushes the orange
    ahead[:int(push_start)] = 0.0
    progress = np.maximum.accumulate(np.maximum(ahead, 0.0))
    return orange0[None] + progress[:, None] * u[None]


@dataclasses.dataclass(frozen=True)
class ShiftWeights:
    push: float  # w_push
    push_start: float  # [s]


class SweepObjectCost:
    """The cost of one condition on x (23) and u (7); see the module."""

    def __init__(self, plan_cost: PourCost, orange_target: np.ndarray, lip_distance: np.ndarray,
                 weights: ShiftWeights, direction, *, dt: float = CONTROL_DT,
                 shift: float = 1.0):
        """`plan_cost`: PourCost whose front-edge weight is 0 from the push's
        start (this class puts the re-aimed term there); `orange_target`
        (T, 3) o*_t; `lip_distance` (T,) how far [m] the planned orange is
        short of the dustpan's lip (< 0 past it); `direction` (2,) the push's
        (xy); `shift`: a_t's largest value (the share of the orange's
        offset the brush follows)."""
        self.plan, self.weights = plan_cost, weights
        self.o_target = np.asarray(orange_target, float)
        T = len(self.o_target)
        push = np.arange(T) * dt >= weights.push_start
        self.w = np.where(push, weights.push, 0.0)
        self.alpha = shift * np.where(push, np.clip(1.0 + np.asarray(lip_distance) / LIP_FADE, 0.0, 1.0),
                              0.0)
        self.p_target = plan_cost.p_target
        u = np.asarray(direction, float)[:2]
        u = u / max(np.linalg.norm(u), 1e-9)
        n = np.array([-u[1], u[0]])
        self.across = np.outer(n, n)

    def residual(self, t: int, x):
        """(r (3,), J_q (3, 7), J_o (3, 3)) of the re-aimed front edge at x."""
        p, _, Jp, _ = self.plan.kin.mouth_and_axis(x[:7])
        a = self.alpha[t]
        r = p - self.p_target[t]
        r[:2] -= a * self.across @ (x[ORANGE_P][:2] - self.o_target[t, :2])
        J_o = np.zeros((3, 3))
        J_o[:2, :2] = -a * self.across
        return r, Jp, J_o

    def mouth_error(self, X: np.ndarray) -> np.ndarray:
        """(T,) the front edge's distance [m] from the planned path (not re-aimed)."""
        return self.plan.mouth_error(np.asarray(X)[:, ARM])

    def evaluate(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        out = self.plan.evaluate(X[:, ARM], U)
        for t in range(len(X)):
            if self.w[t]:
                r, _, _ = self.residual(t, X[t])
                out[t] += self.w[t] * float(r @ r)
        return out

    def expand(self, X: np.ndarray, U: np.ndarray):
        """(C (T, 30, 30), c (T, 30)), Gauss-Newton as PourCost.expand."""
        T, n, m = len(X), NUM_STATES, U.shape[1]
        C_arm, c_arm = self.plan.expand(X[:, ARM], U)
        idx = np.r_[0:14, n:n + m]
        C = np.zeros((T, n + m, n + m))
        c = np.zeros((T, n + m))
        C[:, idx[:, None], idx[None, :]] = C_arm
        c[:, idx] = c_arm
        for t in range(T):
            if not self.w[t]:
                continue
            r, Jq, Jo = self.residual(t, X[t])
            J = np.zeros((3, n + m))
            J[:, :7], J[:, ORANGE_P] = Jq, Jo
            H = 2 * self.w[t] * J.T @ J
            g = 2 * self.w[t] * J.T @ r
            xu = np.concatenate([X[t], U[t]])
            C[t] += H
            c[t] += g - H @ xu
        return C, c
