"""Scenario YAML loading: the shipped files load; bad input names the problem."""

from pathlib import Path

import numpy as np
import pytest

from drake_objattn.scenario import (
    ObjectPlacement,
    PlacementRegion,
    ScenarioError,
    load_scenario,
    sample_xy_yaw,
)

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
SCENARIO_FILES = sorted(DIAGRAMS.glob("*.yaml"))


def test_the_four_scenarios_ship():
    names = {p.name for p in SCENARIO_FILES}
    assert {"pour.yaml", "pour_distractor.yaml", "pour_clutter.yaml", "sweep.yaml"} <= names


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.name)
def test_shipped_scenarios_load(path):
    scenario = load_scenario(filename=path)
    assert scenario.camera.width == 320 and scenario.camera.height == 240
    assert scenario.objects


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
    a = [sample_xy_yaw(placement, np.random.default_rng(5)) for _ in range(3)]
    b = [sample_xy_yaw(placement, np.random.default_rng(5)) for _ in range(3)]
    assert a == b
    x, y, yaw = a[0]
    assert 0.8 <= x <= 0.9 and -0.2 <= y <= 0.0 and abs(yaw) <= np.deg2rad(10)
