"""Guided policy search for pouring: the Drake side of MDGPS.

`gps/mdgps.py` is the algorithm (numpy + torch); this module is the
problem it solves, built from Drake:

* **Conditions** (`tasks/pour/conditions.py`): mug placements spread over the
  pouring region (a jittered grid, so 8 conditions cover it), each with its
  own Scenario (`condition_scenario`).
* **Nominal** (`nominal_trajectory`, tasks/pour/nominal.py): the expert's InverseKinematics
  keyframes (tasks/pour/expert.py) joined by Drake's
  KinematicTrajectoryOptimization (a B-spline through the keyframes at fixed
  times, zero end velocities, the arm's velocity limits, minimal path
  energy), sampled every dt, with the torques from inverse dynamics on the
  counterbalanced arm model (joint damping included).
* **Cost** (`PourCost`, tasks/pour/cost.py): the bottle mouth's position p_m(q) against the
  nominal's mouth path relative to the mug, the bottle axis a(q) (its tilt)
  against the nominal's, joint velocity while pouring and torque; expanded
  to second order (Gauss-Newton, with Drake's frame Jacobians) around any
  trajectory.
* **Samples** (`ArmSampler`, tasks/pour/sampling.py): rollouts of the LinearGaussianController on
  the arm-only discrete plant (the simulation's own time step and solver;
  no almonds: the counterbalance carries them), one Diagram swapped per
  sample.
* **Local dynamics**: Drake's exact linearisation (ArmStepModel) at the mean
  of the samples.
* **Observations** (`robot_features_and_jacobian`, tasks/pour/kinematics.py): the policy input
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
  conv layers + spatial softmax (perception.loaded_models.RawPixelPerception)
  instead, and its 64 numbers are held over the episode in place of nu, as
  FeaturePoints(latch=True) does in the closed loop.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.gps.linear_gaussian import LinearGaussianPolicy
from drake_objattn.gps.lqr import lqr_backward
from drake_objattn.tasks.pour.conditions import condition_positions, condition_scenario
from drake_objattn.tasks.pour.cost import PourCost, PourCostWeights
from drake_objattn.tasks.pour.kinematics import ArmKinematics, robot_features_and_jacobian
from drake_objattn.tasks.pour.nominal import Nominal, nominal_trajectory
from drake_objattn.tasks.pour.sampling import (
    ArmSampler,
    SamplerSpec,
    linearize_along,
    linearize_job,
    network_weights,
    policy_rollout,
    sample_job,
)
from drake_objattn.timing import CONTROL_DT, HORIZON

#: Camera frames per control step (10 Hz camera, 20 Hz control).
CONTROL_STEPS_PER_FRAME = 2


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
    `rawpixels` (a perception.loaded_models.RawPixelPerception, with no attention)
    the raw-pixel baseline: the first frame's feature points in place of nu.
    `mug_scales`: condition i's mug is the scenario's, scaled uniformly by
    mug_scales[i % len(mug_scales)] (its rim height with it), so that the
    policy sees several heights and can read the height from nu's box.
    `redraw_layout`: each condition's other objects and clutter drawn from a
    seed of its own, the odd conditions bare
    (pretraining/cluttered_mug_renderer.condition_layout); otherwise all share the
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
                from drake_objattn.pretraining.cluttered_mug_renderer import condition_layout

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
