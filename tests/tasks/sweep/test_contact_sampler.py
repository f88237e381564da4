"""The sweep's GPS samples run in the full world (tasks/sweep/contact_sampler.py)."""

import numpy as np
import pytest

from drake_objattn.scenario import load_scenario
from drake_objattn.resources import diagrams_dir


@pytest.fixture(scope="module")
def problem():
    from drake_objattn.tasks.sweep.gps import SweepGpsProblem

    scenario = load_scenario(filename=diagrams_dir() / "sweep.yaml")
    return SweepGpsProblem(scenario, num_conditions=1, progress=False)


def _fruit_xy(world, scenario):
    from drake_objattn.tasks.sweep.success import sweep_objects

    fruit, _ = sweep_objects(scenario)
    plant = world.plant
    body = plant.GetBodyByName(fruit)
    return plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(world._context),
                                     body).translation()[:2]


def test_controller_sample_pushes_the_real_orange_and_repeats_exactly(problem):
    from drake_objattn.tasks.sweep.contact_sampler import contact_world

    cond = problem.conditions[0]
    controller = problem.initial_controller(0, init_var=0.1)
    X, U = problem.sample(0, controller)
    world, _ = contact_world(problem.sample_spec(0))
    moved = np.linalg.norm(_fruit_xy(world, cond.scenario) - np.asarray(cond.xy_yaw[:2]))
    assert moved > 0.05  # the brush pushed it: the sample ran under contact
    X2, U2 = problem.sample(0, controller)  # reset restores the orange too
    assert np.array_equal(X, X2) and np.array_equal(U, U2)
    assert np.all(np.abs(U) <= world.effort_limits + 1e-12)


def test_contact_world_judges_the_sweep_where_its_orange_is(problem):
    from drake_objattn.tasks.sweep.contact_sampler import contact_world

    world, _ = contact_world(problem.sample_spec(0))
    world.reset(problem.x0)
    before = world.outcome()  # the orange where the layout put it: 14.7 cm before the lip
    assert not before.success and before.behind_lip_m < -0.1
    problem.sample(0, problem.initial_controller(0, init_var=0.1))
    after = world.outcome()  # pushed past the lip (measured: swept, 12.7 cm behind it)
    assert after.behind_lip_m > before.behind_lip_m + 0.05, (before, after)


def test_contact_world_refuses_a_state_it_is_not_in(problem):
    from drake_objattn.tasks.sweep.contact_sampler import contact_world

    world, _ = contact_world(problem.sample_spec(0))
    x = world.reset(problem.x0)
    with pytest.raises(ValueError, match="not the world's current arm state"):
        world.step(x + 0.1, np.zeros(7))


def test_batch_in_spawned_workers_equals_the_serial_samples(problem):
    import torch

    from drake_objattn import executor
    from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet

    net = PolicyNet(PolicyConfig(num_vectors=0), generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        net.mlp[-1].weight.mul_(0.01)  # small torques: the arm sags, nothing explodes
    controller = problem.initial_controller(0, init_var=0.1)
    noise = np.random.default_rng(0).normal(0, 0.05, (problem.T, 7))
    requests = [("policy", 0, noise), ("controller", 0, controller, noise)]
    serial = [problem.sample_policy(0, net.act_on_observation, noise),
              problem.sample(0, controller, noise)]
    problem.workers = 2  # "auto" with 2 workers: spawned processes
    try:
        assert executor.current()["executor"] == "auto"
        batch = problem.sample_batch(requests, net)
    finally:
        problem.workers = 1
    for (X, U), (Xb, Ub) in zip(serial, batch):
        assert np.array_equal(X, Xb) and np.array_equal(U, Ub)
