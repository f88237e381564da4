"""Guided policy search for sweeping with local controllers that see the
orange (`train-policy --task sweep --object_state`).

SweepGpsProblem's local controllers act on the arm alone and track a brush
path planned once from the orange's first pose. Here, as in Levine et al.
(2016), they act on the state known at training time, x = (arm, orange
centre and velocity, dustpan pose) (tasks/sweep/task_state.py), and the
policy still sees only the arm and nu:

* **Dynamics**: the arm's rows are Drake's linearisation of the arm-only
  model (ArmStepModel), with no object columns; the objects' rows start
  from a kinematic prior (the orange moves with its velocity, which holds;
  the dustpan stays) and, from iteration 1, are fitted to the samples
  (gps/object_dynamics.fit_rows: time-varying linear regression pooled over
  the conditions, shrunk toward that prior): that is where contact with the
  brush enters, its push on the orange.
* **Cost** (tasks/sweep/object_cost.py): from the push's start the brush's
  front edge tracks the planned path moved sideways with the orange's
  offset, across the push, from where the plan expects it, so the LQR's gains have object columns:
  u = K_arm dx_arm + K_obj dx_obj + k (the LinearGaussianController on x,
  in the world's diagram: tasks/sweep/object_sampler.ObjectStateSampler).
* **The policy's inputs** are unchanged: the arm's features and nu. In the
  samples nu's orange box moves with the sample's orange
  (tasks/sweep/nu_model.py), so d o / d x has orange columns only through
  nu, and the C-step's policy linearisation (d pi/d o d o/d x) has object
  columns only there (none for the blind policy). The KL bound of the
  C-step then lets a controller's object gains grow as far as the state's
  spread along the orange allows: E_x KL(p || p_bar) charges the object
  columns K_obj - K_bar_obj through the orange's covariance, which the
  fitted dynamics' residuals set.
* **S-step**: the samples' displaced copies move the arm and the orange's
  position (the observation moves with them through nu), not the orange's
  velocity or the dustpan, which the policy does not see.
"""

from __future__ import annotations

import numpy as np

from drake_objattn.gps.linear_gaussian import LinearGaussianPolicy
from drake_objattn.gps.lqr import lqr_backward
from drake_objattn.tasks.pour.cost import PourCost
from drake_objattn.tasks.pour.kinematics import robot_features_and_jacobian
from drake_objattn.tasks.pour.sampling import SamplerSpec
from drake_objattn.tasks.sweep.gps import SweepGpsProblem, sweep_cost_weights
from drake_objattn.tasks.sweep.nu_model import NuModel
from drake_objattn.tasks.sweep.object_cost import ShiftWeights, SweepObjectCost, planned_orange
from drake_objattn.tasks.sweep.object_sampler import (
    object_models,
    object_policy_rollout,
    object_sample_job,
)
from drake_objattn.tasks.sweep.task_state import (
    ARM,
    DUSTPAN,
    NUM_STATES,
    OBJECTS,
    ORANGE_P,
    ORANGE_V,
    TaskStateReader,
)

#: Pseudo-observations per regressor of the object rows' prior
#: (gps/object_dynamics.fit_rows) and the steps either side pooled.
PRIOR_STRENGTH, POOL_WINDOW = 10.0, 2
#: The prior's orange velocity one control period on, per unit of it now
#: (1: it rolls on unchanged; the LQR then extrapolates a pushed orange's
#: sideways velocity over the rest of the push).
ORANGE_VELOCITY_PERSISTENCE = 1.0


