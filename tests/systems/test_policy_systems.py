"""PolicyMlp and RobotFeatures: contracts, and values checked against
independent answers (a numpy forward pass of the MLP; the PR2's link lengths
for the tool position; finite differences for the tool velocity)."""

import dataclasses

import numpy as np
import pytest
import torch
from pydrake.systems.analysis import Simulator

from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet, load_policy, save_policy
from drake_objattn.scenario import load_scenario
from drake_objattn.systems.policy_mlp import PolicyMlp
from drake_objattn.systems.robot_features import RobotFeatures
from drake_objattn.world.counterbalance import make_counterbalance_plant

from conftest import DIAGRAMS


def _policy(m=1, seed=0):
    policy = PolicyNet(PolicyConfig(num_vectors=m), generator=torch.Generator().manual_seed(seed))
    dim = policy.config.obs_dim
    policy.set_normalization(np.linspace(-0.5, 0.5, dim), np.linspace(0.5, 2.0, dim),
                             np.linspace(1.0, 7.0, 7))
    return policy


def numpy_mlp(policy, obs):
    """The policy's torques from its weights, in float64 numpy: normalise,
    4 x (Linear, ReLU), Linear, scale."""
    state = {k: v.double().numpy() for k, v in policy.state_dict().items()}
    h = (np.asarray(obs, float) - state["obs_mean"]) / state["obs_std"]
    linears = sorted({k.rsplit(".", 1)[0] for k in state if k.startswith("mlp.")},
                     key=lambda k: int(k.split(".")[1]))
    assert len(linears) == 5
    for j, name in enumerate(linears):
        h = state[name + ".weight"] @ h + state[name + ".bias"]
        if j < len(linears) - 1:
            h = np.maximum(h, 0.0)
    return h * state["act_scale"]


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
    # o = (features, nu's box): the probability nu[4] is not an input.
    expected = numpy_mlp(policy, np.concatenate([features, nu[:4]]))
    assert np.abs(expected).max() > 0.1
    np.testing.assert_allclose(out.Eval(context), expected, rtol=1e-5, atol=1e-6)
    system.get_robot_features_input_port().FixValue(context, features * 0.5)
    system.get_nu_input_port().FixValue(context, np.array([0.2, 0.3, 0.4, 0.5, 0.1]))
    simulator.AdvanceTo(0.03)  # no tick between 0.004 and 0.054: value held
    np.testing.assert_allclose(out.Eval(context), expected, rtol=1e-5, atol=1e-6)
    simulator.AdvanceTo(0.06)  # the 0.054 tick: new features, same box, other probability
    later = numpy_mlp(policy, np.concatenate([features * 0.5, nu[:4]]))
    np.testing.assert_allclose(out.Eval(context), later, rtol=1e-5, atol=1e-6)
    assert np.abs(later - expected).max() > 1e-3
    system.get_nu_input_port().FixValue(context, np.array([0.6, 0.3, 0.8, 0.5, 0.1]))
    simulator.AdvanceTo(0.11)  # the box moved: the torque follows
    moved = numpy_mlp(policy, np.concatenate([features * 0.5, [0.6, 0.3, 0.8, 0.5]]))
    np.testing.assert_allclose(out.Eval(context), moved, rtol=1e-5, atol=1e-6)
    assert np.abs(moved - later).max() > 1e-3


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


# PR2 facts (models/pr2/pr2_facts.yaml): the right shoulder-pan axis is at
# (-0.05, -0.188) in base_footprint, the torso_lift_link at z = 0.790675 +
# torso_lift (-0.05 + 0.739675 + base_link 0.051 above the footprint); from
# the pan axis, the straight arm reaches 0.1 (pan to lift) + 0.4 (upper arm)
# + 0.321 (forearm) + 0.18 (wrist to tool) = 1.001 m along +x.
PAN_AXIS_XY = np.array([-0.05, -0.188])
TORSO_Z_AT_ZERO_LIFT = 0.790675
PAN_TO_LIFT, LIFT_TO_TOOL = 0.1, 0.901


def _features_system(pr2_config=None):
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    if pr2_config is not None:
        scenario = dataclasses.replace(scenario, pr2=pr2_config)
    arm_model, pr2 = make_counterbalance_plant(scenario, payload=False)
    system = RobotFeatures(arm_model=arm_model, pr2=pr2)
    context = system.CreateDefaultContext()

    def features(q, v=None):
        x = np.concatenate([q, np.zeros(7) if v is None else v])
        system.get_arm_state_input_port().FixValue(context, x)
        return system.get_robot_features_output_port().Eval(context).copy()

    return scenario, features


def test_tool_position_from_the_pr2_link_lengths():
    scenario, features = _features_system()
    base_z = TORSO_Z_AT_ZERO_LIFT + scenario.pr2.torso_lift  # base at the origin, yaw 0
    np.testing.assert_allclose(features(np.zeros(7))[14:17],
                               [PAN_AXIS_XY[0] + PAN_TO_LIFT + LIFT_TO_TOOL, PAN_AXIS_XY[1],
                                base_z], atol=1e-9)
    for pan in (-1.2, 0.5):  # shoulder pan: the straight arm swings about the pan axis
        q = np.zeros(7)
        q[0] = pan
        reach = PAN_TO_LIFT + LIFT_TO_TOOL
        np.testing.assert_allclose(features(q)[14:17], [
            PAN_AXIS_XY[0] + reach * np.cos(pan), PAN_AXIS_XY[1] + reach * np.sin(pan), base_z],
            atol=1e-9)
    for lift in (-0.4, 0.9):  # shoulder lift, positive = arm down
        q = np.zeros(7)
        q[1] = lift
        np.testing.assert_allclose(features(q)[14:17], [
            PAN_AXIS_XY[0] + PAN_TO_LIFT + LIFT_TO_TOOL * np.cos(lift), PAN_AXIS_XY[1],
            base_z - LIFT_TO_TOOL * np.sin(lift)], atol=1e-9)
    # Rolls of the straight arm about its own axis leave the tool where it is.
    np.testing.assert_allclose(features(np.array([0, 0, 0.7, 0, -1.1, 0, 2.0]))[14:17],
                               features(np.zeros(7))[14:17], atol=1e-9)


