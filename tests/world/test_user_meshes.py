"""A user's mesh file, as downloaded: any format trimesh reads, with or
without normals, becomes a rendered, colliding object on the table."""

import numpy as np
import pytest
import trimesh

from drake_objattn.diagram import MakeObjAttnDiagram
from drake_objattn.scenario import load_scenario
from drake_objattn.simulate import render_now
from drake_objattn.world.objects import inspect_user_mesh


def _bare_obj(path, mesh):
    """An OBJ with only v and f lines (no normals), like many downloads."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_OBJATTN_CACHE", str(tmp_path / "cache"))
    return tmp_path


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".glb"])
def test_any_format_loads_and_rests_on_its_lowest_point(cache, suffix):
    box = trimesh.creation.box((0.10, 0.06, 0.12))
    path = cache / f"box{suffix}"
    if suffix == ".obj":
        _bare_obj(path, box)
    else:
        box.export(str(path))
    mesh = inspect_user_mesh(path, 0.5)
    np.testing.assert_allclose(mesh.lowest_z, -0.03, atol=1e-6)  # half of 0.12 at scale 0.5
    np.testing.assert_allclose(mesh.half_extent_xy, 0.5 * np.hypot(0.05, 0.03), atol=1e-6)
    text = mesh.path.read_text()
    assert "\nvn " in text and mesh.path.suffix == ".obj"  # normals added for the renderer


def test_an_obj_without_normals_renders_in_the_scene(cache):
    path = _bare_obj(cache / "cylinder.obj", trimesh.creation.cylinder(0.04, 0.1, sections=24))
    text = (f"held: {{kind: none}}\nobjects:\n  - {{name: thing, kind: mesh, xy_yaw: [0.75, -0.1, 0],"
            f" mesh: {{path: {path}, rgba: [0.9, 0.2, 0.2, 1], mass: 0.2}}}}")
    station = MakeObjAttnDiagram(load_scenario(text=text))
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    pixels = label == int(station.world.objects["thing"].body.index())
    assert pixels.sum() > 200
    red = rgb[pixels].astype(float).mean(axis=0)
    assert red[0] > red[1] + 50 and red[0] > red[2] + 50  # its own colour, lit


@pytest.mark.parametrize("content, message", [(b"# no faces here\n", "has no faces"),
                                               (b"\x00\x01\x02 not a mesh", "has no faces|can read")])
def test_a_file_that_is_not_a_mesh_is_named(cache, content, message):
    path = cache / "bad.obj"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=f"bad\\.obj.*({message})"):
        inspect_user_mesh(path, 1.0)
