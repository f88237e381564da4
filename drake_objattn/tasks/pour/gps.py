"""Guided policy search for pouring: the Drake side of MDGPS.

`gps/mdgps.py` is the algorithm (numpy + torch); this module is the
problem it solves, built from Drake:

* **Conditions** (`tasks/pour/conditions.py`): mug placements spread over the
  pouring region (a jittered grid, so 8 conditions cover it), each with its
  own Scenario (`condition_scenario`).
* **Nominal** (`nominal_trajectory`): the expert's InverseKinematics
  keyframes (tasks/pour/expert.py) joined by Drake's
  KinematicTrajectoryOptimization (a B-spline through the keyframes at fixed
  times, zero end velocities, the arm's velocity limits, minimal path
  energy), sampled every dt, with the torques from inverse dynamics on the
  counterbalanced arm model (joint damping included).
* **Cost** (`PourCost`): the bottle mouth's position p_m(q) against the
  nominal's mouth path relative to the mug, the bottle axis a(q) (its tilt)
  against the nominal's, joint velocity while pouring and torque; expanded
  to second order (Gauss-Newton, with Drake's frame Jacobians) around any
  trajectory.
* **Samples** (`ArmSampler`): rollouts of the LinearGaussianController on
  the arm-only discrete plant (the simulation's own time step and solver;
  no almonds: the counterbalance carries them), one Diagram swapped per
  sample.
* **Local dynamics**: Drake's exact linearisation (ArmStepModel) at the mean
  of the samples.
* **Observations** (`robot_features_and_jacobian`): the policy input
  (q, v, tool position, tool velocity) and its Jacobian in x = (q, v),
  from the same frame Jacobians (the d(J v)/dq term is dropped), so the
  global policy's linearisation is d pi / d o * d o / d x.
* **nu** (`render_nu`): the hard-argmax attention box of the condition's
  first frame, rendered with the real head camera, RegionProposer,
  ObjectFeaturizer and frozen TaskAttention, cached per condition (the scene
  is static) and held over the episode, as TaskAttention(latch=True) does in
  the closed loop. `render_nu` along a whole arm motion shows why it is held:
  the forearm and bottle hide the mug for much of the pour and the argmax
  moves to the bottle (benchmarks/nu_occlusion.py).
* **Raw-pixel feature points** (`render_feature_points`): for the baseline
  of Levine et al. 2016 the condition's first frame goes through the frozen
  conv layers + spatial softmax (systems.perception.RawPixelPerception)
  instead, and its 64 numbers are held over the episode in place of nu, as
  FeaturePoints(latch=True) does in the closed loop.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.gps.lqr import LinearGaussianPolicy, lqr_backward
from drake_objattn.tasks.pour.conditions import condition_positions, condition_scenario
from drake_objattn.timing import CONTROL_DT, HORIZON

#: GPS's horizon and control period (5 s).
#: Camera frames per control step (10 Hz camera, 20 Hz control).
CONTROL_STEPS_PER_FRAME = 2


# ---------------------------------------------------------------------------
# nominal from trajectory optimisation
# ---------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------
# kinematics: mouth, bottle axis, tool (Drake frame Jacobians)
# ---------------------------------------------------------------------------

class ArmKinematics:
    """FK and Jacobians of the bottle mouth, the bottle axis and the tool
    frame on the counterbalanced arm model (7 positions)."""

    def __init__(self, scenario):
        from pydrake.multibody.tree import JacobianWrtVariable

        from drake_objattn.world.counterbalance import make_counterbalance_plant
        from drake_objattn.world.pr2 import TOOL_FRAME

        self.plant, pr2 = make_counterbalance_plant(scenario, payload=False)
        # (None for the brush: tasks/sweep/gps.py's BrushKinematics has its own point.)
        self.mouth = (self.plant.GetFrameByName("bottle_mouth")
                      if self.plant.HasFrameNamed("bottle_mouth") else None)
        self.tool = pr2.frame(TOOL_FRAME)
        self._context = self.plant.CreateDefaultContext()
        self._wrt = JacobianWrtVariable.kV

    def mouth_and_axis(self, q):
        """(p_m (3,), a (3,), J_p (3, 7), J_a (3, 7)): the mouth position, the
        bottle's axis (its z, 'up' when upright) and their Jacobians in q."""
        plant, ctx, world = self.plant, self._context, self.plant.world_frame()
        plant.SetPositions(ctx, q)
        X = self.mouth.CalcPoseInWorld(ctx)
        J = plant.CalcJacobianSpatialVelocity(ctx, self._wrt, self.mouth, np.zeros(3), world, world)
        a = X.rotation().matrix()[:, 2]
        J_a = -_skew(a) @ J[:3]  # a_dot = w x a = -[a]x w
        return X.translation(), a, J[3:], J_a

    def tool_and_jacobian(self, x):
        """(p_T (3,), v_T (3,), J_T (3, 7)) of the tool frame at x = (q, v)."""
        plant, ctx, world = self.plant, self._context, self.plant.world_frame()
        plant.SetPositionsAndVelocities(ctx, x)
        p = self.tool.CalcPoseInWorld(ctx).translation()
        J = plant.CalcJacobianTranslationalVelocity(ctx, self._wrt, self.tool, np.zeros(3),
                                                    world, world)
        return p, J @ x[7:], J


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def robot_features_and_jacobian(kinematics: ArmKinematics, X: np.ndarray):
    """(O (T, 20), dO/dx (T, 20, 14)): (q, v, p_T, v_T) and its Jacobian
    (d(J v)/dq dropped)."""
    T = len(X)
    obs_t = np.zeros((T, 20))
    D = np.zeros((T, 20, 14))
    eye = np.eye(14)
    for t in range(T):
        p, v, J = kinematics.tool_and_jacobian(X[t])
        obs_t[t] = np.concatenate([X[t], p, v])
        D[t, :14] = eye
        D[t, 14:17, :7] = J
        D[t, 17:20, 7:] = J
    return obs_t, D


