"""Scenario YAML loading: the shipped files load to exactly what they say
(and the defaults elsewhere); bad input names the key and the problem."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from drake_objattn.scenario import (
    CameraConfig,
    ObjectPlacement,
    PlacementRegion,
    Pr2Config,
    Scenario,
    ScenarioError,
    load_scenario,
    sample_xy_yaw,
)

from conftest import require_foreign_meshes

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
SCENARIO_FILES = sorted(DIAGRAMS.glob("*.yaml"))


def test_the_four_scenarios_ship():
    names = {p.name for p in SCENARIO_FILES}
    assert {"pour.yaml", "pour_distractor.yaml", "pour_clutter.yaml", "sweep.yaml"} <= names


def assert_matches_yaml(loaded, raw, key="") -> int:
    """Every value the YAML gives is the loaded one (recursing into
    mappings and lists); returns how many leaves were compared."""
    if isinstance(raw, dict):
        assert dataclasses.is_dataclass(loaded), key
        return sum(assert_matches_yaml(getattr(loaded, k), v, f"{key}.{k}")
                   for k, v in raw.items())
    if isinstance(raw, list) and raw and isinstance(raw[0], dict):
        assert len(loaded) == len(raw), key
        return sum(assert_matches_yaml(a, b, f"{key}[{i}]")
                   for i, (a, b) in enumerate(zip(loaded, raw)))
    assert loaded == raw, (key, loaded, raw)
    assert type(loaded) is type(raw) or isinstance(raw, int), (key, loaded, raw)
    return 1


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.name)
def test_shipped_scenarios_load_what_the_yaml_says(path):
    require_foreign_meshes(path)
    raw = yaml.safe_load(path.read_text())
    scenario = load_scenario(filename=path)
    assert assert_matches_yaml(scenario, raw) >= 8
    assert scenario.source_dir == str(DIAGRAMS.resolve())
    # What the file leaves out is the dataclass default.
    assert "camera" not in raw and scenario.camera == CameraConfig()
    assert scenario.camera.width == 320 and scenario.camera.height == 240
    # The PR2 keys a file sets are compared above (sweep.yaml raises the
    # spine); every other one is the default.
    given = raw.get("pr2", {})
    assert set(given) <= {"torso_lift"}, (path.name, given)
    assert all(getattr(scenario.pr2, f.name) == getattr(Pr2Config(), f.name)
               for f in dataclasses.fields(Pr2Config) if f.name not in given)
    assert [o.name for o in scenario.objects] == [o["name"] for o in raw["objects"]]


def test_pour_yaml_values():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    assert scenario.random_seed == 0 and scenario.task == "pour"
    assert scenario.simulation_duration == 2.0
    assert scenario.plant_time_step == Scenario().plant_time_step
    assert scenario.held.kind == "bottle" and scenario.held.num_almonds == 8
    (mug,) = scenario.objects
    assert (mug.name, mug.kind, mug.variant, mug.role) == ("mug", "mug", "brown", "target")
    assert mug.region.low == [0.58, -0.30, 50] and mug.region.high == [0.75, -0.08, 130]


def test_text_and_named_scenarios():
    text = "a: {random_seed: 7, task: sweep}\nb: {random_seed: 8}\n"
    assert load_scenario(text=text, name="a").random_seed == 7
    assert load_scenario(text=text, name="a").task == "sweep"
    assert load_scenario(text=text, name="b").random_seed == 8
    with pytest.raises(ScenarioError, match=r"no scenario named 'c'"):
        load_scenario(text=text, name="c")
    with pytest.raises(ScenarioError, match="exactly one of filename= or text="):
        load_scenario()
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(text="objects: [unclosed")


@pytest.mark.parametrize("text, key", [
    ("camera: {widht: 100}", r"camera\.widht: unknown key \(known: .*width"),
    ("rnadom_seed: 1", r"rnadom_seed: unknown key"),
    ("objects: [{name: m, kind: mug, regoin: {}}]", r"objects\[0\]\.regoin: unknown key"),
    ("objects: [{name: m, kind: mug, region: {low: [0, 0, 0], hgih: [1, 1, 1]}}]",
     r"objects\[0\]\.region\.hgih: unknown key"),
    ("source_dir: /tmp", r"source_dir: unknown key"),
    ("pr2: {torso_lift: high}", r"pr2\.torso_lift: expected a number, got 'high'"),
    ("held: {num_almonds: 2.5}", r"held\.num_almonds: expected an integer, got 2\.5"),
    ("camera: {width: true}", r"camera\.width: expected an integer, got True"),
    ("objects: {name: m}", r"objects: expected a list"),
    ("objects: [{name: m, kind: mug, xy_yaw: [0.6, -0.2]}]", r"objects\[0\]\.xy_yaw: needs"),
    ("objects: [{name: m, kind: mug, scale: 100}]", r"objects\[0\]\.scale: 100"),
    ("objects: [{name: m, kind: mug, region: {low: [1, 0, 0], high: [0, 1, 1]}}]",
     r"objects\[0\]\.region: low .* exceeds high"),
    ("pr2: {counterbalance: springs}", r"pr2\.counterbalance: 'springs' is not"),
    ("pr2: {right_arm_q0: [0, 0]}", r"pr2\.right_arm_q0: needs 7 angles, got 2"),
    ("held: {kind: cup}", r"held\.kind: 'cup' is not bottle\|sweeper\|none"),
    ("held: {num_almonds: -1}", r"held\.num_almonds: -1 must be >= 0"),
    ("plant_time_step: 0", r"plant_time_step: 0"),
    ("table: {texture: plaid}", r"table\.texture: 'plaid'"),
])
def test_bad_values_name_their_key(text, key):
    with pytest.raises(ScenarioError, match=r"<scenario text>: " + key):
        load_scenario(text=text)


def test_unknown_key_is_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("random_seed: 1\ncamera: {widht: 100}\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml.*widht"):
        load_scenario(filename=bad)


def test_wrong_type_is_named(tmp_path):
    bad = tmp_path / "bad_type.yaml"
    bad.write_text("random_seed: not_a_number\n")
    with pytest.raises(ScenarioError, match=r"bad_type\.yaml.*random_seed"):
        load_scenario(filename=bad)


def test_missing_mesh_file_is_named(tmp_path):
    bad = tmp_path / "mesh.yaml"
    bad.write_text(
        "objects:\n"
        "  - {name: thing, kind: mesh, mesh: {path: no_such_mesh.obj}}\n"
    )
    with pytest.raises(ScenarioError, match=r"mesh\.yaml.*objects\[0\]\.mesh\.path.*no_such_mesh\.obj"):
        load_scenario(filename=bad)


def test_unknown_kind_and_duplicate_names_are_named():
    with pytest.raises(ScenarioError, match=r"objects\[0\]\.kind.*'teapot'"):
        load_scenario(text="objects: [{name: a, kind: teapot}]")
    with pytest.raises(ScenarioError, match=r"objects\[1\]\.name.*'a' is used twice"):
        load_scenario(text="objects: [{name: a, kind: mug, variant: brown}, {name: a, kind: mug, variant: pink}]")


def test_out_of_range_values_are_named():
    with pytest.raises(ScenarioError, match=r"pr2\.torso_lift"):
        load_scenario(text="pr2: {torso_lift: 0.5}")
    with pytest.raises(ScenarioError, match=r"clutter"):
        load_scenario(text="clutter: {count_min: 3, count_max: 1}")


def test_missing_scenario_file_is_named(tmp_path):
    with pytest.raises(ScenarioError, match="nowhere.yaml"):
        load_scenario(filename=tmp_path / "nowhere.yaml")


def test_region_sampling_is_seeded_and_inside():
    placement = ObjectPlacement(name="m", region=PlacementRegion(low=[0.8, -0.2, -10], high=[0.9, 0.0, 10]))
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    a = [sample_xy_yaw(placement, rng_a) for _ in range(3)]
    b = [sample_xy_yaw(placement, rng_b) for _ in range(3)]
    assert a == b
    assert len(set(a)) == 3  # successive draws of one generator differ
    for x, y, yaw in a:
        assert 0.8 <= x <= 0.9 and -0.2 <= y <= 0.0 and abs(yaw) <= np.deg2rad(10)
    assert sample_xy_yaw(placement, np.random.default_rng(6)) != a[0]
    fixed = ObjectPlacement(name="f", xy_yaw=[0.7, -0.1, 90.0])
    np.testing.assert_allclose(sample_xy_yaw(fixed, np.random.default_rng(0)),
                               [0.7, -0.1, np.pi / 2])
