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


def solve_arm_ik(plant, frame, p_W, R_W, q_guess, *, pos_tol=0.003, rot_tol=0.02,
                 q_nominal=None, constraints=(), what: str = "") -> np.ndarray:
    """q (7,) placing `frame` at p_W with orientation R_W (None: any), and
    satisfying `constraints` (Drake Constraints on q, e.g. the arm-table
    clearance of tasks/table_clearance.py)."""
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
    nominal = q_guess if q_nominal is None else q_nominal
    prog.AddQuadraticErrorCost(0.05 * np.eye(7), nominal, q)
    prog.SetInitialGuess(q, q_guess)
    result = Solve(prog)
    if not result.is_success():
        raise PlanningError(f"inverse kinematics failed for {what} at {np.round(p_W, 3)}")
    return result.GetSolution(q)


def spline_through(times, knots) -> PiecewisePolynomial:
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        times, np.asarray(knots).T, np.zeros(7), np.zeros(7))


def level_tool(yaw: float = 0.0) -> RotationMatrix:
    """The gripper level (tool z up), pointing along `yaw` in the world."""
    return RotationMatrix(RollPitchYaw(0.0, 0.0, yaw))