# ---------------------------------------------------------------------------
# cost
# ---------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------
# samples: the LinearGaussianController on the arm-only plant
# ---------------------------------------------------------------------------

class ArmSampler:
    """One Diagram (arm-only discrete plant + LinearGaussianController)
    reused for every sample: gains and noise are swapped per rollout."""

    def __init__(self, scenario, *, horizon: int = HORIZON, dt: float = CONTROL_DT):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder

        from drake_objattn.systems.linear_gaussian_controller import LinearGaussianController
        from drake_objattn.world.arm_dynamics import make_arm_step_plant

        builder = DiagramBuilder()
        plant = builder.AddNamedSystem("plant", make_arm_step_plant(scenario))
        limits = np.array([plant.get_joint_actuator(i).effort_limit()
                           for i in plant.GetJointActuatorIndices()])
        self.controller = LinearGaussianController.AddToBuilder(
            builder=builder, num_states=14, num_inputs=7, horizon=horizon, dt=dt,
            effort_limits=limits)
        builder.Connect(plant.get_state_output_port(), self.controller.get_state_input_port())
        builder.Connect(self.controller.get_action_output_port(), plant.get_actuation_input_port())
        self.diagram = builder.Build()
        self.plant, self.effort_limits = plant, limits
        self.horizon, self.dt = horizon, dt
        self._simulator = Simulator(self.diagram)
        self._context = self._simulator.get_mutable_context()

    def rollout(self, x0, policy: LinearGaussianPolicy, noise=None):
        """(X (T, 14), U (T, 7)) of one episode from x0; `noise` (T, 7) is the
        action noise itself (None: the mean controller)."""
        context = self._context
        context.SetTime(0.0)
        self.diagram.SetDefaultContext(context)
        self.plant.SetPositionsAndVelocities(self.plant.GetMyMutableContextFromRoot(context),
                                             np.asarray(x0, float))
        self.controller.set_controller(self.controller.GetMyMutableContextFromRoot(context),
                                       policy.K, policy.k, noise)
        self._simulator.Initialize()
        self._simulator.AdvanceTo((self.horizon - 1) * self.dt + 1e-3)
        _, X, U = self.controller.get_record(self.controller.GetMyContextFromRoot(context))
        if len(X) != self.horizon:
            raise RuntimeError(f"the rollout recorded {len(X)} steps, expected {self.horizon}")
        return X, U


@dataclasses.dataclass(frozen=True)
class SamplerSpec:
    """What a worker needs to rebuild the arm-only rollout models."""

    scenario: object
    horizon: int
    dt: float
    x0: np.ndarray


