"""Guided policy search for sweeping: the Drake side of MDGPS for the sweep.

The same problem as the pour's (tasks/pour/gps.py, PourGpsProblem, whose
sampling, linearisation and observation machinery this reuses), with:

* **Conditions** (`tasks/sweep/conditions.condition_poses`): the orange and
  the dustpan each on its own jittered grid over its region, paired; a
  layout the expert cannot reach is replaced by the next grid's.
* **Nominal**: KinematicTrajectoryOptimization through the sweep expert's
  keyframes (tasks/sweep/expert.py: via, approach, brush down behind the
  orange, a straight push past the dustpan's lip, lift) planned from the
  privileged orange and dustpan poses, torques by inverse dynamics on the
  arm model. The keyframes and the path keep the arm 1 cm off the table
  (`clear_table`, tasks/table_clearance.py). Without it the nominals of
  some layouts run the upper arm or the forearm 3-10 mm into the table's
  near edge, which the arm-only plant does not see and the world does (the
  TVLQR rollouts of 5 of 16 layouts pressed on it, up to 195 N). The
  clearance lifts the initial TVLQR controllers from 5/8 to 7/8 training
  layouts swept in full contact (`benchmarks/local_controllers.py
  --scenario_file diagrams/sweep.yaml [--no_clear_table]`).
* **Cost** (`SweepCost` = PourCost on `BrushKinematics`): the brush's front
  edge p_b(q) against the nominal's front-edge path (which is planned
  relative to the orange and the dustpan), the brush's heading (tool x)
  against the nominal's, joint-space terms and torque; the push weights
  from the push's start (PUSH_START_S).
* **Samples**: the condition's full world under real contact (table,
  orange, dustpan; tasks/sweep/contact_sampler.py), not the arm-only plant
  the pour samples on: the bristles ride 12 mm over the table, and a brush
  that dips there passes through the arm-only plant unpunished and drags in
  the world. The linearisation stays the arm-only model's (ArmStepModel),
  the samples' residuals about it carrying what contact adds.
* **nu** (`expert_nu`): the orange rolls, so nu follows the frames. Along
  each condition it is what the head camera sees along the expert's own
  full-contact rollout of that condition (the orange and dustpan pushed by
  the real brush): RegionProposer and ObjectFeaturizer at the camera's
  rate, the frozen attention at every control step, with the same hold rule
  as the closed loop's TaskAttention(hold_below=HOLD_BELOW)
  (systems/task_attention.hold_confident): a vector whose argmax
  probability drops below HOLD_BELOW (its object hidden by the arm or the
  brush) keeps its last confident box.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.systems.task_attention import SWEEP_HOLD_BELOW as HOLD_BELOW
from drake_objattn.tasks.pour.cost import PourCost, PourCostWeights
from drake_objattn.tasks.pour.gps import PourCondition, PourGpsProblem
from drake_objattn.tasks.pour.nominal import nominal_trajectory
from drake_objattn.tasks.sweep.contact_sampler import (
    ContactSpec,
    contact_sample_job,
    contact_world,
)
from drake_objattn.tasks.sweep.kinematics import BrushKinematics
from drake_objattn.timing import CONTROL_DT, HORIZON

#: The sweep's S-step budget (MdgpsConfig fields; part of SWEEP_RECIPE).
#: The network must follow local controllers that push through contact:
#: with the pour's 3000 / 1000 steps on the arm-clearing nominal (8 layouts,
#: 4x80), the brush edge ended a median 47 mm off at 5 s (arm-only plant,
#: the training layouts) and 0/16 held-out layouts were swept; with 20000 /
#: 5000, 7.2 mm and 5/16 [0.14, 0.56] (an 8-layout policy; 1506 s of GPS on
#: 2 cores shared with one other job).
SWEEP_TRAIN_STEPS = {"first_train_steps": 20000, "train_steps": 5000}

#: The sweep's MDGPS recipe (train-policy --task sweep uses it unless a flag
#: says otherwise): 60 layouts, 5 samples each, 1 iteration, a 4x160
#: network, SWEEP_TRAIN_STEPS. Coverage of the layouts is what the sweep
#: lacked: with 8 layouts the held-out ones lay a median 81 mm from the
#: nearest training one and 5/16 were swept; 40 covered the demonstrations'
#: narrower regions (median 36 mm) and 60 cover sweep.yaml's wider ones.
#: The iteration count was chosen on held-out layouts 500..563 for two
#: seeds (the vision policy after 1, 2, 3, 4 iterations: seed 3 39, 26, 32,
#: 32 of 64; seed 4 35, 36, 36, 29): the C-steps did not pay on the wider
#: regions. Each pulls the local controllers toward the policy (KL about
#: 150-200 nats a step) and the samples' cost rises from 144 to 440-1290,
#: the blind policy's to 6500-17000; one iteration is the S-step on the
#: initial controllers' samples (docs/sweeping.md, "The regions").
#: The nominal is the searching teacher's (tasks/sweep/plan_variants.py),
#: with 5 samples a layout: on held-out layouts 500..563 the vision policy
#: (seed 3) swept 38/64 from the searching teacher with 2 samples, 43/64
#: with 5 and 44/64 with 5 and --init_var 1.0; the plan teacher's with 2,
#: 39/64. On its own 60 training layouts (all swept by the teacher) the
#: 2-sample policy swept 40/60: the fit, not the coverage, loses the most.
SWEEP_RECIPE = {"conditions": 60, "samples": 5, "iterations": 1,
                "hidden": (160, 160, 160, 160), **SWEEP_TRAIN_STEPS, "teacher": "search"}


def sweep_cost_weights() -> PourCostWeights:
    """PourCostWeights for the push: the front edge tracked hard from the
    push's start, no penalty on moving then (the push moves)."""
    from drake_objattn.tasks.sweep.expert import PUSH_START_S

    return PourCostWeights(mouth_approach=300.0, mouth_pour=3000.0, axis_approach=30.0,
                           axis_pour=300.0, velocity_pour=0.0, pour_start=PUSH_START_S)


