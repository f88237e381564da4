"""The world diagram: ports, every scenario simulates, camera sees the mug,
the arm holds still, almonds stay in the bottle."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_objattn.diagram import MakeObjAttnDiagram
from drake_objattn.scenario import load_scenario
from drake_objattn.simulate import render_now
from drake_objattn.world.pr2 import TOOL_FRAME

from conftest import DIAGRAMS, require_foreign_meshes

EXPORTED_INPUTS = {"pr2.actuation"}
EXPORTED_OUTPUTS = {"camera.rgb_image", "camera.depth_image", "camera.label_image",
                    "camera.body_pose", "pr2.state", "plant.state", "plant.body_poses",
                    "query_object", "contact_results"}


def _simulator(scenario):
    station = MakeObjAttnDiagram(scenario)
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    station.diagram.GetInputPort("pr2.actuation").FixValue(context, np.zeros(7))
    simulator.Initialize()
    return station, simulator


@pytest.fixture(scope="module")
def pour():
    return load_scenario(filename=DIAGRAMS / "pour.yaml")


def test_exported_port_names(pour):
    diagram = MakeObjAttnDiagram(pour).diagram
    inputs = {diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())}
    outputs = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
    assert inputs == EXPORTED_INPUTS
    assert EXPORTED_OUTPUTS <= outputs
    assert diagram.GetInputPort("pr2.actuation").size() == 7
    assert diagram.GetOutputPort("pr2.state").size() == 14
    names = {s.get_name() for s in diagram.GetSystems()}
    assert {"plant", "scene_graph", "camera", "counterbalance"} <= names
    assert diagram.get_name() == "objattn_pour"


@pytest.mark.parametrize("path", sorted(DIAGRAMS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_scenario_builds_and_simulates(path):
    require_foreign_meshes(path)
    scenario = load_scenario(filename=path)
    station, simulator = _simulator(scenario)
    simulator.AdvanceTo(0.1)
    rgb = station.diagram.GetOutputPort("camera.rgb_image").Eval(simulator.get_context())
    assert rgb.data.shape == (240, 320, 4)
    state = station.diagram.GetOutputPort("plant.state").Eval(simulator.get_context())
    assert np.all(np.isfinite(state))


def test_same_seed_same_world_other_seed_other_world():
    a = MakeObjAttnDiagram(load_scenario(filename=DIAGRAMS / "pour_clutter.yaml"))
    b = MakeObjAttnDiagram(load_scenario(filename=DIAGRAMS / "pour_clutter.yaml"))
    poses = lambda s: {n: o.X_WO.translation().tolist() for n, o in s.world.objects.items()}  # noqa: E731
    assert poses(a) == poses(b)
    other = load_scenario(filename=DIAGRAMS / "pour_clutter.yaml")
    other.random_seed += 1
    assert poses(MakeObjAttnDiagram(other)) != poses(a)


def test_region_objects_do_not_overlap():
    station = MakeObjAttnDiagram(load_scenario(filename=DIAGRAMS / "pour_clutter.yaml"))
    objects = list(station.world.objects.values())
    assert len(objects) >= 6
    for i, a in enumerate(objects):
        for b in objects[i + 1:]:
            centre = lambda o: np.array(o.footprint_in_world(  # noqa: E731
                *o.X_WO.translation()[:2], o.X_WO.rotation().ToRollPitchYaw().yaw_angle()))
            gap = np.linalg.norm(centre(a) - centre(b))
            assert gap >= a.radius + b.radius, (a.name, b.name)


def test_head_camera_sees_the_mug(pour):
    station = MakeObjAttnDiagram(pour)
    context = station.diagram.CreateDefaultContext()
    rgb, label = render_now(station, context)
    mug = station.world.objects["mug"]
    pixels = int((label == int(mug.body.index())).sum())
    assert pixels >= 200, f"mug covers only {pixels} px of the label image"
    assert rgb.std() > 10  # a real picture, not a flat colour


def _tool_drift_mm(scenario, seconds=2.0):
    station, simulator = _simulator(scenario)
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    tool = station.world.pr2.frame(TOOL_FRAME)
    p0 = plant.CalcRelativeTransform(plant_context, plant.world_frame(), tool).translation()
    simulator.AdvanceTo(seconds)
    p1 = plant.CalcRelativeTransform(plant_context, plant.world_frame(), tool).translation()
    return 1000 * np.linalg.norm(p1 - p0), station, simulator


@pytest.mark.parametrize("mode", ["gravity_off", "compensation"])
def test_arm_holds_still_under_zero_torque_with_bottle_and_almonds(pour, mode):
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    scenario.pr2.counterbalance = mode
    assert scenario.held.kind == "bottle" and scenario.held.num_almonds > 0
    drift, _, _ = _tool_drift_mm(scenario)
    assert drift < 5.0, f"tool frame drifted {drift:.2f} mm in 2 s ({mode})"


def test_without_counterbalance_the_arm_falls():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    scenario.pr2.counterbalance = "none"
    drift, _, _ = _tool_drift_mm(scenario, seconds=0.5)
    assert drift > 50.0


def test_almonds_stay_inside_the_upright_bottle(pour):
    station, simulator = _simulator(pour)
    simulator.AdvanceTo(1.0)
    plant = station.plant
    context = plant.GetMyContextFromRoot(simulator.get_context())
    X_WB = plant.EvalBodyPoseInWorld(context, station.world.held_body)
    mouth_z = station.world.mouth_frame.GetFixedPoseInBodyFrame().translation()[2]
    assert len(station.world.almonds) == pour.held.num_almonds
    for almond in station.world.almonds:
        p_BA = X_WB.inverse() @ plant.EvalBodyPoseInWorld(context, almond).translation()
        assert np.hypot(p_BA[0], p_BA[1]) < 0.035, p_BA
        assert 0.0 < p_BA[2] < mouth_z, p_BA