_SAMPLERS: dict = {}  # per process: spec key -> (ArmSampler, ArmKinematics, ArmStepModel)
_NETS: dict = {}  # per process: hash of the weights -> PolicyNet (the last batch's)


def _arm_models(spec: SamplerSpec):
    from drake_objattn.world.arm_dynamics import ArmStepModel

    key = (repr(spec.scenario), spec.horizon, spec.dt)
    if key not in _SAMPLERS:
        _SAMPLERS[key] = (ArmSampler(spec.scenario, horizon=spec.horizon, dt=spec.dt),
                          ArmKinematics(spec.scenario),
                          ArmStepModel(spec.scenario, control_dt=spec.dt))
    return _SAMPLERS[key]


def sample_job(job):
    """One GPS rollout on the arm-only plant in any worker: (spec,
    'controller', LinearGaussianPolicy, None, noise) or (spec, 'policy', nu
    (T, M, 4), network weights, noise) -> (X, U), as PourGpsProblem.sample /
    sample_policy compute it."""
    import torch

    spec, kind, payload, weights, noise = job
    torch.set_num_threads(1)
    sampler, kinematics, dynamics = _arm_models(spec)
    if kind == "controller":
        return sampler.rollout(spec.x0, payload, noise)
    return policy_rollout(kinematics, dynamics, spec.x0, payload,
                          network_from_weights(weights).act_on_observation, noise,
                          horizon=spec.horizon)


def network_weights(net) -> bytes:
    """The policy network as bytes for a worker (`network_from_weights`)."""
    import io

    import torch

    buffer = io.BytesIO()
    torch.save({"config": net.config, "state": net.state_dict()}, buffer)
    return buffer.getvalue()


def network_from_weights(weights: bytes):
    """The PolicyNet of `network_weights` bytes, built once per process and batch."""
    import hashlib
    import io

    import torch

    from drake_objattn.gps.policy_net import PolicyNet

    digest = hashlib.sha256(weights).hexdigest()
    if digest not in _NETS:
        saved = torch.load(io.BytesIO(weights), weights_only=False)
        net = PolicyNet(saved["config"])
        net.load_state_dict(saved["state"])
        _NETS.clear()
        _NETS[digest] = net
    return _NETS[digest]


def linearize_along(dynamics, X: np.ndarray, U: np.ndarray):
    """(F (T-1, 14, 21), f (T-1, 14)) of ArmStepModel `dynamics` about (X_t, U_t)."""
    pairs = [dynamics.linearize(X[t], U[t]) for t in range(len(X) - 1)]
    return np.array([F for F, _ in pairs]), np.array([f for _, f in pairs])


def linearize_job(job):
    """(spec, X, U) -> (F, f) in any worker (PourGpsProblem.linearize)."""
    spec, X, U = job
    return linearize_along(_arm_models(spec)[2], X, U)


#: A rollout whose joint speed passes this [rad/s] (15 times the PR2 arm's
#: fastest joint limit, 3.6) has diverged. Measured: an early global policy
#: of a 20-condition pour spun the forearm roll to 78 rad/s at step 85 and
#: 2353 at 96, and the next plant step failed in Drake ("The Hessian of the
#: momentum cost along the search direction is NaN").
DIVERGED_SPEED = 50.0


def policy_rollout(kinematics, dynamics, x0, nu, act, noise=None, *, horizon: int,
                   condition: int | None = None):
    """(X (T, 14), U (T, 7)) of the global policy in the loop: u_t =
    act(o_t) + noise_t, held over each control period of the discrete arm
    plant (ArmStepModel.step), torques clipped as the plant does. A rollout
    that diverges (a joint faster than DIVERGED_SPEED, or a plant step that
    fails) ends there: its remaining rows are NaN (Mdgps then samples the
    condition's local controller instead)."""
    x = np.array(x0, float, copy=True)
    nu = np.asarray(nu).reshape(horizon, -1)
    X, U = np.zeros((horizon, len(x))), np.zeros((horizon, 7))
    limits = dynamics.effort_limits
    for t in range(horizon):
        p, v, _ = kinematics.tool_and_jacobian(x)
        u = np.asarray(act(np.concatenate([x, p, v, nu[t]])), float)
        if noise is not None:
            u = u + noise[t]
        if not np.all(np.isfinite(u)):
            raise FloatingPointError(f"the policy gave a non-finite torque at step {t}"
                                     + (f" of condition {condition}" if condition is not None
                                        else ""))
        u = np.clip(u, -limits, limits)
        X[t], U[t] = x, u
        if t < horizon - 1:
            try:
                x = dynamics.step(x, u)
            except RuntimeError:  # the plant's solver failed on a runaway state
                x = np.full_like(x, np.nan)
            if not (np.all(np.isfinite(x)) and np.abs(x[7:]).max() <= DIVERGED_SPEED):
                X[t + 1:], U[t + 1:] = np.nan, np.nan
                break
    return X, U


