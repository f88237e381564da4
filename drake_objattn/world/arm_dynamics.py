"""Local dynamics of the arm for guided policy search.

GPS's local controllers need x_{t+1} ~ F_t [x_t; u_t] + f_t at the control
step (dt = 0.05 s) around sampled states. The arm is gravity-free (the
counterbalance) and touches nothing while it pours, so its dynamics are those
of an arm-only plant. ArmStepModel

* steps the arm-only *discrete* plant (the simulation's own time step and
  solver) through one control period with the torque held: `step`;
* linearises the arm-only *continuous* plant exactly with AutoDiffXd
  (xdot ~ A x + B u + c) and discretises that over the control period with
  the matrix exponential (zero-order hold): `linearize`.

Why not AutoDiff the discrete plant: its SAP solver has no AutoDiffXd
support (the converted plant declares no discrete update), and finite
differences of `step` cost ~42 steps (~120 ms) per point. The continuous
linearisation differs from finite differences of the discrete step only by
the plant's 5 ms integration error (see tests/world/test_arm_dynamics.py).
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.multibody.plant import MultibodyPlant

from drake_objattn.scenario import Scenario
from drake_objattn.timing import CONTROL_DT


def make_arm_step_plant(scenario: Scenario, *, time_step: float | None = None) -> MultibodyPlant:
    """The arm + held object (no payload, no geometry), discrete at the
    scenario's plant time step (or `time_step`; 0 = continuous)."""
    from drake_objattn.world import shapes
    from drake_objattn.world.objects import spatial_inertia_of
    from drake_objattn.world.pr2 import TOOL_FRAME, add_pr2
    from drake_objattn.world.scene import X_TOOL_BOTTLE, X_TOOL_SWEEPER

    plant = MultibodyPlant(time_step=scenario.plant_time_step if time_step is None else time_step)
    pr2 = add_pr2(plant, scenario.pr2)
    if scenario.held.kind in ("bottle", "sweeper"):
        obj = (shapes.make_bottle(name="bottle") if scenario.held.kind == "bottle"
               else shapes.make_sweeper(name="sweeper"))
        body = plant.AddRigidBody(obj.name, pr2.arm_instance, spatial_inertia_of(obj))
        plant.WeldFrames(pr2.frame(TOOL_FRAME), body.body_frame(),
                         X_TOOL_BOTTLE if scenario.held.kind == "bottle" else X_TOOL_SWEEPER)
    plant.Finalize()
    return plant


class ArmStepModel:
    """x_{t+1} = step(x_t, u_t) of the arm over one control period, and its
    linearisation. x = (q, v) (14,), u = torques (7,) held over the step."""

    def __init__(self, scenario: Scenario, *, control_dt: float = CONTROL_DT):
        from pydrake.systems.analysis import Simulator

        self.dt = float(control_dt)
        self.plant = make_arm_step_plant(scenario)
        self.nx, self.nu = self.plant.num_multibody_states(), self.plant.num_actuators()
        self._context = self.plant.CreateDefaultContext()
        self._simulator = Simulator(self.plant, self._context)
        continuous = make_arm_step_plant(scenario, time_step=0.0)
        self._plant_ad = continuous.ToAutoDiffXd()
        self._context_ad = self._plant_ad.CreateDefaultContext()
        self.effort_limits = np.array([
            self.plant.get_joint_actuator(i).effort_limit()
            for i in self.plant.GetJointActuatorIndices()])

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The state one control period later (torque clipped to the limits,
        as the simulation's plant does)."""
        x = self._check(x, self.nx, "x")
        u = np.clip(self._check(u, self.nu, "u"), -self.effort_limits, self.effort_limits)
        self._context.SetTime(0.0)
        self.plant.SetPositionsAndVelocities(self._context, x)
        self.plant.get_actuation_input_port().FixValue(self._context, u)
        self._simulator.Initialize()
        self._simulator.AdvanceTo(self.dt)
        return np.array(self.plant.GetPositionsAndVelocities(self._context))

    def continuous_jacobians(self, x: np.ndarray, u: np.ndarray):
        """(A (14, 14), B (14, 7), xdot (14,)) of the continuous arm at (x, u)."""
        x = self._check(x, self.nx, "x")
        u = self._check(u, self.nu, "u")
        seeds = InitializeAutoDiff(np.concatenate([x, u]))
        plant, context = self._plant_ad, self._context_ad
        plant.SetPositionsAndVelocities(context, seeds[: self.nx, 0])
        plant.get_actuation_input_port().FixValue(context, seeds[self.nx:, 0])
        xdot = np.asarray(plant.EvalTimeDerivatives(context).CopyToVector(), dtype=AutoDiffXd)
        J = ExtractGradient(xdot)
        return J[:, : self.nx], J[:, self.nx:], ExtractValue(xdot).reshape(-1)

    def linearize(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(F (14, 21), f (14,)): x_{t+1} ~ F [x_t; u_t] + f near (x, u), the
        zero-order-hold discretisation of the continuous linearisation."""
        from scipy.linalg import expm

        A, B, xdot = self.continuous_jacobians(x, u)
        n, m = self.nx, self.nu
        c = xdot - A @ x - B @ u
        M = np.zeros((n + m + 1, n + m + 1))
        M[:n, :n], M[:n, n:n + m], M[:n, -1] = A, B, c
        E = expm(M * self.dt)
        F = E[:n, : n + m]
        f = E[:n, -1]
        return F, f

    @staticmethod
    def _check(value, size: int, name: str) -> np.ndarray:
        array = np.asarray(value, dtype=float).reshape(-1)
        if array.shape != (size,):
            raise ValueError(f"{name} must have {size} entries, got shape {np.shape(value)}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} has non-finite entries: {array!r}")
        return array