class SweepObjectGpsProblem(SweepGpsProblem):
    """SweepGpsProblem on the task state x (23 entries); see the module."""

    dX = NUM_STATES

    def __init__(self, scenario, **kwargs):
        from drake_objattn.tasks.sweep.expert import ENTRY_X, LIP_X, PUSH_START_S
        from drake_objattn.tasks.sweep.replan import HEAD_PROUD
        from drake_objattn.tasks.sweep.success import sweep_objects, vector_targets

        attention_model = kwargs.get("attention_model")
        super().__init__(scenario, **kwargs)
        self.x0_arm = self.x0
        weights = sweep_cost_weights()
        plan_weights = type(weights)(**{**weights.__dict__, "mouth_pour": 0.0})
        fruit, pan = sweep_objects(scenario)
        targets = (vector_targets(getattr(attention_model, "extra", {}).get("vector_names"),
                                  fruit, pan, self.num_vectors) if self.num_vectors else [])
        orange_vector = targets.index(fruit) if fruit in targets else None
        self.starts, self.nominal_states, self.nu_models = [], [], []
        for k, (cond, station) in enumerate(zip(self.conditions, self.stations)):
            context = station.diagram.CreateDefaultContext()
            plant_context = station.plant.GetMyMutableContextFromRoot(context)
            station.plant.SetPositionsAndVelocities(plant_context, station.world.pr2.arm_instance,
                                                    self.x0_arm)
            reader = TaskStateReader(station.plant, station.world, cond.scenario)
            x0 = reader.read(plant_context)
            X_WD = station.plant.EvalBodyPoseInWorld(plant_context, reader.pan_body)
            o0 = x0[ORANGE_P]
            direction = X_WD.multiply(np.array([ENTRY_X, 0.0, 0.0]))[:2] - o0[:2]
            plan_cost = PourCost(self.kinematics, cond.nominal, plan_weights, dt=self.dt)
            o_star = planned_orange(plan_cost.p_target, o0, direction,
                                    touch=reader.lift + HEAD_PROUD,
                                    push_start=int(np.ceil(PUSH_START_S / self.dt - 1e-9)))
            lip = np.array([X_WD.inverse().multiply(o)[0] - LIP_X for o in o_star])
            cond.cost = SweepObjectCost(plan_cost, o_star, lip,
                                        ShiftWeights(weights.mouth_pour, PUSH_START_S), direction,
                                        dt=self.dt)
            Xn = np.zeros((self.T, NUM_STATES))
            Xn[:, ARM] = cond.nominal.x
            Xn[:, ORANGE_P] = o_star
            Xn[:, ORANGE_V] = np.gradient(o_star, self.dt, axis=0)
            Xn[:, DUSTPAN] = x0[DUSTPAN]
            self.starts.append(x0)
            self.nominal_states.append(Xn)
            pose = station.diagram.GetOutputPort("camera.body_pose").Eval(context)
            info = station.camera_info
            trace = self.traces[k] if self.num_vectors else None
            self.nu_models.append(NuModel(
                nu=np.asarray(cond.nu, float),
                centre=(np.asarray(trace.centre, float) if trace is not None
                        else np.zeros((self.T, 0, 2))),
                orange_vector=orange_vector, X_CW=pose.inverse().GetAsMatrix4(),
                intrinsics=(info.focal_x(), info.focal_y(), info.center_x(), info.center_y(),
                            info.width(), info.height())))
        # Displaced copies in the S-step: the arm and the orange's position.
        self.displaced_states = np.zeros(NUM_STATES, bool)
        self.displaced_states[ARM] = self.displaced_states[ORANGE_P] = True

    def condition_x0(self, i: int) -> np.ndarray:
        """Condition i's start x (the arm's x0, its orange and dustpan)."""
        return self.starts[i]

    def displacement_floors(self, min_q: float, min_v: float) -> np.ndarray:
        """(23,) the floor of each entry's displacement spread (S-step)."""
        floors = np.zeros(NUM_STATES)
        floors[:7], floors[7:14], floors[ORANGE_P] = min_q, min_v, 0.005
        return floors

    # -- controllers and dynamics --------------------------------------------
    def initial_controller(self, i: int, *, init_var: float) -> LinearGaussianPolicy:
        """TVLQR on x along the nominal (the orange where the plan expects it)."""
        X, U = self.nominal_states[i], self.conditions[i].nominal.u
        F, f = self.linearize(i, X, U)
        C, c = self.expand_cost(i, X, U)
        policy, _ = lqr_backward(F, f, C, c)
        cov = policy.cov
        scale = init_var / np.diagonal(cov, axis1=1, axis2=2).mean(axis=0).max()
        return LinearGaussianPolicy.from_covariance(policy.K, policy.k, cov * scale)

    def _embed(self, Fa, fa):
        """(F (T-1, 23, 30), f) from the arm's (T-1, 14, 21), with the
        objects' kinematic prior."""
        T1, n = len(Fa), NUM_STATES
        F = np.zeros((T1, n, n + 7))
        f = np.zeros((T1, n))
        F[:, ARM, ARM] = Fa[:, :, :14]
        F[:, ARM, n:] = Fa[:, :, 14:]
        f[:, ARM] = fa
        eye = np.eye(n)
        F[:, OBJECTS, OBJECTS] = eye[OBJECTS, OBJECTS]
        F[:, ORANGE_V, ORANGE_V] = ORANGE_VELOCITY_PERSISTENCE * np.eye(3)
        F[:, ORANGE_P, ORANGE_V] = self.dt * np.eye(3)
        return F, f

    def linearize(self, i: int, X, U):
        from drake_objattn.tasks.pour.sampling import linearize_along

        return self._embed(*linearize_along(self.dynamics, np.asarray(X)[:, ARM], U))

    def linearize_batch(self, requests) -> list[tuple]:
        arm = super().linearize_batch([(i, np.asarray(X)[:, ARM], U) for i, X, U in requests])
        return [self._embed(Fa, fa) for Fa, fa in arm]

    def fit_dynamics(self, samples, linearizations) -> list[tuple]:
        """The objects' rows fitted to this iteration's samples."""
        from drake_objattn.gps.object_dynamics import fit_rows

        return fit_rows(samples, linearizations, np.arange(OBJECTS.start, OBJECTS.stop),
                        window=POOL_WINDOW, strength=PRIOR_STRENGTH)

    # -- samples --------------------------------------------------------------
    sample_job_function = staticmethod(object_sample_job)

    def sample_spec(self, i: int) -> SamplerSpec:
        return SamplerSpec(self.conditions[i].scenario, self.T, self.dt, self.x0_arm)

    def sample(self, i: int, policy, noise=None):
        return object_sample_job((self.sample_spec(i), "controller", policy, None, noise))

    def sample_policy(self, i: int, act, noise=None):
        _, kinematics, world = object_models(self.sample_spec(i))
        return object_policy_rollout(kinematics, world, self.x0_arm, self.nu_models[i], act,
                                     noise, horizon=self.T, condition=i)

    def sample_batch(self, requests, net) -> list[tuple]:
        from drake_objattn import executor
        from drake_objattn.tasks.pour.sampling import network_weights

        if self.workers == 1 and executor.current()["executor"] in ("auto", "inprocess"):
            return [self.sample_policy(r[1], net.act_on_observation, r[2]) if r[0] == "policy"
                    else self.sample(r[1], r[2], r[3]) for r in requests]
        weights = network_weights(net) if any(r[0] == "policy" for r in requests) else None
        jobs = [(self.sample_spec(r[1]), "policy", self.nu_models[r[1]], weights, r[2])
                if r[0] == "policy" else (self.sample_spec(r[1]), "controller", r[2], None, r[3])
                for r in requests]
        results = executor.map_jobs(object_sample_job, jobs, workers=self.workers)
        failed = executor.failures(results)
        if failed:
            raise RuntimeError(f"GPS rollouts failed twice (their workers died): {failed}")
        return results

    def observations(self, i: int, X: np.ndarray):
        """(O (T, 20 + 4M), dO/dx (T, 20 + 4M, 23)): the arm's features and nu
        (the orange's box where the sample's orange is); x's objects reach O
        only through that box."""
        X = np.asarray(X, float)
        obs_t, D_arm = robot_features_and_jacobian(self.kinematics, X[:, ARM])
        model = self.nu_models[i]
        nus, D_nu = zip(*(model.nu_at(t, X[t, ORANGE_P]) for t in range(self.T)))
        nu, D_nu = np.array(nus), np.array(D_nu)
        D = np.zeros((self.T, obs_t.shape[1] + nu.shape[1], NUM_STATES))
        D[:, :obs_t.shape[1], ARM] = D_arm
        D[:, obs_t.shape[1]:, ORANGE_P] = D_nu
        return np.hstack([obs_t, nu]), D
