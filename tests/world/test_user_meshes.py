"""A user's mesh file, as downloaded: any format trimesh reads, with or
without normals, becomes a rendered, colliding object on the table."""

import numpy as np
import pytest
import trimesh

from drake_objattn.diagram import MakeObjAttnDiagram
from drake_objattn.scenario import load_scenario
from drake_objattn.simulate import render_now
from drake_objattn.world.convex_decomposition import DecompositionOptions
from drake_objattn.world.objects import inspect_user_mesh

from settling import settle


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


def _textured_box_obj(folder):
    """An OBJ + MTL + PNG: a box whose texture is red on the left half of
    the image and blue on the right, each face mapped onto the whole image."""
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    image = np.zeros((64, 64, 3), dtype=np.uint8)
    image[:, :32] = (220, 30, 30)
    image[:, 32:] = (30, 30, 220)
    Image.fromarray(image).save(folder / "stripes.png")
    (folder / "box.mtl").write_text("newmtl painted\nKd 1 1 1\nmap_Kd stripes.png\n")
    box = trimesh.creation.box((0.12, 0.12, 0.12))
    lines = ["mtllib box.mtl", "usemtl painted"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.vertices]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    for i, (a, b, c) in enumerate(box.faces):  # each face's triangle spans the image
        uv = (1, 2, 3) if i % 2 == 0 else (1, 3, 4)
        lines.append(f"f {a + 1}/{uv[0]} {b + 1}/{uv[1]} {c + 1}/{uv[2]}")
    (folder / "box.obj").write_text("\n".join(lines) + "\n")
    return folder / "box.obj"


def test_a_textured_obj_renders_with_its_texture(cache):
    """OBJ + MTL + PNG through the scene's camera: both colours of the image
    show on the object (a lost texture would render one flat colour)."""
    path = _textured_box_obj(cache / "textured")
    mesh = inspect_user_mesh(path, 0.5)
    assert mesh.has_material and "map_Kd" in next(mesh.path.parent.glob("*.mtl")).read_text()
    text = (f"held: {{kind: none}}\nobjects:\n  - {{name: thing, kind: mesh, role: clutter, "
            f"xy_yaw: [0.75, -0.1, 30], mesh: {{path: {path}, rgba: [0, 1, 0, 1]}}}}")
    station = MakeObjAttnDiagram(load_scenario(text=text))
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    pixels = rgb[label == int(station.world.objects["thing"].body.index())].astype(int)
    assert len(pixels) > 200
    reddish = (pixels[:, 0] > pixels[:, 2] + 60).mean()
    bluish = (pixels[:, 2] > pixels[:, 0] + 60).mean()
    assert reddish > 0.1 and bluish > 0.1, (reddish, bluish)
    assert (pixels[:, 1] > pixels[:, 0] + 60).mean() < 0.01  # the rgba (green) is not used


def test_a_texture_that_did_not_load_is_named(cache):
    path = _textured_box_obj(cache / "lost")
    (cache / "lost" / "stripes.png").unlink()
    with pytest.raises(ValueError, match=r"box\.obj: the texture 'stripes\.png' named in .*box\.mtl "
                                         r"did not load"):
        inspect_user_mesh(path, 1.0)


def _settle(scenario_text, duration=0.5):
    """settle() of the scenario written as `scenario_text`."""
    return settle(load_scenario(text=scenario_text), duration)


