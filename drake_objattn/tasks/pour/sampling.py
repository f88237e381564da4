"""Rollouts for GPS on the arm-only discrete plant (the simulation's own
time step and solver; no almonds: the counterbalance carries them): the
LinearGaussianController's samples (`ArmSampler`, `sample_job`), the global
policy's (`policy_rollout`), and Drake's exact linearisation along a
trajectory (`linearize_along`), each as a job a worker process can run."""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.gps.linear_gaussian import LinearGaussianPolicy
from drake_objattn.tasks.pour.kinematics import ArmKinematics
from drake_objattn.timing import CONTROL_DT, HORIZON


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
    """What a worker needs to rebuild one condition's rollout models (the
    pour's arm-only plant, the sweep's object-state world); x0 the arm's."""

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


def run_sample_job(job, models, rollout_policy):
    """One GPS rollout in any worker: (spec, 'controller',
    LinearGaussianPolicy, None, noise) or (spec, 'policy', the observation
    source, network weights, noise) -> (X, U). `models(spec)` gives the
    process's (sampler, kinematics, dynamics or world); `rollout_policy` runs
    the network in them."""
    import torch

    spec, kind, payload, weights, noise = job
    torch.set_num_threads(1)
    sampler, kinematics, dynamics = models(spec)
    if kind == "controller":
        return sampler.rollout(spec.x0, payload, noise)
    return rollout_policy(kinematics, dynamics, spec.x0, payload,
                          network_from_weights(weights).act_on_observation, noise,
                          horizon=spec.horizon)


def sample_job(job):
    """One GPS rollout on the arm-only plant (run_sample_job; the policy's
    payload is nu (T, M, 4)), as PourGpsProblem.sample / sample_policy
    compute it."""
    return run_sample_job(job, _arm_models, policy_rollout)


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


def applied_torque(u, noise, t: int, limits, *, condition=None) -> np.ndarray:
    """The policy's torque `u` at step t as a rollout applies it: plus
    noise[t] (if any), refused when not finite (FloatingPointError naming the
    step and condition), clipped to the effort limits."""
    if noise is not None:
        u = u + noise[t]
    if not np.all(np.isfinite(u)):
        raise FloatingPointError(f"the policy gave a non-finite torque at step {t}"
                                 + (f" of condition {condition}" if condition is not None
                                    else ""))
    return np.clip(u, -limits, limits)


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
        u = applied_torque(u, noise, t, limits, condition=condition)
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
