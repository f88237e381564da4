"""Replays open framed on the table: the camera pose is in the saved HTML."""

import numpy as np
import pytest
from pydrake.geometry import Meshcat

from drake_objattn.replay_view import camera_for, camera_pose_in_html, frame_on

from conftest import DIAGRAMS


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


def test_no_camera_pose_in_a_fresh_page(meshcat):
    meshcat.Delete()
    fresh = Meshcat()
    assert camera_pose_in_html(fresh.StaticHtml()) is None


def test_frame_on_writes_the_pose_into_static_html(meshcat):
    camera, target = frame_on(meshcat, [0.66, -0.21, 0.81])
    read = camera_pose_in_html(meshcat.StaticHtml())
    assert read is not None
    np.testing.assert_allclose(read[0], camera, atol=1e-9)
    np.testing.assert_allclose(read[1], [0.66, -0.21, 0.81], atol=1e-9)
    assert 0.8 < np.linalg.norm(camera - target) < 1.0  # close: the mug is not a few pixels
    assert camera[0] > target[0] and camera[1] < target[1] and camera[2] > target[2]
    np.testing.assert_allclose(camera_for([0, 0, 0], distance=2.0, elevation_deg=90),
                               [0, 0, 2.0], atol=1e-12)


def test_simulate_record_opens_on_the_target_mug(tmp_path):
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.scenario import load_scenario
    from drake_objattn.simulate import simulate_scenario

    scenario = load_scenario(filename=DIAGRAMS / "pour_distractor.yaml")
    html = tmp_path / "replay.html"
    simulate_scenario(scenario, duration=0.05, record_path=html, progress=False)
    camera, target = camera_pose_in_html(html.read_text())
    world = MakeObjAttnDiagram(scenario).world
    mug = world.objects["mug"].X_WO.translation()
    assert np.hypot(*(target[:2] - mug[:2])) < 0.03  # on the target mug, not the distractor
    assert 0.0 < target[2] - world.table_top_z < 0.1
    assert np.linalg.norm(camera - target) < 1.0


def test_show_attention_record_opens_on_the_attended_mug(tmp_path, meshcat):
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.overlays import show_attention
    from drake_objattn.scenario import load_scenario

    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    meshcat.Delete()
    show_attention(scenario, attention=DIAGRAMS.parent / "attention" / "pour_brown.pt",
                   out=tmp_path / "att.png", meshcat=meshcat)
    camera, target = camera_pose_in_html(meshcat.StaticHtml())
    mug = MakeObjAttnDiagram(scenario).world.objects["mug"].X_WO.translation()
    assert np.hypot(*(target[:2] - mug[:2])) < 0.06  # the attended box is the brown mug
    assert np.linalg.norm(camera - target) < 1.0


def test_a_sweep_evaluation_replay_opens_on_the_orange(tmp_path):
    """`evaluate` on a sweep scenario writes its replay (it used to stop:
    the replay looked for a pour target) framed on the orange."""
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.loaded_policy import loaded_policy
    from drake_objattn.tasks.rollout import replay_focus, rollout
    from drake_objattn.tasks.sweep.conditions import condition_poses, sweep_scenario

    scenario = load_scenario(filename=DIAGRAMS / "sweep.yaml")
    world_scenario = sweep_scenario(scenario, condition_poses(scenario, 1)[0])
    assert replay_focus(world_scenario) == "orange"
    meshcat = Meshcat()
    root = DIAGRAMS.parent
    loaded = loaded_policy(str(root / "policies" / "sweep.pt"),
                           str(root / "attention" / "sweep_orange_dustpan.pt"))
    out = rollout(world_scenario, policy=loaded.policy, attention_model=loaded.attention_model,
                  perception=loaded.perception, meshcat=meshcat, duration=0.1)
    assert "success" in out
    camera, target = camera_pose_in_html(meshcat.StaticHtml())
    orange = MakeObjAttnDiagram(world_scenario).world.objects["orange"].X_WO.translation()
    assert np.hypot(*(target[:2] - orange[:2])) < 0.03
    assert np.linalg.norm(camera - target) < 1.0
