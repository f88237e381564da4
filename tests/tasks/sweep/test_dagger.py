"""DAgger for the sweep (tasks/sweep/dagger.py, train_dagger.py): the
policy's observation is what its own ports read, never the true state; the
teacher's share mixes the applied torque; the run resumes exactly."""

import numpy as np
import pytest
import torch

from conftest import DIAGRAMS
from drake_objattn.scenario import load_scenario


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(filename=DIAGRAMS / "sweep.yaml")


@pytest.fixture(scope="module")
def layout(scenario):
    from drake_objattn.tasks.sweep.conditions import sweep_scenario
    from drake_objattn.tasks.sweep.dagger import iteration_layouts

    return sweep_scenario(scenario, iteration_layouts(scenario, 1, 0)[0])


def _net(num_vectors=0):
    from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet

    return PolicyNet(PolicyConfig(num_vectors=num_vectors, hidden=(16, 16)),
                     generator=torch.Generator().manual_seed(0))


def test_the_policy_reads_only_its_robot_features_and_nu_in_the_loop(scenario, layout):
    """The audit, in the closed loop DAgger rolls out: the PolicyMlp's
    inputs come from RobotFeatures (the arm's q, v) and TaskAttention (the
    camera's nu), nothing from the plant's full state or the teacher."""
    from drake_objattn.attention.pipeline import attention_and_perception
    from drake_objattn.closed_loop import MakeClosedLoopDiagram

    model, perception = attention_and_perception(
        DIAGRAMS.parent / "attention" / "sweep_orange_dustpan.pt")
    loop = MakeClosedLoopDiagram(layout, perception=perception, attention_model=model,
                                 policy=_net(2))
    mlp = loop.policy
    sources = {mlp.get_input_port(i).get_name(): system.get_name()
               for (system_in, i), (system, _) in loop.diagram.connection_map().items()
               if system_in is mlp}
    assert sources == {"robot_features": "robot_features", "nu": "task_attention"}
    features = loop.diagram.GetSubsystemByName("robot_features")
    (upstream,) = [system.get_name() for (s, _), (system, j)
                   in loop.diagram.connection_map().items() if s is features]
    assert upstream == "plant"
    assert features.get_input_port(0).size() == 14  # the arm's state, not the plant's


def test_a_rollout_records_the_policys_own_observation_and_mixes_the_torque(layout):
    from drake_objattn.gps.policy_net import ROBOT_FEATURES
    from drake_objattn.tasks.sweep.dagger import dagger_rollout

    net = _net(0)
    pure = dagger_rollout(layout, net=net, attention_model=None, perception=None, beta=0.0)
    assert pure["obs"].shape == (100, ROBOT_FEATURES) and pure["labels"].shape == (100, 7)
    # beta 0: the applied torque is the network's on the recorded observation,
    # so the observation is exactly the policy's input
    acted = np.array([net.act_on_observation(o) for o in pure["obs"]])
    np.testing.assert_allclose(pure["applied"], acted, rtol=1e-5, atol=1e-5)
    teacher = dagger_rollout(layout, net=net, attention_model=None, perception=None, beta=1.0)
    np.testing.assert_allclose(teacher["applied"], teacher["labels"], atol=1e-4)
    assert teacher["success"]  # the teacher sweeps this layout in the policy's loop
    half = dagger_rollout(layout, net=net, attention_model=None, perception=None, beta=0.5)
    acted = np.array([net.act_on_observation(o) for o in half["obs"]])
    np.testing.assert_allclose(half["applied"], 0.5 * half["labels"] + 0.5 * acted,
                               rtol=1e-4, atol=1e-4)
    with pytest.raises(ValueError, match="beta=1.5"):
        dagger_rollout(layout, net=net, attention_model=None, perception=None, beta=1.5)


def test_dart_noise_perturbs_the_applied_torque_from_its_seed_and_not_the_labels(layout):
    from drake_objattn.tasks.sweep.dagger import DAGGER_NOISE_STREAM, dagger_rollout

    net = _net(0)
    noisy = dagger_rollout(layout, net=net, attention_model=None, perception=None, beta=1.0,
                           noise=0.01, noise_seed=(3, 0, 0))
    limits = np.array([30.0, 30.0, 30.0, 30.0, 30.0, 10.0, 10.0])
    drawn = np.random.default_rng([DAGGER_NOISE_STREAM, 3, 0, 0]).standard_normal((100, 7))
    np.testing.assert_allclose(noisy["applied"] - noisy["labels"], 0.01 * limits * drawn,
                               atol=1e-4)
    with pytest.raises(ValueError, match="noise=2"):
        dagger_rollout(layout, net=net, attention_model=None, perception=None, beta=1.0,
                       noise=2.0)


def test_train_dagger_resumes_exactly_and_its_file_has_no_truth_input(scenario, tmp_path):
    from drake_objattn.gps.policy_net import ROBOT_FEATURES, load_policy
    from drake_objattn.tasks.sweep.train_dagger import (
        DaggerConfig,
        dagger_state_path,
        train_dagger,
    )

    small = dict(conditions=1, first_train_steps=30, train_steps=10, hidden=(16, 16))
    straight = tmp_path / "straight.pt"
    train_dagger(scenario, out=straight, config=DaggerConfig(iterations=2, **small),
                 progress=False, log=lambda m: None)
    resumed = tmp_path / "resumed.pt"
    train_dagger(scenario, out=resumed, config=DaggerConfig(iterations=1, **small),
                 progress=False, log=lambda m: None)
    summary = train_dagger(scenario, out=resumed, config=DaggerConfig(iterations=2, **small),
                           progress=False, log=lambda m: None)
    assert [h["beta"] for h in summary["history"]] == [1.0, 0.5]
    a, b = load_policy(straight), load_policy(resumed)
    for key, value in a.state_dict().items():
        torch.testing.assert_close(value, b.state_dict()[key])
    # the file: the policy's inputs only (robot features; no nu for no vision)
    assert a.config.obs_dim == ROBOT_FEATURES and a.config.num_vectors == 0
    assert set(a.state_dict()) == {*(f"mlp.{i}.{w}" for i in (0, 2, 4) for w in ("weight", "bias")),
                                   "obs_mean", "obs_std", "act_scale"}
    assert a.extra["task"] == "sweep" and a.extra["gps"]["method"] == "dagger"
    assert len(a.extra["gps"]["conditions"]) == 2  # one layout per iteration
    with pytest.raises(ValueError, match="another run"):
        train_dagger(scenario, out=resumed, config=DaggerConfig(iterations=3, **{
            **small, "beta_decay": 0.3}), progress=False, log=lambda m: None)
    assert dagger_state_path(resumed).exists()