def test_a_concave_mesh_collides_as_convex_parts_and_rests_on_the_table():
    """A mug exported as OBJ: CoACD pieces, inertia of their volume, and
    after 0.5 s on the table it has neither sunk nor jumped: lowest point
    within 2 mm of the table top, still in place. (The session's cache: the
    same decomposition serves tests/world/test_container.py.)"""
    from drake_objattn.world import shapes
    from drake_objattn.world.objects import write_object_mesh

    path = write_object_mesh(shapes.make_mug("brown"))
    mesh = inspect_user_mesh(path, 1.0, container=True)
    assert mesh.collision_method == "coacd" and 8 <= len(mesh.collision) <= 24
    assert mesh.cavity is not None and mesh.cavity.rim_z == pytest.approx(0.095)
    text = (f"held: {{kind: none}}\nobjects:\n  - {{name: mug, kind: mesh, role: target, "
            f"xy_yaw: [0.75, -0.1, 40], mesh: {{path: {path}, container: true, mass: 0.32}}}}")
    rest, world = _settle(text)
    lowest, shift, speed = rest["mug"]
    assert -0.002 < lowest < 0.002, lowest
    assert shift < 0.002 and speed < 0.02, (shift, speed)
    body = world.objects["mug"].body
    np.testing.assert_allclose(body.default_mass(), 0.32)
    # Inertia of the pieces' volume: the centre of mass on the axis, pulled a
    # little toward the handle (+x), low (the heavy base), not at half height.
    com = body.default_com()
    assert 0.0 < com[0] < 0.006 and abs(com[1]) < 0.001 and 0.03 < com[2] < 0.045, com


def test_decompositions_are_cached_by_content_scale_and_options(cache, caplog):
    """Computed once (logged once, with the folder), then read back; a new
    scale or option is a new entry. A nearly convex solid is its hull."""
    import logging

    path = cache / "box.stl"
    trimesh.creation.box((0.1, 0.06, 0.12)).export(str(path))
    with caplog.at_level(logging.WARNING):
        first = inspect_user_mesh(path, 1.0)
        again = inspect_user_mesh(path, 1.0)
    logged = [r.getMessage() for r in caplog.records if "convex decomposition" in r.message]
    assert len(logged) == 1 and str(first.collision[0][0].parent) in logged[0]
    assert first.collision == again.collision and first.collision_method == "hull"
    # The hull of the box, quartered (it stands on it): four support pieces.
    assert len(first.collision) == 4
    folders = {inspect_user_mesh(path, s, options=o).collision[0][0].parent
               for s, o in [(1.0, DecompositionOptions()), (2.0, DecompositionOptions()),
                            (1.0, DecompositionOptions(max_convex_hull=4))]}
    assert len(folders) == 3
    with pytest.raises(ValueError, match="collision='voxels' is not one of"):
        inspect_user_mesh(path, 1.0, collision="voxels")


def test_a_container_gets_finer_convex_parts_unless_told(tmp_path):
    """Empty decomposition knobs: a container is cut into columns (its walls
    hold the almonds), a solid gets CoACD's 16 parts at 0.05; a container
    given a CoACD knob gets CoACD with it (the other from 32 parts at 0.02),
    and given ones are range-checked."""
    from drake_objattn.scenario import (
        CONTAINER_COLUMNS,
        CONTAINER_DECOMPOSITION,
        MESH_DECOMPOSITION,
        MeshFile,
        load_scenario,
    )

    assert MeshFile(container=True).decomposition() == CONTAINER_DECOMPOSITION == (32, 0.02)
    assert MeshFile().decomposition() == MESH_DECOMPOSITION == (16, 0.05)
    assert MeshFile(container=True, max_convex_parts=8).decomposition() == (8, 0.02)
    assert MeshFile(container=True).decomposition_options().container_columns == CONTAINER_COLUMNS
    assert MeshFile().decomposition_options().container_columns == 0
    told = MeshFile(container=True, decomposition_threshold=0.03).decomposition_options()
    assert (told.container_columns, told.threshold, told.max_convex_hull) == (0, 0.03, 32)
    import trimesh

    trimesh.creation.box((0.05, 0.05, 0.05)).export(tmp_path / "x.obj")
    text = ("held: {kind: none}\nobjects:\n  - {name: m, kind: mesh, role: clutter, "
            "xy_yaw: [0.75, -0.1, 0], mesh: {path: %s, container: true, "
            "max_convex_parts: %%s}}\n" % (tmp_path / "x.obj"))
    with pytest.raises(ValueError, match=r"mesh\.max_convex_parts.*must be in \[1, 64\]"):
        load_scenario(text=text % "99")


