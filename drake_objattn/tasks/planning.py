"""Keyframe planning shared by the scripted demonstrators (stand-ins for
kinesthetic teaching).

They use the privileged object poses. Each expert plans a few keyframes with
Drake's InverseKinematics on the arm model (7 DOF, the held object attached),
joins them by a cubic spline in joint space, and the arm tracks that
reference with torques from an inverse-dynamics controller on the same arm
model. The experts themselves live in ``tasks/pour/expert.py`` and
``tasks/sweep/expert.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.trajectories import PiecewisePolynomial


class PlanningError(RuntimeError):
    """No joint configuration reaches a keyframe (the object is out of reach)."""


@dataclasses.dataclass(frozen=True)
class ExpertPlan:
    times: np.ndarray  # (K,) keyframe times [s]
    q_knots: np.ndarray  # (K, 7)
    trajectory: PiecewisePolynomial  # q(t); .derivative() gives v(t)
    targets: dict  # the keyframe targets, for inspection
    #: Constraints on q (7,) that a trajectory optimisation through the
    #: keyframes keeps along its whole path (tasks/table_clearance.py).
    path_constraints: tuple = ()


#: Spread [rad] of the perturbed initial guesses of solve_arm_ik's restarts.
RESTART_SPREAD = 0.3


def solve_arm_ik(plant, frame, p_W, R_W, q_guess, *, pos_tol=0.003, rot_tol=0.02,
                 q_nominal=None, constraints=(), what: str = "", restarts: int = 0,
                 q_box=None) -> np.ndarray:
    """q (7,) placing `frame` at p_W with orientation R_W (None: any), and
    satisfying `constraints` (Drake Constraints on q, e.g. the arm-table
    clearance of tasks/table_clearance.py).

    The solver is local: from q_guess it can stop in a minimum that misses a
    reachable target. When it fails, `restarts` more solves start from
    q_guess + N(0, RESTART_SPREAD^2) per joint (restart k's draw seeded by k,
    so a call always gives the same q), clipped to the joint limits; the cost
    still pulls toward q_guess (or q_nominal). A call that succeeds at once
    is the same as with restarts=0. `q_box` = (lower, upper) (7,) each:
    bounds on q besides the joint limits (one arm configuration family)."""
    nominal = q_guess if q_nominal is None else q_nominal
    q_guess = np.asarray(q_guess, dtype=float)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    if q_box is not None:
        lower, upper = np.maximum(lower, q_box[0]), np.minimum(upper, q_box[1])
        q_guess = np.clip(q_guess, lower, upper)
    for k in range(int(restarts) + 1):
        guess = q_guess if k == 0 else np.clip(
            q_guess + np.random.default_rng(k).normal(0.0, RESTART_SPREAD, q_guess.shape),
            lower, upper)
        q = _solve_ik_once(plant, frame, p_W, R_W, guess, nominal, pos_tol, rot_tol, constraints,
                           None if q_box is None else (lower, upper))
        if q is not None:
            return q
    raise PlanningError(f"inverse kinematics failed for {what} at {np.round(p_W, 3)}")


def _solve_ik_once(plant, frame, p_W, R_W, q_guess, nominal, pos_tol, rot_tol, constraints,
                   box=None):
    """One solve of solve_arm_ik's program from q_guess: q, or None."""
    ik = InverseKinematics(plant)
    p_W = np.asarray(p_W, dtype=float)
    ik.AddPositionConstraint(frame, np.zeros(3), plant.world_frame(), p_W - pos_tol,
                             p_W + pos_tol)
    if R_W is not None:
        ik.AddOrientationConstraint(plant.world_frame(), R_W, frame, RotationMatrix(), rot_tol)
    prog = ik.get_mutable_prog()
    q = ik.q()
    for constraint in constraints:
        prog.AddConstraint(constraint, q)
    if box is not None:
        prog.AddBoundingBoxConstraint(box[0], box[1], q)
    prog.AddQuadraticErrorCost(0.05 * np.eye(7), nominal, q)
    prog.SetInitialGuess(q, q_guess)
    result = Solve(prog)
    return result.GetSolution(q) if result.is_success() else None


def spline_through(times, knots) -> PiecewisePolynomial:
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        times, np.asarray(knots).T, np.zeros(7), np.zeros(7))


def level_tool(yaw: float = 0.0) -> RotationMatrix:
    """The gripper level (tool z up), pointing along `yaw` in the world."""
    return RotationMatrix(RollPitchYaw(0.0, 0.0, yaw))
