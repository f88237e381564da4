"""DAgger for the sweep: the policy supervised by the re-planning teacher on
the states it visits itself (Ross et al. 2011; PLATO, Kahn et al. 2017).

Each iteration rolls out, in every layout of the iteration, the closed loop
the evaluation runs (closed_loop.MakeClosedLoopDiagram: the head camera,
RegionProposer, ObjectFeaturizer, TaskAttention following the orange, the
PolicyMlp, the world under real contact), with the arm driven by
beta u* + (1 - beta) u_pi: u_pi the PolicyMlp's torque, u* the teacher's
(tasks/sweep/replan.SweepPushLaw on the true state: the arm, the orange's
centre and velocity, the dustpan's pose), beta = beta_decay^iteration (1:
the teacher alone, at first). At every control step the policy's own
observation (its robot-features and nu ports, exactly what PolicyMlp reads)
is recorded with u* as its label; the labelled states of all iterations are
aggregated and the network refitted on them (plain squared error in N m,
gps/policy_training.train_weighted with identity weights). The true state
reaches only the labels, never the observation. Each iteration draws fresh
layouts (the orange and dustpan grids of tasks/sweep/conditions, from
DAGGER_SEED_OFFSET on), so the policy sees 4 x 32 layouts over a run.
"""

from __future__ import annotations

import dataclasses
import types

import numpy as np

from drake_objattn.timing import CONTROL_DT, EPISODE_S, HORIZON

#: train-policy --method dagger's defaults (the sweep).
DAGGER_RECIPE = {"conditions": 32, "iterations": 4, "beta_decay": 0.5,
                 "first_train_steps": 20000, "train_steps": 5000,
                 "hidden": (160, 160, 160, 160)}
#: The layouts of iteration i are condition_poses(seed_offset=DAGGER_SEED_OFFSET + i):
#: none of GPS's (seed_offset 0, its spares 1000 k) and none of the
#: evaluation's (drawn from the splits' own streams).
DAGGER_SEED_OFFSET = 50000
#: First entry of the DART noise's seeds (then the run's seed, the iteration, the layout).
DAGGER_NOISE_STREAM = 59
#: After the PolicyMlp's update (offset 4 ms) and before the plant's next step (5 ms).
READ_OFFSET_S = 4.5e-3


@dataclasses.dataclass(frozen=True)
class DaggerJob:
    """One DAgger rollout in any worker."""

    scenario: object  # one layout (the orange and the dustpan fixed)
    weights: bytes  # the network (tasks/pour/sampling.network_weights)
    attention: str | None  # the attention file (None: the no-vision policy)
    beta: float  # the teacher's share of the applied torque
    # DART (Laskey et al. 2017): the applied torque perturbed by N(0, (noise x
    # each joint's effort limit)^2), drawn afresh each control step from
    # noise_seed; the labels stay the teacher's torque. 0: no noise.
    noise: float = 0.0
    noise_seed: tuple = ()