def test_a_container_is_cut_into_columns_that_keep_its_wall_and_rim(cache):
    """Our tall mug exported as OBJ and decomposed as a container by default:
    every piece is its own hull; the pieces fill the wall's middle all round
    at five heights and up into the rim's lip, stay out of the cavity 1 mm
    inside the inner wall (CoACD's reached 0.5-1.7 mm in) and above the
    floor, and rise to the rim's top and no higher."""
    from scipy.spatial import ConvexHull

    from drake_objattn.scenario import MeshFile
    from drake_objattn.world import shapes
    from drake_objattn.world.objects import write_object_mesh

    mug = shapes.make_mug("tall_green")
    p = shapes.MUG_PRESETS["tall_green"]
    mesh = inspect_user_mesh(write_object_mesh(mug), 1.0, container=True,
                             options=MeshFile(container=True).decomposition_options())
    assert mesh.collision_method == "columns" and 40 <= len(mesh.collision) <= 160
    hulls = [ConvexHull(trimesh.load(str(path), force="mesh").vertices)
             for path, _ in mesh.collision]

    def solid(points):
        return np.any([(points @ h.equations[:, :3].T + h.equations[:, 3] <= 1e-9).all(axis=1)
                       for h in hulls], axis=0)

    def ring(r, z):
        th = np.linspace(0.0, 2 * np.pi, 90, endpoint=False)
        th = th[np.abs(np.angle(np.exp(1j * th))) > 0.7]  # away from the handle (+x)
        return np.stack([r * np.cos(th), r * np.sin(th), np.full_like(th, z)], 1)

    def outer(z):
        return p.body_radius * (1 + (p.taper - 1) * z / p.height)

    for z in np.linspace(p.base + 0.005, p.height - 0.005, 5):
        assert solid(ring(outer(z) - 0.5 * p.wall, z)).all(), z
        assert not solid(ring(outer(z) - p.wall - 0.001, z)).any(), z
    assert not solid(np.array([[0.0, 0.0, p.base + 0.0015], [0.01, 0.01, p.base + 0.0015]])).any()
    assert solid(np.array([[0.0, 0.0, p.base - 0.002]])).all()
    z_lip = p.height - 0.5 * p.wall
    assert solid(ring(outer(z_lip) - 0.5 * p.wall, p.height - 0.001)).all()
    top = max(h.points[:, 2].max() for h in hulls)
    assert top == pytest.approx(p.height, abs=2e-4)


def test_an_open_container_surface_goes_to_coacd_not_to_columns(cache):
    """A cup that is a bare surface (a cylinder without its top, no wall
    thickness): its columns would have no volume, so a container's default
    gives it CoACD's parts (CoACD remeshes an open surface into a solid)."""
    from drake_objattn.scenario import MeshFile

    cup = trimesh.creation.cylinder(radius=0.04, height=0.08, sections=32)
    cup.apply_translation([0.0, 0.0, 0.04])
    top = cup.triangles_center[:, 2] > 0.08 - 1e-6
    cup.update_faces(~top)
    cup.remove_unreferenced_vertices()
    path = cache / "open_cup.obj"
    cup.export(path)
    mesh = inspect_user_mesh(path, 1.0, container=True,
                             options=MeshFile(container=True).decomposition_options())
    assert not mesh.closed and mesh.collision_method == "coacd" and len(mesh.collision) >= 2


def test_a_crash_in_the_decomposition_process_is_a_named_error():
    """CoACD runs in a spawned process (it segfaults on some meshes and
    settings, e.g. our tall green mug at 48 parts and threshold 0.015): a
    crash there is a ValueError here, and this process lives on."""
    import ctypes

    from drake_objattn.world.convex_decomposition import run_in_child

    assert run_in_child(abs, -3) == 3
    with pytest.raises(ValueError, match="string_at crashed its process"):
        run_in_child(ctypes.string_at, 0)  # reads address 0: SIGSEGV in the child