@dataclasses.dataclass
class NuTrace:
    """Along one full-contact expert rollout: nu with and without the hold,
    the argmax probabilities and the ground-truth boxes (normalised xyxy,
    NaN when fewer than 20 pixels are visible), per control step."""

    nu: np.ndarray  # (T, M, 4) with the hold (what the policy is trained on)
    nu_raw: np.ndarray  # (T, M, 4) the per-frame argmax
    prob: np.ndarray  # (T, M)
    gt: np.ndarray  # (T, M, 4) the vector's object (by vector name)
    centre: np.ndarray  # (T, M, 2) its true centre projected into the image (normalised),
    #                     seen or hidden
    success: bool  # the expert's own rollout


def expert_nu(scenario, perception, attention_model, *, hold_below: float = HOLD_BELOW,
              horizon: int = HORIZON, dt: float = CONTROL_DT, clear_table: bool = True,
              sweep_variant=None) -> NuTrace:
    """nu along the expert's full-contact rollout of `scenario` (one layout),
    tracking the plan GPS's nominal is drawn through (`clear_table`, or the
    searching teacher's `sweep_variant`, as SweepGpsProblem's): every layout
    with a nominal has its nu, also those whose keyframes only the cleared
    plan's IK restarts reach."""
    from pydrake.systems.analysis import Simulator

    from drake_objattn.perception.boxes import gt_boxes_from_label
    from drake_objattn.systems.task_attention import TaskAttention, hold_confident
    from drake_objattn.tasks.collect_demos import build_expert_rig
    from drake_objattn.tasks.sweep.success import (
        fruit_centre_offset,
        sweep_objects,
        sweep_outcome,
        vector_targets,
    )

    rig = build_expert_rig(scenario, perception, clear_table=clear_table,
                           sweep_variant=sweep_variant)
    info = rig.parts.camera_info
    W, H = info.width(), info.height()
    attention = TaskAttention(model=attention_model, width=W, height=H, period=dt)
    M = attention.num_vectors
    fruit, pan = sweep_objects(scenario)
    targets = vector_targets(getattr(attention_model, "extra", {}).get("vector_names"), fruit,
                             pan, M)
    objects = {n: rig.parts.world.objects[n] for n in set(targets)}
    simulator = Simulator(rig.diagram)
    context = simulator.get_mutable_context()
    hyp_port = rig.diagram.GetOutputPort("perception.object_hypotheses")
    label_port = rig.diagram.GetOutputPort("camera.label_image")
    nu = np.zeros((horizon, M, 4), np.float32)
    raw = np.zeros((horizon, M, 4), np.float32)
    prob = np.zeros((horizon, M), np.float32)
    gt = np.full((horizon, M, 4), np.nan, np.float32)
    centre = np.zeros((horizon, M, 2), np.float32)
    pose_port = rig.diagram.GetOutputPort("camera.body_pose")
    plant = rig.parts.plant
    plant_context = plant.GetMyContextFromRoot(context)
    lifts = {n: fruit_centre_offset(rig.parts.world, n) if objects[n].kind == "fruit" else 0.02
             for n in objects}
    held = np.zeros((M, 5), np.float32)
    confident = np.zeros(M, bool)
    scale = np.array([W, H, W, H], np.float32)
    simulator.Initialize()
    for k in range(horizon):
        simulator.AdvanceTo(k * dt + 3e-3)  # after the camera and perception of tick k
        hypotheses = hyp_port.Eval(context)
        frame, _ = attention.attend(hypotheses)
        raw[k], prob[k] = frame[:, :4], frame[:, 4]
        held, confident = hold_confident(held, confident, frame, hold_below,
                                         has_hypotheses=len(hypotheses) > 0)
        nu[k] = held[:, :4]
        if k % 2 == 0:
            label = np.asarray(label_port.Eval(context).data[..., 0])
            boxes = gt_boxes_from_label(label, objects)
        gt[k] = np.array([boxes[n] / scale for n in targets])
        X_WC = pose_port.Eval(context)
        for j, n in enumerate(targets):
            p_W = plant.EvalBodyPoseInWorld(plant_context, objects[n].body).multiply(
                np.array([0.0, 0.0, lifts[n]]))
            x, y, z = X_WC.inverse().multiply(p_W)
            centre[k, j] = [(info.focal_x() * x / z + info.center_x()) / W,
                            (info.focal_y() * y / z + info.center_y()) / H]
    simulator.AdvanceTo(horizon * dt)
    outcome = sweep_outcome(rig.parts.plant, plant_context, rig.parts.world, fruit=fruit,
                            dustpan=pan)
    return NuTrace(nu=nu, nu_raw=raw, prob=prob, gt=gt, centre=centre, success=outcome.success)