def test_tool_position_follows_the_base_pose_and_torso():
    scenario, _ = _features_system()
    x, y, yaw = 0.3, -0.2, 90.0
    config = dataclasses.replace(scenario.pr2, base_xy_yaw=[x, y, yaw], torso_lift=0.3)
    _, features = _features_system(config)
    # yaw 90 deg: base +x is world +y, base +y is world -x.
    local = np.array([PAN_AXIS_XY[0] + PAN_TO_LIFT + LIFT_TO_TOOL, PAN_AXIS_XY[1]])
    np.testing.assert_allclose(features(np.zeros(7))[14:17],
                               [x - local[1], y + local[0], TORSO_Z_AT_ZERO_LIFT + 0.3], atol=1e-9)


def test_robot_features_pass_the_state_and_differentiate_the_tool_position():
    scenario, features = _features_system()
    q0 = np.asarray(scenario.pr2.right_arm_q0)
    v = np.array([0.3, -0.2, 0.5, 0.4, -0.6, 0.25, 0.8])
    out = features(q0, v)
    np.testing.assert_array_equal(out[:7], q0)
    np.testing.assert_array_equal(out[7:14], v)
    np.testing.assert_allclose(out[14:17], features(q0)[14:17], atol=1e-15)  # v does not move p
    h = 1e-6
    numeric = (features(q0 + h * v)[14:17] - features(q0 - h * v)[14:17]) / (2 * h)
    np.testing.assert_allclose(out[17:], numeric, atol=1e-7)
    assert np.linalg.norm(out[17:]) > 0.1
    np.testing.assert_allclose(features(q0, 2 * v)[17:], 2 * out[17:], atol=1e-12)  # linear in v


def test_raw_pixel_policy_config_obs_width_and_ports():
    """The raw-pixel baseline's head: 2 x 40 ReLU on (robot 20, feature points 64)."""
    from drake_objattn.gps.policy_net import observation

    config = PolicyConfig(num_vectors=0, hidden=(40, 40), feature_dim=64)
    assert config.obs_dim == 84 and config.raw_pixels
    assert not PolicyConfig(num_vectors=1).raw_pixels
    net = PolicyNet(config, generator=torch.Generator().manual_seed(0))
    linears = [m for m in net.mlp if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(84, 40), (40, 40), (40, 7)]
    points = np.linspace(-1, 1, 64)
    obs = observation(np.arange(20.0), np.zeros((0, 4)), config, points)
    np.testing.assert_array_equal(obs[20:], points)
    with pytest.raises(ValueError, match="64 feature-point numbers, got 63"):
        observation(np.arange(20.0), np.zeros((0, 4)), config, points[:-1])
    with pytest.raises(ValueError, match="bad PolicyConfig"):
        PolicyConfig(num_vectors=1, feature_dim=64)  # nu or feature points, not both
    mlp = PolicyMlp(policy=net)
    assert mlp.get_feature_points_input_port().size() == 64
    assert mlp.get_nu_input_port().size() == 0
    context = mlp.CreateDefaultContext()
    mlp.get_robot_features_input_port().FixValue(context, np.arange(20.0))
    mlp.get_feature_points_input_port().FixValue(context, points)
    simulator = Simulator(mlp, context)
    simulator.AdvanceTo(0.01)
    np.testing.assert_allclose(mlp.get_torque_command_output_port().Eval(context),
                               net.act(np.arange(20.0), np.zeros((0, 4)), points), rtol=1e-6)


def test_shipped_raw_pixel_policy_file():
    """policies/pour_rawpixels.pt: the 2x40 head on 64 feature points, carrying
    its frozen conv layers (the same weights as the shipped pretrained file)."""
    from conftest import ROOT

    from drake_objattn.perception.raw_pixels import load_rawpixels
    from drake_objattn.tasks.loaded_policy import raw_pixel_perception

    path = ROOT / "policies" / "pour_rawpixels.pt"
    policy = load_policy(path)
    assert policy.config == PolicyConfig(num_vectors=0, hidden=(40, 40), feature_dim=64)
    carried = raw_pixel_perception(policy, path).net.state_dict()
    shipped = load_rawpixels(ROOT / "models" / "perception" / "rawpixels_brown.pt").state_dict()
    for key, value in shipped.items():
        torch.testing.assert_close(carried[key], value)
    assert policy.extra["gps"]["iterations"] == 20
    # trained on the same 16 mug positions as ours (the paper's comparison: same conditions)
    ours = load_policy(ROOT / "policies" / "pour.pt").extra["gps"]["conditions"]
    assert len(policy.extra["gps"]["conditions"]) == len(ours) == 16
    assert [c["mug_xy_yaw"] for c in policy.extra["gps"]["conditions"]] == [
        c["mug_xy_yaw"] for c in ours]