# ---------------------------------------------------------------------------
# nu along the nominal: real camera + perception + frozen attention
# ---------------------------------------------------------------------------

def render_nu(station, X: np.ndarray, perception, attention_model, *,
              steps_per_frame: int = CONTROL_STEPS_PER_FRAME, return_frames: bool = False):
    """(T, M, 4) hard-argmax attention boxes (normalised xyxy) with the arm at
    X[t, :7], one camera frame every `steps_per_frame` control steps, held
    in between (the sample-and-hold of the closed loop). `station` is the
    condition's MakeObjAttnDiagram."""
    from drake_objattn.simulate import render_depth, render_now
    from drake_objattn.systems.task_attention import TaskAttention

    uses_depth = getattr(perception, "uses_depth", False)
    context = station.diagram.CreateDefaultContext()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    arm = station.world.pr2.arm_instance
    info = station.camera_info
    attention = TaskAttention(model=attention_model, width=info.width(), height=info.height(),
                              period=CONTROL_DT)
    T = len(X)
    M = attention.num_vectors
    nu = np.zeros((T, M, 4), np.float32)
    frames = []
    for t in range(0, T, steps_per_frame):
        station.plant.SetPositions(plant_context, arm, X[t, :7])
        rgb, _ = render_now(station, context)
        depth = render_depth(station, context) if uses_depth else None
        boxes, _ = attention.attend(perception.hypotheses(rgb, depth))
        nu[t:t + steps_per_frame] = boxes[:, :4]
        if return_frames:
            frames.append(rgb)
    return (nu, frames) if return_frames else nu


def render_feature_points(station, X: np.ndarray, rawpixels) -> np.ndarray:
    """(T, feature_dim) raw-pixel feature points of the head camera's frame
    with the arm at X[t, :7], one frame per row of X (the GPS problem passes
    the start state only: the points are latched on the first frame)."""
    from drake_objattn.simulate import render_now

    context = station.diagram.CreateDefaultContext()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    arm = station.world.pr2.arm_instance
    out = np.zeros((len(X), rawpixels.feature_dim), np.float32)
    for t in range(len(X)):
        station.plant.SetPositions(plant_context, arm, X[t, :7])
        rgb, _ = render_now(station, context)
        out[t] = rawpixels.feature_points(rgb)
    return out


# ---------------------------------------------------------------------------
# the problem MDGPS solves
# ---------------------------------------------------------------------------

@dataclasses.dataclass
class PourCondition:
    index: int
    xy_yaw: tuple
    scenario: object
    nominal: Nominal
    cost: PourCost
    # (T, M, 4); M = 0 for the no-vision policy; (T, feature_dim) raw-pixel
    # feature points for the raw-pixel baseline (what the policy sees besides the robot)
    nu: np.ndarray
    mug_scale: float = 1.0


