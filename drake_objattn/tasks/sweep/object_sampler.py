"""GPS rollouts of a sweep condition whose local controllers see the objects.

`ObjectStateSampler` is the local controller's rollout as a Drake diagram:
the condition's full world (diagram.AddObjAttnWorld: PR2, brush, table,
orange, dustpan, under contact), SweepTaskState reading the task state x
(tasks/sweep/task_state.py) from the plant, and the LinearGaussianController
on that x driving the arm. `ObjectContactWorld` is the same world stepped one
control period at a time (tasks/sweep/contact_sampler.ContactWorld) that
reports x, for the global policy's rollout (`object_policy_rollout`), whose
network sees only the arm's features and nu (tasks/sweep/nu_model.py),
never x's objects.
"""

from __future__ import annotations

import numpy as np

from drake_objattn.tasks.pour.sampling import DIVERGED_SPEED, applied_torque, run_sample_job
from drake_objattn.tasks.sweep.contact_sampler import ContactWorld
from drake_objattn.tasks.sweep.task_state import ARM, NUM_STATES, ORANGE_P, TaskStateReader


class ObjectStateSampler:
    """World + SweepTaskState + LinearGaussianController (23 states, 7
    torques), one diagram reused for every sample of a condition."""

    def __init__(self, scenario, *, horizon: int, dt: float):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder

        from drake_objattn.diagram import AddObjAttnWorld
        from drake_objattn.systems.linear_gaussian_controller import LinearGaussianController
        from drake_objattn.systems.sweep_task_state import SweepTaskState

        builder = DiagramBuilder()
        parts = AddObjAttnWorld(builder, scenario)
        self.plant, self.arm = parts.plant, parts.world.pr2.arm_instance
        self.world, self.scenario = parts.world, scenario
        self.reader = TaskStateReader(parts.plant, parts.world, scenario)
        self.effort_limits = np.asarray(parts.world.pr2.effort_limits, float)
        state = builder.AddNamedSystem(
            "task_state", SweepTaskState(plant=parts.plant, reader=self.reader,
                                         num_states=NUM_STATES))
        self.controller = LinearGaussianController.AddToBuilder(
            builder=builder, num_states=NUM_STATES, num_inputs=7, horizon=horizon, dt=dt,
            effort_limits=self.effort_limits)
        builder.Connect(parts.plant.get_state_output_port(), state.get_plant_state_input_port())
        builder.Connect(state.GetOutputPort("task_state"), self.controller.get_state_input_port())
        builder.Connect(self.controller.get_action_output_port(), parts.actuation_input)
        self.diagram = builder.Build()
        self.horizon, self.dt = int(horizon), float(dt)
        self._simulator = Simulator(self.diagram)
        self._context = self._simulator.get_mutable_context()
        self._default = self.diagram.CreateDefaultContext()

    def context_at(self, x0_arm):
        """The diagram's context reset to the condition's start with the arm at x0_arm."""
        context = self._context
        context.SetTimeStateAndParametersFrom(self._default)
        self.plant.SetPositionsAndVelocities(self.plant.GetMyMutableContextFromRoot(context),
                                             self.arm, np.asarray(x0_arm, float))
        return context

    def rollout(self, x0_arm, policy, noise=None):
        """(X (T, 23), U (T, 7)) of one episode of `policy` (K (T, 7, 23))."""
        context = self.context_at(x0_arm)
        self.controller.set_controller(self.controller.GetMyMutableContextFromRoot(context),
                                       policy.K, policy.k, noise)
        self._simulator.Initialize()
        self._simulator.AdvanceTo((self.horizon - 1) * self.dt + 1e-3)
        _, X, U = self.controller.get_record(self.controller.GetMyContextFromRoot(context))
        if len(X) != self.horizon:
            raise RuntimeError(f"the rollout recorded {len(X)} steps, expected {self.horizon}")
        return X, U


    def outcome(self):
        """The sweep's SweepOutcome in the diagram's state now (after a rollout:
        at its last control step)."""
        from drake_objattn.tasks.sweep.success import sweep_objects, sweep_outcome

        fruit, pan = sweep_objects(self.scenario)
        return sweep_outcome(self.plant, self.plant.GetMyContextFromRoot(self._context),
                             self.world, fruit=fruit, dustpan=pan)


class ObjectContactWorld(ContactWorld):
    """ContactWorld whose `task_state()` is x (23 entries)."""

    def __init__(self, scenario, *, dt: float):
        super().__init__(scenario, dt=dt)
        self.reader = TaskStateReader(self.plant, self.world, scenario)

    def task_state(self) -> np.ndarray:
        return self.reader.read(self.plant.GetMyContextFromRoot(self._context))


def policy_observation(kinematics, x, nu_model, t: int) -> np.ndarray:
    """The network's input at task state x: the arm's (q, v, tool position,
    tool velocity) and nu (the orange's box at the orange's image position,
    NuModel). x's objects enter only through that box."""
    p, v, _ = kinematics.tool_and_jacobian(x[ARM])
    nu, _ = nu_model.nu_at(t, x[ORANGE_P])
    return np.concatenate([x[ARM], p, v, nu])


def object_policy_rollout(kinematics, world: ObjectContactWorld, x0_arm, nu_model, act,
                          noise=None, *, horizon: int, condition=None):
    """(X (T, 23), U (T, 7)) of the global policy u_t = act(o_t) + noise_t in
    `world`, o_t = policy_observation; a rollout that diverges ends in NaN
    rows (as tasks/pour/sampling.policy_rollout's)."""
    world.reset(x0_arm)
    x = world.task_state()
    X, U = np.zeros((horizon, NUM_STATES)), np.zeros((horizon, 7))
    limits = world.effort_limits
    for t in range(horizon):
        u = np.asarray(act(policy_observation(kinematics, x, nu_model, t)), float)
        u = applied_torque(u, noise, t, limits, condition=condition)
        X[t], U[t] = x, u
        if t < horizon - 1:
            try:
                world.step(x[ARM], u)
                x = world.task_state()
            except RuntimeError:
                x = np.full_like(x, np.nan)
            if not (np.all(np.isfinite(x)) and np.abs(x[7:14]).max() <= DIVERGED_SPEED):
                X[t + 1:], U[t + 1:] = np.nan, np.nan
                break
    return X, U


_MODELS: dict = {}  # per process: key -> (ObjectStateSampler, BrushKinematics, ObjectContactWorld)


def object_models(spec):
    """The process's (sampler, kinematics, world) of a SamplerSpec's condition."""
    from drake_objattn.tasks.sweep.kinematics import BrushKinematics

    key = (repr(spec.scenario), spec.horizon, spec.dt)
    if key not in _MODELS:
        if len(_MODELS) > 48:
            _MODELS.clear()
        _MODELS[key] = (ObjectStateSampler(spec.scenario, horizon=spec.horizon, dt=spec.dt),
                        BrushKinematics(spec.scenario),
                        ObjectContactWorld(spec.scenario, dt=spec.dt))
    return _MODELS[key]


def object_sample_job(job):
    """One rollout in any worker (tasks/pour/sampling.run_sample_job; the
    policy's payload is a NuModel) -> (X, U)."""
    return run_sample_job(job, object_models, object_policy_rollout)
