"""The PR2 model against the facts table: joints, limits, FK, counterbalance."""

import numpy as np
import pytest
import yaml
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_objattn.scenario import Pr2Config
from drake_objattn.world.pr2 import TOOL_FRAME, add_pr2
from drake_objattn.world.pr2_facts import (
    DEFAULT_FACTS_FILE,
    FACTS_LOADER,
    RIGHT_ARM_JOINTS,
    load_pr2_facts,
)

RAW = yaml.safe_load(DEFAULT_FACTS_FILE.read_text())


def test_facts_loader_reads_the_table_the_pure_python_loader_reads():
    # libyaml's parser (where PyYAML has it) under the same safe constructors
    if yaml.__with_libyaml__:
        assert FACTS_LOADER is yaml.CSafeLoader
    assert yaml.load(DEFAULT_FACTS_FILE.read_text(), Loader=FACTS_LOADER) == RAW


def _rpy_matrix(rpy):
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _axis_angle(axis, q):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(q) * K + (1 - np.cos(q)) * K @ K


def _homogeneous(R, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def independent_fk(q: dict) -> np.ndarray:
    """Tool pose in torso_lift_link, straight from the raw YAML rows."""
    by_child = {row["child"]: (name, row) for name, row in RAW["joints"].items()}
    chain, link = [], TOOL_FRAME
    while link != "torso_lift_link":
        name, row = by_child[link]
        chain.append((name, row))
        link = row["parent"]
    T = np.eye(4)
    for name, row in reversed(chain):
        T = T @ _homogeneous(_rpy_matrix(row["origin_rpy"]), row["origin_xyz"])
        if row["type"] != "fixed":
            T = T @ _homogeneous(_axis_angle(row["axis"], q.get(name, 0.0)), np.zeros(3))
    return T


@pytest.fixture(scope="module")
def arm():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.005)
    model = add_pr2(plant, Pr2Config(torso_lift=0.1))
    plant.Finalize()
    return plant, model


def test_model_has_seven_actuated_right_arm_joints(arm):
    plant, model = arm
    assert plant.num_positions() == 7
    assert plant.num_actuators() == 7
    names = [plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices()]
    assert names == list(RIGHT_ARM_JOINTS)


def test_limits_and_efforts_match_facts(arm):
    plant, model = arm
    for i, name in enumerate(RIGHT_ARM_JOINTS):
        row = RAW["joints"][name]
        joint = plant.GetJointByName(name)
        actuator = plant.GetJointActuatorByName(name.replace("_joint", "_motor"))
        assert actuator.effort_limit() == row["effort_limit"]
        np.testing.assert_allclose(joint.default_damping(), row["damping"])
        if isinstance(row["position_limits"], dict):
            np.testing.assert_allclose(joint.position_lower_limits(), [row["position_limits"]["lower"]], atol=1e-12)
            np.testing.assert_allclose(joint.position_upper_limits(), [row["position_limits"]["upper"]], atol=1e-12)
        else:
            assert np.isinf(joint.position_lower_limits()[0])
        np.testing.assert_allclose(joint.velocity_upper_limits(), [row["velocity_limit"]])
        np.testing.assert_allclose(model.effort_limits[i], row["effort_limit"])


@pytest.mark.parametrize("q", [
    np.zeros(7),
    np.array([-0.5, 0.3, -1.2, -1.0, 0.7, -0.9, 2.0]),
    np.array([0.4, -0.4, 0.5, -2.0, -1.5, -0.2, -0.8]),
])
def test_tool_frame_fk_matches_independent_computation(arm, q):
    plant, model = arm
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    X = plant.CalcRelativeTransform(context, model.frame("torso_lift_link"), model.frame(TOOL_FRAME))
    T = independent_fk(dict(zip(RIGHT_ARM_JOINTS, q)))
    np.testing.assert_allclose(X.GetAsMatrix4(), T, atol=1e-6)


def test_tool_frame_at_zero_is_the_published_figure(arm):
    plant, model = arm
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.zeros(7))
    X = plant.CalcRelativeTransform(context, model.frame("torso_lift_link"), model.frame(TOOL_FRAME))
    np.testing.assert_allclose(X.translation(), RAW["derived"]["r_gripper_tool_frame_in_torso_lift_link_at_q0"]["xyz"], atol=1e-6)
    np.testing.assert_allclose(X.rotation().matrix(), np.eye(3), atol=1e-9)


def test_torso_height_is_configurable():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.005)
    model = add_pr2(plant, Pr2Config(torso_lift=0.25, base_xy_yaw=[0.0, 0.0, 0.0]))
    plant.Finalize()
    X = plant.CalcRelativeTransform(plant.CreateDefaultContext(), plant.world_frame(), model.frame("torso_lift_link"))
    np.testing.assert_allclose(X.translation(), [-0.05, 0.0, 0.790675 + 0.25], atol=1e-9)


def test_arm_mass_excludes_only_placeholders(arm):
    plant, model = arm
    context = plant.CreateDefaultContext()
    mass = sum(plant.get_body(i).get_mass(context) for i in plant.GetBodyIndices(model.arm_instance))
    # The facts' arm total, less the placeholders the model drops: three roll
    # links (0.1 kg each), the forearm camera (0.01 kg), the accelerometer (0.001 kg).
    total = RAW["derived"]["right_arm_mass_pan_link_to_finger_tips"]
    np.testing.assert_allclose(mass, total - 3 * 0.1 - 0.01 - 0.001, atol=1e-9)


def test_invalid_source_inertias_are_replaced():
    facts = load_pr2_facts()
    # pr2_common's sensor_mount_link has izz = 0.01 > ixx + iyy; drake_models' value is used.
    assert facts.links["sensor_mount_link"].inertia[:3] == (0.001, 0.001, 0.001)
    assert facts.links["double_stereo_link"].inertia[:3] == (0.001, 0.001, 0.001)


def test_gravity_would_exceed_shoulder_limit_without_counterbalance():
    """The reason for the counterbalance: gravity on the straight arm."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.005)
    add_pr2(plant, Pr2Config(counterbalance="none"))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.zeros(7))
    tau_g = plant.CalcGravityGeneralizedForces(context)
    assert abs(tau_g[1]) > 30.0  # ~49 N m on r_shoulder_lift_joint
    # The facts' 49.33 N m less the dropped placeholders' share (~1.2 N m).
    np.testing.assert_allclose(abs(tau_g[1]), 49.33, atol=1.5)


def test_missing_facts_file_is_one_line_naming_it(tmp_path, capsys):
    from drake_objattn.cli import main

    missing = tmp_path / "nope.yaml"
    with pytest.raises(FileNotFoundError) as error:
        load_pr2_facts(missing)
    assert str(error.value) == f"PR2 facts file not found: {missing.resolve()}"
    assert main(["robot-info", "--scenario_text", f"pr2: {{facts_file: {missing}}}", "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"objattn robot-info: error: PR2 facts file not found: {missing.resolve()}\n"
