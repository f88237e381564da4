"""PolicyMlp and RobotFeatures: contracts and values."""

import numpy as np
import pytest
import torch
from pydrake.systems.analysis import Simulator

from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet, load_policy, save_policy
from drake_objattn.scenario import load_scenario
from drake_objattn.systems.policy_mlp import PolicyMlp
from drake_objattn.systems.robot_features import RobotFeatures
from drake_objattn.world.counterbalance import make_counterbalance_plant
from drake_objattn.world.pr2 import TOOL_FRAME

from conftest import DIAGRAMS


def _policy(m=1, seed=0):
    return PolicyNet(PolicyConfig(num_vectors=m), generator=torch.Generator().manual_seed(seed))


def test_policy_mlp_contract_and_sample_and_hold():
    policy = _policy()
    system = PolicyMlp(policy=policy)
    assert [system.get_input_port(i).get_name() for i in range(2)] == ["robot_features", "nu"]
    assert system.get_nu_input_port().size() == 5
    assert system.get_torque_command_output_port().size() == 7
    assert not system.HasAnyDirectFeedthrough()
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    features = np.linspace(-1, 1, 20)
    nu = np.array([0.2, 0.3, 0.4, 0.5, 0.9])
    system.get_robot_features_input_port().FixValue(context, features)
    system.get_nu_input_port().FixValue(context, nu)
    out = system.get_torque_command_output_port()
    np.testing.assert_array_equal(out.Eval(context), np.zeros(7))  # before the first tick
    simulator.AdvanceTo(0.01)
    expected = policy.act(features, nu[:4])
    np.testing.assert_allclose(out.Eval(context), expected, rtol=1e-6)
    system.get_robot_features_input_port().FixValue(context, features * 0.5)
    simulator.AdvanceTo(0.03)  # no tick between 0.004 and 0.054: value held
    np.testing.assert_allclose(out.Eval(context), expected, rtol=1e-6)
    simulator.AdvanceTo(0.06)
    np.testing.assert_allclose(out.Eval(context), policy.act(features * 0.5, nu[:4]), rtol=1e-6)


def test_no_vision_policy_has_an_empty_nu_port():
    system = PolicyMlp(policy=_policy(m=0))
    assert system.get_nu_input_port().size() == 0


def test_policy_round_trip_and_errors(tmp_path):
    policy = _policy(m=2, seed=3)
    policy.set_normalization(np.arange(28) * 0.1, np.ones(28) * 2, np.full(7, 5.0))
    path = save_policy(policy, tmp_path / "p.pt", extra={"note": "test"})
    loaded = load_policy(path)
    obs = torch.linspace(-1, 1, 28)[None]
    torch.testing.assert_close(loaded(obs), policy(obs), rtol=0, atol=0)
    assert loaded.extra == {"note": "test"}
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        load_policy(tmp_path / "nope.pt")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(ValueError, match="junk.pt"):
        load_policy(tmp_path / "junk.pt")
    with pytest.raises(ValueError, match="2 boxes"):
        policy.act(np.zeros(20), np.zeros(4))


def test_robot_features_match_the_arm_kinematics():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    arm_model, pr2 = make_counterbalance_plant(scenario, payload=False)
    system = RobotFeatures(arm_model=arm_model, pr2=pr2)
    context = system.CreateDefaultContext()
    x = np.concatenate([scenario.pr2.right_arm_q0, np.full(7, 0.1)])
    system.get_arm_state_input_port().FixValue(context, x)
    features = system.get_robot_features_output_port().Eval(context)
    plant_context = arm_model.CreateDefaultContext()
    arm_model.SetPositionsAndVelocities(plant_context, x)
    tool = pr2.frame(TOOL_FRAME)
    np.testing.assert_allclose(features[:14], x)
    np.testing.assert_allclose(features[14:17], arm_model.CalcRelativeTransform(
        plant_context, arm_model.world_frame(), tool).translation(), atol=1e-12)
    np.testing.assert_allclose(features[17:], tool.CalcSpatialVelocityInWorld(
        plant_context).translational(), atol=1e-12)
    assert np.linalg.norm(features[17:]) > 0.01
