"""The pour's nominal trajectory for GPS (tasks/pour/gps.py): the expert's
InverseKinematics keyframes (tasks/pour/expert.py) joined by Drake's
KinematicTrajectoryOptimization (a B-spline through the keyframes at fixed
times, zero end velocities, the arm's velocity limits, minimal path energy),
sampled every dt, with the torques from inverse dynamics on the
counterbalanced arm model (joint damping included)."""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.timing import CONTROL_DT, HORIZON


@dataclasses.dataclass(frozen=True)
class Nominal:
    """The condition's reference: x_ref (T, 14), u_ref (T, 7) at t_k = k dt."""

    x: np.ndarray
    u: np.ndarray
    keyframe_times: np.ndarray
    solve_seconds: float


#: Points along the path (uniform in time) where a plan's path constraints
#: are imposed.
PATH_CONSTRAINT_SAMPLES = 41


def nominal_trajectory(plan, arm_model, *, horizon: int = HORIZON, dt: float = CONTROL_DT
                       ) -> Nominal:
    """KinematicTrajectoryOptimization through the plan's keyframes, then
    inverse dynamics (see the module docstring)."""
    import time

    from pydrake.multibody.tree import MultibodyForces
    from pydrake.planning import KinematicTrajectoryOptimization
    from pydrake.solvers import Solve

    from drake_objattn.tasks.planning import PlanningError

    duration = float(plan.times[-1])
    if abs(duration - horizon * dt) > 1e-9:
        raise ValueError(f"the plan lasts {duration} s, the horizon {horizon} x {dt} s")
    n = arm_model.num_positions()
    start = time.perf_counter()
    trajopt = KinematicTrajectoryOptimization(n, num_control_points=16, spline_order=4,
                                              duration=duration)
    prog = trajopt.get_mutable_prog()
    trajopt.AddDurationConstraint(duration, duration)
    lower, upper = arm_model.GetPositionLowerLimits(), arm_model.GetPositionUpperLimits()
    for t, q in zip(plan.times, plan.q_knots):
        q = np.clip(q, lower, upper)  # IK may end a hair past a limit
        trajopt.AddPathPositionConstraint(np.maximum(q - 1e-4, lower),
                                          np.minimum(q + 1e-4, upper), t / duration)
    zero = np.zeros(n)
    trajopt.AddPathVelocityConstraint(zero, zero, 0.0)
    trajopt.AddPathVelocityConstraint(zero, zero, 1.0)
    # Position bounds on every control point would make a keyframe on a
    # joint limit (the IK's shoulder-lift solutions often are) infeasible;
    # the keyframes are inside the limits and the plant enforces them.
    vmax = np.minimum(np.abs(arm_model.GetVelocityUpperLimits()), 10.0)
    trajopt.AddVelocityBounds(-vmax, vmax)
    trajopt.AddPathEnergyCost(1.0)
    for constraint in plan.path_constraints:  # e.g. the sweep's arm-table clearance
        for s_path in np.linspace(0.0, 1.0, PATH_CONSTRAINT_SAMPLES):
            trajopt.AddPathPositionConstraint(constraint, s_path)
    trajopt.SetInitialGuess(_spline_guess(plan.trajectory, duration, num_control_points=16))
    result = Solve(prog)
    if not result.is_success():
        raise PlanningError(f"KinematicTrajectoryOptimization failed through the keyframes "
                            f"({result.get_solver_id().name()}: {result.get_solution_result()})")
    traj = trajopt.ReconstructTrajectory(result)
    solve_s = time.perf_counter() - start
    ts = np.arange(horizon) * dt
    q = np.array([traj.value(t).ravel() for t in ts])
    qd_traj, qdd_traj = traj.MakeDerivative(1), traj.MakeDerivative(2)
    v = np.array([qd_traj.value(t).ravel() for t in ts])
    a = np.array([qdd_traj.value(t).ravel() for t in ts])
    context = arm_model.CreateDefaultContext()
    forces = MultibodyForces(arm_model)
    u = np.zeros((horizon, n))
    for i in range(horizon):
        arm_model.SetPositionsAndVelocities(context, np.concatenate([q[i], v[i]]))
        arm_model.CalcForceElementsContribution(context, forces)  # joint damping
        u[i] = arm_model.CalcInverseDynamics(context, a[i], forces)
    return Nominal(x=np.hstack([q, v]), u=u, keyframe_times=np.asarray(plan.times),
                   solve_seconds=solve_s)


def _spline_guess(spline, duration: float, *, num_control_points: int):
    """A cubic B-spline over [0, duration] fitted (least squares) to `spline`."""
    from pydrake.math import BsplineBasis, KnotVectorType
    from pydrake.trajectories import BsplineTrajectory

    basis = BsplineBasis(4, num_control_points, KnotVectorType.kClampedUniform, 0.0, duration)
    ts = np.linspace(0.0, duration, 80)
    Phi = np.array([[basis.EvaluateBasisFunctionI(i, t) for i in range(num_control_points)]
                    for t in ts])
    Q = np.array([spline.value(t).ravel() for t in ts])
    control = np.linalg.lstsq(Phi, Q, rcond=None)[0]
    return BsplineTrajectory(basis, [c.reshape(-1, 1) for c in control])