class PourGpsProblem:
    """The pouring conditions with everything MDGPS asks of them (the
    interface of gps/mdgps.py): x0, initial controllers, samples,
    local dynamics, cost expansions and policy observations.

    `attention_model=None` is the no-vision baseline (nu left out);
    `rawpixels` (a systems.perception.RawPixelPerception, with no attention)
    the raw-pixel baseline: the first frame's feature points in place of nu.
    `mug_scales`: condition i's mug is the scenario's, scaled uniformly by
    mug_scales[i % len(mug_scales)] (its rim height with it), so that the
    policy sees several heights and can read the height from nu's box.
    `redraw_layout`: each condition's other objects and clutter drawn from a
    seed of its own, the odd conditions bare
    (world/cluttered_mug_renderer.condition_layout); otherwise all share the
    scenario's seed."""

    dX, dU = 14, 7

    def __init__(self, scenario, *, num_conditions: int, perception=None, attention_model=None,
                 seed_offset: int = 0, horizon: int = HORIZON, dt: float = CONTROL_DT,
                 weights: PourCostWeights | None = None, progress: bool = True,
                 workers: int = 1, rawpixels=None, mug_scales=(1.0,),
                 redraw_layout: bool = False):
        from tqdm import tqdm

        from drake_objattn.diagram import MakeObjAttnDiagram
        from drake_objattn.tasks.collect_demos import plan_for
        from drake_objattn.tasks.pour.expert import GPS_POUR
        from drake_objattn.world.arm_dynamics import ArmStepModel

        if scenario.task != "pour":
            raise ValueError(f"PourGpsProblem needs a pour scenario, got task {scenario.task!r}")
        if attention_model is not None and perception is None:
            raise ValueError("nu needs the perception pipeline: pass perception")
        if attention_model is not None and rawpixels is not None:
            raise ValueError("the policy sees nu or raw-pixel feature points, not both")
        self.T, self.dt = int(horizon), float(dt)
        self.scenario, self.workers = scenario, int(workers)
        self.num_vectors = 0 if attention_model is None else attention_model.config.num_vectors
        self.kinematics = ArmKinematics(scenario)
        self.dynamics = ArmStepModel(scenario, control_dt=dt)
        self.sampler = ArmSampler(scenario, horizon=horizon, dt=dt)
        self.x0 = np.concatenate([np.asarray(scenario.pr2.right_arm_q0, float), np.zeros(7)])
        self.conditions: list[PourCondition] = []
        self.stations = []  # each condition's world diagram (no almonds)
        positions = condition_positions(scenario, num_conditions, seed_offset=seed_offset)
        mug_scales = tuple(float(v) for v in mug_scales) or (1.0,)
        for i, xy_yaw in enumerate(tqdm(positions, desc="conditions", disable=not progress)):
            scale = mug_scales[i % len(mug_scales)]
            cond = condition_scenario(scenario, xy_yaw, num_almonds=0,
                                      scale=None if scale == 1.0 else scale)
            if redraw_layout:
                from drake_objattn.world.cluttered_mug_renderer import condition_layout

                cond = condition_layout(cond, scenario.random_seed, i)
            station = MakeObjAttnDiagram(cond)  # the world: mug pose, and nu's frame
            plan = plan_for(cond, station.world, pour_style=GPS_POUR)
            nominal = nominal_trajectory(plan, self.kinematics.plant, horizon=horizon, dt=dt)
            cost = PourCost(self.kinematics, nominal, weights, dt=dt)
            # The first frame's nu, held (TaskAttention(latch=True) in the closed loop).
            if attention_model is not None:
                nu = np.repeat(render_nu(station, self.x0[None], perception, attention_model),
                               self.T, 0)
            elif rawpixels is not None:  # the first frame's points, held
                nu = np.repeat(render_feature_points(station, self.x0[None], rawpixels),
                               self.T, 0)
            else:
                nu = np.zeros((self.T, 0, 4), np.float32)
            self.stations.append(station)
            self.conditions.append(PourCondition(i, xy_yaw, cond, nominal, cost, nu, scale))

    @property
    def num_conditions(self) -> int:
        return len(self.conditions)

    def initial_controller(self, i: int, *, init_var: float) -> LinearGaussianPolicy:
        """TVLQR on Drake's linearisation along the nominal, with the GPS
        cost expanded there. Its covariance is the LQR's own Q_uu^{-1}
        (small on the light wrist joints, whose torque moves them most),
        scaled so that its largest mean diagonal entry is `init_var`."""
        nominal = self.conditions[i].nominal
        F, f = self.linearize(i, nominal.x, nominal.u)
        C, c = self.expand_cost(i, nominal.x, nominal.u)
        policy, _ = lqr_backward(F, f, C, c)
        scale = init_var / np.diagonal(policy.cov, axis1=1, axis2=2).mean(axis=0).max()
        return LinearGaussianPolicy.from_covariance(policy.K, policy.k, policy.cov * scale)

    def sample(self, i: int, policy: LinearGaussianPolicy, noise=None):
        return self.sampler.rollout(self.x0, policy, noise)

    #: One rollout job in any worker (sample_batch): the arm-only plant's.
    sample_job_function = staticmethod(sample_job)

    def sample_spec(self, i: int) -> SamplerSpec:
        """What a worker needs for condition i's rollouts (the arm-only
        plant is the same for every condition)."""
        return SamplerSpec(self.scenario, self.T, self.dt, self.x0)

    def sample_batch(self, requests, net) -> list[tuple]:
        """[(X, U)] of MDGPS's rollout requests (Mdgps.sample_requests), through
        executor.map_jobs with `self.workers`: a worker builds the arm-only
        models from the scenario once (cached per process) and the network
        from its weights once per batch, so each result depends on its
        request alone and equals the serial one."""
        from drake_objattn import executor

        if self.workers == 1 and executor.current()["executor"] in ("auto", "inprocess"):
            return [self.sample_policy(r[1], net.act_on_observation, r[2]) if r[0] == "policy"
                    else self.sample(r[1], r[2], r[3]) for r in requests]
        weights = network_weights(net) if any(r[0] == "policy" for r in requests) else None
        jobs = []
        for r in requests:
            spec = self.sample_spec(r[1])
            if r[0] == "policy":
                jobs.append((spec, "policy", self.conditions[r[1]].nu, weights, r[2]))
            else:
                jobs.append((spec, "controller", r[2], None, r[3]))
        results = executor.map_jobs(self.sample_job_function, jobs, workers=self.workers)
        failed = executor.failures(results)
        if failed:
            raise RuntimeError(f"GPS rollouts failed twice (their workers died): {failed}")
        return results

    def sample_policy(self, i: int, act, noise=None):
        """(X (T, 14), U (T, 7)) of the global policy in the loop: u_t =
        act(o_t) + noise_t, held over each control period of the same
        discrete arm plant (ArmStepModel.step), torques clipped as the plant
        does (policy_rollout)."""
        return policy_rollout(self.kinematics, self.dynamics, self.x0, self.conditions[i].nu,
                              act, noise, horizon=self.T, condition=i)

    def linearize(self, i: int, X: np.ndarray, U: np.ndarray):
        """(F (T-1, 14, 21), f (T-1, 14)) about (X_t, U_t)."""
        return linearize_along(self.dynamics, X, U)

    def linearize_batch(self, requests) -> list[tuple]:
        """[(F, f)] of [(i, X, U)], through executor.map_jobs with
        `self.workers` (ArmStepModel cached per worker)."""
        from drake_objattn import executor

        if self.workers == 1 and executor.current()["executor"] in ("auto", "inprocess"):
            return [self.linearize(i, X, U) for i, X, U in requests]
        spec = SamplerSpec(self.scenario, self.T, self.dt, self.x0)
        results = executor.map_jobs(linearize_job, [(spec, X, U) for _, X, U in requests],
                                    workers=self.workers)
        failed = executor.failures(results)
        if failed:
            raise RuntimeError(f"GPS linearisations failed twice (their workers died): {failed}")
        return results

    def expand_cost(self, i: int, X, U):
        return self.conditions[i].cost.expand(X, U)

    def cost(self, i: int, X, U) -> np.ndarray:
        return self.conditions[i].cost.evaluate(X, U)

    def observations(self, i: int, X: np.ndarray):
        """(O (T, 20 + 4M), dO/dx (T, 20 + 4M, 14)) (4M: feature_dim for the
        raw-pixel baseline); nu does not depend on x."""
        obs_t, D = robot_features_and_jacobian(self.kinematics, X)
        nu = self.conditions[i].nu.reshape(self.T, -1)
        return (np.hstack([obs_t, nu]),
                np.concatenate([D, np.zeros((self.T, nu.shape[1], self.dX))], axis=1))

    def describe(self) -> list[dict]:
        return [{"condition": c.index, "mug_xy_yaw": [round(v, 4) for v in c.xy_yaw],
                 **({} if c.mug_scale == 1.0 else {"mug_scale": c.mug_scale}),
                 **({} if c.scenario.random_seed == self.scenario.random_seed else
                    {"layout_seed": int(c.scenario.random_seed),
                     "objects": [p.name for p in c.scenario.objects],
                     "clutter_max": int(c.scenario.clutter.count_max)}),
                 "nu_first": c.nu[0].round(3).tolist()} for c in self.conditions]
