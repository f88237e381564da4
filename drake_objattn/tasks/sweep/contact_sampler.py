"""GPS rollouts of a sweep condition in the full world, under real contact.

The pour's GPS samples run on the arm-only plant (tasks/pour/gps.ArmSampler):
the almonds weigh nothing against the arm and nothing touches it. The sweep
is made of contact: the bristles ride 12 mm over the table, push a rolling
orange and cross the dustpan's lip. Sampled on the arm-only plant, a policy
whose brush dips 10 mm passes through the table unpunished, and in the world
it drags on it. So the sweep's samples come from the world the evaluation
uses (diagram.AddObjAttnWorld: PR2, brush, table, orange, dustpan; no
perception: nu comes from the condition's expert trace, as in the
observations): the local controllers and the policy are then fitted to the
states contact actually produces, and the C-step's dynamics covariance (the
residuals about the arm-only linearisation, gps/mdgps.local_dynamics)
carries what contact adds.

`ContactWorld` steps that world one control period at a time with a held
torque, so the policy's loop (tasks/pour/gps.policy_rollout) and the local
controller's (`controller_rollout`) run on it exactly as on the arm-only
ArmStepModel. `contact_sample_job` is one such rollout in any worker.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.timing import CONTROL_DT, HORIZON


class ContactWorld:
    """The condition's full world, stepped by `step(x, u)`: u held for one
    control period from the world's current state (`reset(x0)` first; x is
    checked against that state, the world has more of it: the orange, the
    dustpan)."""

    def __init__(self, scenario, *, dt: float = CONTROL_DT):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder

        from drake_objattn.diagram import AddObjAttnWorld

        builder = DiagramBuilder()
        self.scenario = scenario
        parts = AddObjAttnWorld(builder, scenario)
        builder.ExportInput(parts.actuation_input, "pr2.actuation")
        self.diagram = builder.Build()
        self.plant, self.arm = parts.plant, parts.world.pr2.arm_instance
        self.world = parts.world  # the objects, for tasks/sweep/success.sweep_outcome
        self.effort_limits = np.asarray(parts.world.pr2.effort_limits, float)
        self.dt = float(dt)
        self._simulator = Simulator(self.diagram)
        self._context = self._simulator.get_mutable_context()
        self._actuation = self.diagram.get_input_port(0)
        self._default = self.diagram.CreateDefaultContext()
        self._t = 0

    def reset(self, x0) -> np.ndarray:
        context = self._context
        context.SetTimeStateAndParametersFrom(self._default)
        self.plant.SetPositionsAndVelocities(self.plant.GetMyMutableContextFromRoot(context),
                                             self.arm, np.asarray(x0, float))
        self._actuation.FixValue(context, np.zeros(7))
        self._simulator.Initialize()
        self._t = 0
        return self.arm_state()

    def arm_state(self) -> np.ndarray:
        return self.plant.GetPositionsAndVelocities(
            self.plant.GetMyContextFromRoot(self._context), self.arm).copy()

    def outcome(self):
        """The sweep's SweepOutcome (tasks/sweep/success.py) in the world's state now."""
        from drake_objattn.tasks.sweep.success import sweep_objects, sweep_outcome

        fruit, pan = sweep_objects(self.scenario)
        return sweep_outcome(self.plant, self.plant.GetMyContextFromRoot(self._context),
                             self.world, fruit=fruit, dustpan=pan)

    def step(self, x, u) -> np.ndarray:
        """The arm state one control period after applying u (held) from now."""
        if not np.allclose(x, self.arm_state(), rtol=0.0, atol=1e-9):
            raise ValueError("ContactWorld.step: x is not the world's current arm state "
                             "(reset first, then step along the rollout)")
        self._actuation.FixValue(self._context, np.clip(np.asarray(u, float),
                                                        -self.effort_limits, self.effort_limits))
        self._t += 1
        self._simulator.AdvanceTo(self._t * self.dt)
        return self.arm_state()


def controller_rollout(world: ContactWorld, x0, policy, noise=None, *, horizon: int = HORIZON):
    """(X (T, 14), U (T, 7)) of u_t = K_t x_t + k_t + noise_t (clipped to the
    effort limits, as the LinearGaussianController does) held over each
    control period of `world`."""
    x = world.reset(x0)
    X, U = np.zeros((horizon, len(x))), np.zeros((horizon, 7))
    for t in range(horizon):
        u = policy.K[t] @ x + policy.k[t] + (0.0 if noise is None else noise[t])
        u = np.clip(u, -world.effort_limits, world.effort_limits)
        X[t], U[t] = x, u
        if t < horizon - 1:
            x = world.step(x, u)
    return X, U


@dataclasses.dataclass(frozen=True)
class ContactSpec:
    """What a worker needs to rebuild one condition's world."""

    scenario: object  # the condition's scenario (orange and dustpan fixed)
    horizon: int
    dt: float
    x0: np.ndarray


_WORLDS: dict = {}  # per process: repr(scenario) -> (ContactWorld, ArmKinematics)


def contact_world(spec: ContactSpec):
    """(ContactWorld, BrushKinematics) of `spec`, built once per process."""
    from drake_objattn.tasks.sweep.kinematics import BrushKinematics

    key = (repr(spec.scenario), spec.dt)
    if key not in _WORLDS:
        _WORLDS[key] = (ContactWorld(spec.scenario, dt=spec.dt), BrushKinematics(spec.scenario))
    return _WORLDS[key]


def contact_sample_job(job):
    """One sweep GPS rollout in the full world, in any worker: (spec,
    'controller', LinearGaussianPolicy, None, noise) or (spec, 'policy', nu,
    network weights, noise) -> (X, U)."""
    import torch

    from drake_objattn.tasks.pour.sampling import network_from_weights, policy_rollout

    spec, kind, payload, weights, noise = job
    torch.set_num_threads(1)
    world, kinematics = contact_world(spec)
    if kind == "controller":
        return controller_rollout(world, spec.x0, payload, noise, horizon=spec.horizon)
    world.reset(spec.x0)
    return policy_rollout(kinematics, world, spec.x0, payload,
                          network_from_weights(weights).act_on_observation, noise,
                          horizon=spec.horizon)
