"""Meshes nobody here made (robosuite's textured products, fetched by
scripts/fetch_foreign_objects.sh into the cache): the scene of
diagrams/pour_foreign_clutter.yaml builds, renders them with their textures,
and they rest on the table."""

import pytest

from drake_objattn.cache_paths import foreign_dir
from drake_objattn.scenario import load_scenario

from conftest import DIAGRAMS, require_foreign_meshes
from settling import settle

FOREIGN = ("bottle", "bread", "can", "cereal", "lemon", "milk")


@pytest.fixture(scope="module")
def foreign():
    require_foreign_meshes()
    return foreign_dir()


def test_the_fetched_meshes_are_metres_z_up_with_their_licence(foreign):
    import trimesh

    assert "MIT" in (foreign / "LICENSE-robosuite").read_text()
    heights = {}
    for name in FOREIGN:
        mesh = trimesh.load(str(foreign / name / f"{name}.obj"), force="mesh", process=False)
        lo, hi = mesh.bounds
        heights[name] = hi[2] - lo[2]
        assert 0.03 < max(hi - lo) < 0.2, (name, hi - lo)  # metres: table-top products
    # z up: the tall products are tallest along z.
    assert heights["cereal"] > 0.14 and heights["milk"] > 0.15 and heights["bottle"] > 0.15


def test_the_foreign_clutter_scene_builds_renders_and_rests(foreign):
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.simulate import render_now

    scenario = load_scenario(filename=DIAGRAMS / "pour_foreign_clutter.yaml")
    station = MakeObjAttnDiagram(scenario)
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    seen = {}
    for name in FOREIGN:
        pixels = rgb[label == int(station.world.objects[name].body.index())].astype(float)
        seen[name] = len(pixels)
        if len(pixels) > 150 and name in ("can", "cereal"):  # textured: not one flat colour
            assert pixels.std(axis=0).max() > 12, (name, pixels.std(axis=0))
    assert sum(n > 50 for n in seen.values()) >= 4, seen  # most are in the head camera's view

    rest, _ = settle(scenario, 0.5)
    for name in FOREIGN:
        lowest, shift, _ = rest[name]
        assert abs(lowest) < 0.003, (name, lowest)
        assert shift < 0.005, (name, shift)