def dagger_rollout(scenario, *, net, attention_model, perception, beta: float,
                   noise: float = 0.0, noise_seed: tuple = ()) -> dict:
    """One closed-loop rollout driven by beta u* + (1 - beta) u_pi: {"obs":
    (T, obs_dim) the policy's observations, "labels": (T, 7) the teacher's
    torques there, "applied": (T, 7) the commanded torques (before the
    effort limits), "success": the sweep's outcome, "teacher_share": beta}.
    Raises tasks.planning.PlanningError when the layout has no cleared plan
    (the teacher's approach)."""
    from pydrake.systems.analysis import Simulator

    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.gps.policy_net import observation
    from drake_objattn.systems.sweep_replanner import SweepReplanner
    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.sweep.replan_rig import push_law
    from drake_objattn.tasks.sweep.success import sweep_objects, sweep_outcome

    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta={beta!r} must be in [0, 1]")
    if not 0.0 <= noise <= 1.0:
        raise ValueError(f"noise={noise!r} must be in [0, 1] (a share of the effort limits)")
    loop = MakeClosedLoopDiagram(scenario, perception=perception,
                                 attention_model=attention_model, policy=net)
    station, mlp = loop.station, loop.policy
    fruit, pan = sweep_objects(scenario)
    plan = plan_for(scenario, station.world, clear_table=True)
    law, lift = push_law(scenario, types.SimpleNamespace(world=station.world), plan, fruit)
    truth = SweepReplanner(law=law, plant=station.plant, orange=fruit, dustpan=pan,
                           orange_centre_height=lift)
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    mlp_context = mlp.GetMyMutableContextFromRoot(context)
    plant, arm = station.plant, station.world.pr2.arm_instance
    plant_context = plant.GetMyContextFromRoot(context)
    m = net.config.num_vectors
    obs = np.zeros((HORIZON, net.config.obs_dim), np.float32)
    labels = np.zeros((HORIZON, 7), np.float32)
    applied = np.zeros((HORIZON, 7))
    limits = np.asarray(station.world.pr2.effort_limits, float)
    perturb = (np.random.default_rng([DAGGER_NOISE_STREAM, *map(int, noise_seed)])
               .standard_normal((HORIZON, 7)) * noise * limits if noise > 0 else
               np.zeros((HORIZON, 7)))
    simulator.Initialize()
    for k in range(HORIZON):
        t = k * CONTROL_DT
        simulator.AdvanceTo(t + READ_OFFSET_S)
        features = mlp.get_robot_features_input_port().Eval(mlp_context)
        nu = (np.asarray(mlp.get_nu_input_port().Eval(mlp_context)).reshape(m, 5)[:, :4]
              if m else np.zeros((0, 4)))
        obs[k] = observation(features, nu, net.config)
        x_arm = plant.GetPositionsAndVelocities(plant_context, arm)
        centre, velocity, X_WD = truth.objects_from_state(plant.GetPositionsAndVelocities(
            plant_context))
        u_star = law(t, x_arm[:7], x_arm[7:], centre, velocity, X_WD).torque
        labels[k] = u_star
        held = mlp_context.get_mutable_discrete_state(0)  # the PolicyMlp's one state: u_pi
        applied[k] = beta * u_star + (1.0 - beta) * held.CopyToVector() + perturb[k]
        if beta > 0.0 or noise > 0.0:
            held.SetFromVector(applied[k])
    simulator.AdvanceTo(EPISODE_S)
    outcome = sweep_outcome(plant, plant_context, station.world, fruit=fruit, dustpan=pan)
    return {"obs": obs, "labels": labels, "applied": applied, "success": outcome.success,
            "to_pan_m": round(float(outcome.to_pan_m), 4), "teacher_share": float(beta)}


def dagger_rollout_job(job: DaggerJob) -> dict:
    """dagger_rollout in any worker (the attention and its perception loaded
    once per process; torch on one thread); a layout without a cleared plan
    comes back as {"unreachable": why}."""
    import torch

    from drake_objattn.tasks.planning import PlanningError
    from drake_objattn.tasks.pour.sampling import network_from_weights

    torch.set_num_threads(1)
    model = perception = None
    if job.attention is not None:
        from drake_objattn.attention.pipeline import attention_and_perception

        model, perception = attention_and_perception(job.attention)
    try:
        return dagger_rollout(job.scenario, net=network_from_weights(job.weights),
                              attention_model=model, perception=perception, beta=job.beta,
                              noise=job.noise, noise_seed=job.noise_seed)
    except PlanningError as e:
        return {"unreachable": str(e)}


def iteration_layouts(scenario, num: int, iteration: int) -> list[dict]:
    """The layouts (poses) DAgger iteration `iteration` rolls out in."""
    from drake_objattn.tasks.sweep.conditions import condition_poses

    return condition_poses(scenario, num, seed_offset=DAGGER_SEED_OFFSET + int(iteration))


def set_normalization(net, obs, labels) -> None:
    """The network's input and output scaling from the first data set (as
    gps/mdgps.Mdgps does from its first S-step)."""
    mean, std = obs.mean(axis=0), obs.std(axis=0)
    std = np.where(std < 1e-3, 1.0, std)
    net.set_normalization(mean, std, np.maximum(np.abs(labels).std(axis=0), 0.05))


def refit(net, obs, labels, *, steps: int, batch_size: int, lr: float, weight_decay: float,
          generator) -> float:
    """The network trained in place on the aggregated labelled states
    (squared torque error in N m); the mean loss of the last 50 steps."""
    from drake_objattn.gps.policy_training import train_weighted

    eye = np.repeat(np.eye(labels.shape[1], dtype=np.float32)[None],
                    len(labels), axis=0)
    return train_weighted(net, obs, labels, eye, steps=steps, batch_size=batch_size, lr=lr,
                          weight_decay=weight_decay, generator=generator)