def expert_nu_job(job) -> NuTrace:
    """expert_nu in any worker: job = (layout scenario, attention file,
    hold_below, horizon, dt, clear_table[, sweep_variant]). The model and its perception are
    loaded once per process (attention.pipeline.attention_and_perception); torch
    runs on one thread, as in train_policy's own process, so that the nu is
    the one a serial setup computes."""
    import torch

    from drake_objattn.attention.pipeline import attention_and_perception

    scenario, attention_path, hold_below, horizon, dt, clear_table, *variant = job
    torch.set_num_threads(1)
    model, perception = attention_and_perception(attention_path)
    return expert_nu(scenario, perception, model, hold_below=hold_below, horizon=horizon, dt=dt,
                     clear_table=clear_table, sweep_variant=variant[0] if variant else None)


class SweepGpsProblem(PourGpsProblem):
    """The sweeping conditions with everything MDGPS asks of them: the
    interface of PourGpsProblem (gps/mdgps.py), two attention vectors
    (orange, dustpan) or none (the no-vision baseline).

    `attention_path`: the file `attention_model` was loaded from, whose
    perception is `perception_for(attention_model)`; with it and workers > 1
    the layouts' expert nu (one full-contact rollout with the camera and the
    attention each) run in the workers (expert_nu_job), the same nu as a
    serial setup's.

    `plan_search` (a tasks/sweep/plan_variants.PlanSearch, or a tuple of
    its SweepPlanVariant): each layout's nominal is the searching teacher's,
    the first variant whose tracked rollout sweeps in the layout's world or,
    with the PlanSearch's draws, the one whose noisy rollouts sweep most
    (the searches run in the workers); a layout none of them sweeps is
    replaced by the next grid's, as an unplannable one is. None: the
    cleared plan (`clear_table`), swept or not."""

    def __init__(self, scenario, *, num_conditions: int, perception=None, attention_model=None,
                 seed_offset: int = 0, horizon: int = HORIZON, dt: float = CONTROL_DT,
                 weights: PourCostWeights | None = None, progress: bool = True,
                 workers: int = 1, hold_below: float = HOLD_BELOW, clear_table: bool = True,
                 attention_path=None, plan_search=None):
        from tqdm import tqdm

        from drake_objattn import executor
        from drake_objattn.diagram import MakeObjAttnDiagram
        from drake_objattn.tasks.collect_demos import plan_for
        from drake_objattn.tasks.planning import PlanningError
        from drake_objattn.tasks.sweep.conditions import condition_poses, flat_pose, sweep_scenario
        from drake_objattn.world.arm_dynamics import ArmStepModel

        if scenario.task != "sweep":
            raise ValueError(f"SweepGpsProblem needs a sweep scenario, got task {scenario.task!r}")
        if attention_model is not None and perception is None:
            raise ValueError("nu needs the perception pipeline: pass perception")
        if int(num_conditions) != num_conditions or num_conditions < 1:
            raise ValueError(f"num_conditions={num_conditions!r} must be a positive integer")
        self.T, self.dt = int(horizon), float(dt)
        self.scenario, self.workers = scenario, int(workers)
        self.num_vectors = 0 if attention_model is None else attention_model.config.num_vectors
        self.kinematics = BrushKinematics(scenario)
        self.dynamics = ArmStepModel(scenario, control_dt=dt)
        self.x0 = np.concatenate([np.asarray(scenario.pr2.right_arm_q0, float), np.zeros(7)])
        self.conditions: list[PourCondition] = []
        self.stations, self.traces, self.skipped = [], [], []
        weights = weights or sweep_cost_weights()
        wanted = condition_poses(scenario, num_conditions, seed_offset=seed_offset)
        spare = iter(p for k in range(1, 20)
                     for p in condition_poses(scenario, num_conditions,
                                              seed_offset=seed_offset + 1000 * k))
        self.variants = [None] * int(num_conditions)
        if plan_search is not None:
            wanted, self.variants = self._searched_layouts(scenario, wanted, spare, plan_search,
                                                           progress)
        bar = tqdm(total=int(num_conditions), desc="conditions", disable=not progress)
        planned = []  # (poses, layout scenario, station, nominal) per condition
        for poses, variant in zip(wanted, self.variants):
            while True:
                cond = sweep_scenario(scenario, poses)
                station = MakeObjAttnDiagram(cond)
                try:
                    plan = plan_for(cond, station.world, clear_table=clear_table,
                                    sweep_variant=variant)
                    nominal = nominal_trajectory(plan, self.kinematics.plant, horizon=horizon,
                                                 dt=dt)
                    break
                except PlanningError as e:  # out of reach (IK or the trajectory
                    # optimisation through the keyframes): the next spare layout
                    self.skipped.append({"layout": flat_pose(poses, scenario), "why": str(e)})
                    poses = next(spare)
            planned.append((poses, cond, station, nominal))
            bar.update(1)
        bar.close()
        if attention_model is not None:
            if attention_path is not None and self.workers > 1:
                bar = tqdm(total=len(planned), desc="expert nu", disable=not progress)
                self.traces = executor.map_jobs(
                    expert_nu_job,
                    [(cond, str(attention_path), hold_below, horizon, dt, clear_table, v)
                     for (_, cond, _, _), v in zip(planned, self.variants)],
                    workers=self.workers, on_done=lambda _: bar.update(1))
                bar.close()
                failed = executor.failures(self.traces)
                if failed:
                    raise RuntimeError(f"expert nu failed in the workers: {failed}")
            else:
                self.traces = [expert_nu(cond, perception, attention_model,
                                         hold_below=hold_below, horizon=horizon, dt=dt,
                                         clear_table=clear_table, sweep_variant=v)
                               for (_, cond, _, _), v in tqdm(list(zip(planned, self.variants)),
                                                              desc="expert nu",
                                                              disable=not progress)]
        for k, (poses, cond, station, nominal) in enumerate(planned):
            cost = PourCost(self.kinematics, nominal, weights, dt=dt)
            nu = (self.traces[k].nu if attention_model is not None
                  else np.zeros((self.T, 0, 4), np.float32))
            self.stations.append(station)
            self.conditions.append(PourCondition(len(self.conditions),
                                                 tuple(flat_pose(poses, scenario)), cond,
                                                 nominal, cost, nu))

    def _searched_layouts(self, scenario, wanted, spare, variants, progress):
        """(layouts, variant kept per layout): the searching teacher on every
        wanted layout (in the workers), a layout it does not sweep replaced
        by the next spare, searched in turn; self.skipped says why."""
        from tqdm import tqdm

        from drake_objattn import executor
        from drake_objattn.tasks.sweep.conditions import flat_pose, sweep_scenario
        from drake_objattn.tasks.sweep.plan_variants import PlanSearch, search_job

        search = PlanSearch.of(variants)
        layouts, kept = list(wanted), [None] * len(wanted)
        todo, attempt = list(range(len(layouts))), 0
        bar = tqdm(total=len(layouts), desc="teacher search", disable=not progress)
        while todo:
            # the robust search's noise: one seed per (layout slot, attempt)
            found = executor.map_jobs(search_job,
                                      [(sweep_scenario(scenario, layouts[i]), search,
                                        100 * i + attempt) for i in todo],
                                      workers=self.workers)
            attempt += 1
            failed = executor.failures(found)
            if failed:
                raise RuntimeError(f"the teacher's search failed in the workers: {failed}")
            again = []
            for i, result in zip(todo, found):
                if result.success:
                    kept[i] = result.variant
                    bar.update(1)
                    continue
                self.skipped.append({"layout": flat_pose(layouts[i], scenario),
                                     "why": "no plan variant sweeps: " + "; ".join(
                                         f"{t['variant']} " + (t["unreachable"]
                                                                if "unreachable" in t else
                                                                f"to_pan_m {t['to_pan_m']}")
                                         for t in result.tried)})
                layouts[i] = next(spare)
                again.append(i)
            todo = again
        bar.close()
        return layouts, kept

    #: One rollout job in any worker (sample_batch): the full world's.
    sample_job_function = staticmethod(contact_sample_job)

    def sample_spec(self, i: int) -> ContactSpec:
        """Condition i's world (its orange and dustpan placed)."""
        return ContactSpec(self.conditions[i].scenario, self.T, self.dt, self.x0)

    def sample(self, i: int, policy, noise=None):
        """(X, U) of local controller `policy` in condition i's full world."""
        return contact_sample_job((self.sample_spec(i), "controller", policy, None, noise))

    def sample_policy(self, i: int, act, noise=None):
        """(X, U) of the global policy `act` in condition i's full world."""
        from drake_objattn.tasks.pour.sampling import policy_rollout

        world, kinematics = contact_world(self.sample_spec(i))
        world.reset(self.x0)
        return policy_rollout(kinematics, world, self.x0, self.conditions[i].nu, act, noise,
                              horizon=self.T, condition=i)

    def describe(self) -> list[dict]:
        return [{"condition": c.index, "layout": [round(v, 4) for v in c.xy_yaw],
                 "nu_first": c.nu[0].round(3).tolist(),
                 **({} if v is None else {"plan_variant": v.name})}
                for c, v in zip(self.conditions, self.variants)]
