"""Tests for drake_objattn.world.mesh (trimesh container, normals, export) and
drake_objattn.world.profiles (our procedural surfaces)."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh

from drake_objattn.world import mesh as M
from drake_objattn.world import primitives
from drake_objattn.world import profiles as P


def signed_volume(m: trimesh.Trimesh) -> float:
    """Divergence-theorem volume; positive iff a closed mesh is wound outward."""
    p = m.vertices[m.faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def winding_agreement(m: trimesh.Trimesh) -> float:
    """Fraction of faces whose geometric normal agrees with their vertex normals."""
    p = m.vertices[m.faces]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    vn = m.vertex_normals[m.faces].sum(axis=1)
    return float(np.mean(np.einsum("ij,ij->i", fn, vn) > 0))


CLOSED = {
    "sphere": (lambda: P.uv_sphere(0.5), 4 / 3 * np.pi * 0.5**3),
    "box": (lambda: primitives.box((0.1, 0.2, 0.3), center=(1, 2, 3)), 0.1 * 0.2 * 0.3),
    "cylinder": (lambda: primitives.cylinder(0.05, 0.2, segments=64), np.pi * 0.05**2 * 0.2),
    "cone": (lambda: primitives.cone(0.05, 0.2, segments=64), np.pi * 0.05**2 * 0.2 / 3),
    "capsule": (
        lambda: primitives.capsule(0.05, 0.1, segments=64, cap_rings=16),
        np.pi * 0.05**2 * 0.1 + 4 / 3 * np.pi * 0.05**3,
    ),
    "torus": (lambda: P.torus_arc(0.1, 0.02, major_segments=64, minor_segments=32), 2 * np.pi**2 * 0.1 * 0.02**2),
    "prism": (lambda: primitives.extrude_polygon([(0, 0), (0.1, 0), (0, 0.1)], 0.05), 0.5 * 0.01 * 0.05),
    "prism_cw": (lambda: primitives.extrude_polygon([(0, 0), (0, 0.1), (0.1, 0)], 0.05), 0.5 * 0.01 * 0.05),
    "ellipsoid": (
        lambda: P.uv_sphere(1.0, radii=(0.1, 0.05, 0.02), n_lat=48, n_lon=96),
        4 / 3 * np.pi * 0.1 * 0.05 * 0.02,
    ),
}


@pytest.mark.parametrize("name", sorted(CLOSED))
def test_closed_meshes_are_valid_and_outward(name):
    build, volume = CLOSED[name]
    m = build()
    np.testing.assert_allclose(np.linalg.norm(m.vertex_normals, axis=1), 1.0, atol=1e-9)
    assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices)
    assert M.uvs_of(m) is not None and M.uvs_of(m).shape == (len(m.vertices), 2)
    np.testing.assert_allclose(signed_volume(m), volume, rtol=0.02)
    assert winding_agreement(m) > 0.99


def test_sphere_normals_point_away_from_centre():
    m = P.uv_sphere(0.3, n_lat=12, n_lon=24)
    radial = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ij,ij->i", m.vertex_normals, radial), 1.0, atol=0.02)


def test_radial_fn_deforms_and_normals_stay_seamless():
    m = P.uv_sphere(0.1, radial_fn=lambda d: 0.1 * d[:, 0])
    lo, hi = m.bounds
    np.testing.assert_allclose([lo[0], hi[0]], [-0.09, 0.11], atol=1e-6)
    # Vertices at the same position (UV seam) must share the same normal.
    key = np.round(m.vertices / 1e-9).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    for g in np.unique(inv[np.bincount(inv)[inv] > 1])[:50]:
        ns = m.vertex_normals[inv == g]
        np.testing.assert_allclose(ns, np.broadcast_to(ns[0], ns.shape), atol=1e-9)


def test_radial_fn_rejects_non_positive_radius():
    with pytest.raises(ValueError, match="non-positive"):
        P.uv_sphere(0.1, radial_fn=lambda d: -1.5 * np.ones(len(d)))


def test_revolved_wall_outer_and_inner_normals():
    R, w, h, b = 0.04, 0.005, 0.1, 0.01
    prof = [(0, 0), (R, 0), (R, h), (R - w, h), (R - w, b), (0, b)]
    m = P.revolve_profile(prof, segments=32)
    r = np.linalg.norm(m.vertices[:, :2], axis=1)
    radial = np.zeros_like(m.vertices)
    radial[:, :2] = m.vertices[:, :2] / np.maximum(r, 1e-12)[:, None]
    dot = np.einsum("ij,ij->i", m.vertex_normals, radial)
    z = m.vertices[:, 2]
    # Wall vertices (split from the caps at the sharp corners) have horizontal normals.
    wall = np.abs(m.vertex_normals[:, 2]) < 0.5
    outer = wall & (np.abs(r - R) < 1e-9)
    inner = wall & (np.abs(r - (R - w)) < 1e-9)
    assert outer.sum() >= 2 * 32 and inner.sum() >= 2 * 32
    assert (outer | inner).sum() == wall.sum()
    np.testing.assert_allclose(dot[outer], 1.0, atol=1e-9)  # outer wall faces out
    np.testing.assert_allclose(dot[inner], -1.0, atol=1e-9)  # inner wall faces the axis
    # Rim faces up, cavity floor faces up, outside bottom faces down.
    rim = (np.abs(z - h) < 1e-9) & ~wall
    assert rim.sum() >= 2 * 32
    np.testing.assert_allclose(m.vertex_normals[rim, 2], 1.0, atol=1e-9)
    floor = (np.abs(z - b) < 1e-9) & (r < R - w - 1e-9)
    np.testing.assert_allclose(m.vertex_normals[floor, 2], 1.0, atol=1e-9)
    bottom = (np.abs(z) < 1e-9) & (r < R - 1e-9)
    np.testing.assert_allclose(m.vertex_normals[bottom, 2], -1.0, atol=1e-9)
    assert winding_agreement(m) > 0.99
    # A solid-walled open cup still encloses material volume: outer - inner.
    expected = np.pi * R**2 * h - np.pi * (R - w) ** 2 * (h - b)
    np.testing.assert_allclose(signed_volume(m), expected, rtol=0.02)


def test_revolve_profile_rejects_bad_input():
    with pytest.raises(ValueError, match="-0.1"):
        P.revolve_profile([(-0.1, 0), (1, 1)])
    with pytest.raises(ValueError, match="segments=2"):
        P.revolve_profile([(0, 0), (1, 1)], segments=2)
    with pytest.raises(ValueError, match="repeated"):
        P.revolve_profile([(0, 0), (1, 1), (1, 1)])


def test_torus_arc_rejects_bad_radii_and_has_caps():
    with pytest.raises(ValueError, match="minor_radius=0.2"):
        P.torus_arc(0.1, 0.2)
    half = P.torus_arc(0.1, 0.02, arc_start=0.0, arc_end=np.pi, major_segments=48, minor_segments=24)
    np.testing.assert_allclose(signed_volume(half), np.pi**2 * 0.1 * 0.02**2, rtol=0.02)
    lo, hi = half.bounds
    np.testing.assert_allclose(lo[1], 0.0, atol=1e-12)


def test_transform_rotates_translates_and_keeps_orientation_under_mirroring():
    m = primitives.box((0.1, 0.2, 0.3))
    t = M.transform(m, xyz=(1, 0, 0), rpy=(0, 0, np.pi / 2))
    lo, hi = t.bounds
    np.testing.assert_allclose(hi - lo, [0.2, 0.1, 0.3], atol=1e-12)
    np.testing.assert_allclose((hi + lo) / 2, [1, 0, 0], atol=1e-12)
    mirrored = M.transform(P.uv_sphere(0.1), scale=(-1, 2, 1))
    assert signed_volume(mirrored) > 0
    assert winding_agreement(mirrored) > 0.99
    np.testing.assert_allclose(np.linalg.norm(mirrored.vertex_normals, axis=1), 1.0, atol=1e-9)


def test_rpy_matches_drake_convention():
    # R = Rz(yaw) Ry(pitch) Rx(roll): rolling by 90 deg maps +y to +z.
    np.testing.assert_allclose(M.rpy_to_matrix((np.pi / 2, 0, 0)) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(M.rpy_to_matrix((0, np.pi / 2, 0)) @ [0, 0, 1], [1, 0, 0], atol=1e-12)


def test_merge_offsets_faces_and_fills_uvs():
    a = primitives.box((1, 1, 1))
    b = M.make_mesh(a.vertices + 5, a.vertex_normals, a.faces, None)
    m = M.merge([a, b])
    assert len(m.vertices) == 48 and len(m.faces) == 24
    assert m.faces[12:].min() == 24
    np.testing.assert_allclose(M.uvs_of(m)[:24], M.uvs_of(a))  # kept, not repacked
    np.testing.assert_allclose(M.uvs_of(m)[24:], 0.0)
    np.testing.assert_allclose(m.vertex_normals, np.vstack([a.vertex_normals] * 2))
    assert M.uvs_of(M.merge([b, b])) is None


def test_make_mesh_validates_and_keeps_vertex_order_and_normals():
    with pytest.raises(ValueError, match=r"\[0, 3\)"):
        M.make_mesh(np.zeros((3, 3)), np.ones((3, 3)), [[0, 1, 3]])
    with pytest.raises(ValueError, match="zero length"):
        M.make_mesh(np.zeros((3, 3)), np.zeros((3, 3)), [[0, 1, 2]])
    # Duplicated (seam) vertices stay; the given normals are normalised, not recomputed.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0.0]])
    m = M.make_mesh(v, [[0, 0, 2]] * 3 + [[1, 0, 0]], [[0, 1, 2], [3, 1, 2]], np.zeros((4, 2)))
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_allclose(m.vertex_normals, [[0, 0, 1]] * 3 + [[1, 0, 0]])


def _parse_obj(path: Path) -> dict:
    counts = {"v": 0, "vt": 0, "vn": 0, "f": 0}
    faces = []
    mtllib = None
    for line in path.read_text().splitlines():
        tag, _, rest = line.partition(" ")
        if tag in counts:
            counts[tag] += 1
        if tag == "f":
            faces.append([[int(x) if x else 0 for x in c.split("/")] for c in rest.split()])
        if tag == "mtllib":
            mtllib = rest.strip()
    counts["faces"] = np.asarray(faces)
    counts["mtllib"] = mtllib
    return counts


def test_obj_round_trip_with_texture(tmp_path):
    m = P.uv_sphere(0.1, n_lat=6, n_lon=8)
    tex = np.zeros((4, 8, 3), np.uint8)
    tex[..., 0] = 255  # pure red in RGB
    out = M.write_obj(m, tmp_path / "ball.obj", texture=tex, rgba=(0.2, 0.4, 0.6, 0.5))
    parsed = _parse_obj(out.obj)
    assert parsed["v"] == parsed["vt"] == parsed["vn"] == len(m.vertices)
    assert parsed["f"] == len(m.faces)
    f = parsed["faces"]
    assert f.shape == (len(m.faces), 3, 3)
    assert f.min() == 1 and f.max() == len(m.vertices)  # 1-based
    np.testing.assert_array_equal(f[:, :, 0] - 1, m.faces)
    assert parsed["mtllib"] == "ball.mtl"
    mtl = out.mtl.read_text()
    assert "map_Kd ball.png" in mtl
    assert "d 0.500000" in mtl
    assert out.texture == tmp_path / "ball.png"
    back = cv2.imread(str(out.texture))  # BGR
    np.testing.assert_array_equal(back[0, 0], [0, 0, 255])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.mtl", "ball.obj", "ball.png"]


def test_obj_without_uvs_uses_double_slash_and_kd(tmp_path):
    m = (lambda b: M.make_mesh(b.vertices, b.vertex_normals, b.faces))(primitives.box((1, 1, 1)))
    out = M.write_obj(m, tmp_path / "sub" / "cube.obj", rgba=(0.25, 0.5, 0.75, 1.0))
    parsed = _parse_obj(out.obj)
    assert parsed["vt"] == 0 and parsed["vn"] == 24 and parsed["f"] == 12
    face_lines = [ln for ln in out.obj.read_text().splitlines() if ln.startswith("f ")]
    assert all("//" in ln for ln in face_lines)
    assert "Kd 0.250000 0.500000 0.750000" in out.mtl.read_text()
    assert "map_Kd" not in out.mtl.read_text()
    assert out.texture is None


def test_write_obj_rejects_bad_arguments(tmp_path):
    m = primitives.box((1, 1, 1))
    with pytest.raises(ValueError, match="cube.stl"):
        M.write_obj(m, tmp_path / "cube.stl")
    with pytest.raises(ValueError, match="uint8"):
        M.write_obj(m, tmp_path / "cube.obj", texture=np.zeros((4, 4, 3)))
    with pytest.raises(ValueError, match="rgba"):
        M.write_obj(m, tmp_path / "cube.obj", rgba=(2, 0, 0, 1))


def test_atomic_write_leaves_no_temp_files_and_keeps_old_file_on_failure(tmp_path, monkeypatch):
    m = primitives.box((1, 1, 1))
    M.write_obj(m, tmp_path / "a.obj")
    M.write_obj(m, tmp_path / "a.obj")  # overwrite
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mtl", "a.obj"]
    before = (tmp_path / "a.obj").read_bytes()

    def boom(src, dst):
        raise OSError("simulated failure")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="simulated"):
        M.write_obj(P.uv_sphere(1.0), tmp_path / "a.obj")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mtl", "a.obj"]
    assert (tmp_path / "a.obj").read_bytes() == before


WATERTIGHT = {
    # name: (our mesh, trimesh's own primitive of the same solid, analytic volume)
    "box": (lambda: primitives.box((0.1, 0.2, 0.3)), lambda: trimesh.creation.box((0.1, 0.2, 0.3)), 0.006),
    "cylinder": (lambda: primitives.cylinder(0.05, 0.2, segments=64),
                 lambda: trimesh.creation.cylinder(0.05, 0.2, sections=64), np.pi * 0.05**2 * 0.2),
    "cone": (lambda: primitives.cone(0.05, 0.2, segments=64),
             lambda: trimesh.creation.cone(0.05, 0.2, sections=64), np.pi * 0.05**2 * 0.2 / 3),
    "capsule": (lambda: primitives.capsule(0.05, 0.1, segments=64, cap_rings=16),
                lambda: trimesh.creation.capsule(0.1, 0.05, count=[64, 64]),
                np.pi * 0.05**2 * 0.1 + 4 / 3 * np.pi * 0.05**3),
    "sphere": (lambda: P.uv_sphere(0.5, n_lat=48, n_lon=96),
               lambda: trimesh.creation.icosphere(5, 0.5), 4 / 3 * np.pi * 0.5**3),
}


@pytest.mark.parametrize("name", sorted(WATERTIGHT))
def test_primitives_are_watertight_once_seams_are_welded_and_match_trimesh(name):
    ours, theirs, volume = (f() if callable(f) else f for f in WATERTIGHT[name])
    welded = trimesh.Trimesh(ours.vertices, ours.faces, process=True)  # merges seam duplicates
    assert welded.is_watertight and welded.is_winding_consistent
    np.testing.assert_allclose(welded.volume, volume, rtol=0.01)
    np.testing.assert_allclose(welded.volume, theirs.volume, rtol=0.01)
    np.testing.assert_allclose(welded.area, theirs.area, rtol=0.02)
    assert welded.volume > 0  # outward winding
    # Normals: unit, and pointing out of the solid (a step along them leaves it).
    n = ours.vertex_normals
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    centre = 0.5 * (ours.bounds[0] + ours.bounds[1])
    assert np.all(np.einsum("ij,ij->i", ours.vertices - centre, n) > 0)


def test_compute_vertex_normals_are_area_weighted_and_seamless():
    m = P.uv_sphere(0.2, n_lat=8, n_lon=12)
    n = M.compute_vertex_normals(m.vertices, m.faces)
    radial = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, radial), 1.0, atol=0.02)
    seam_a, seam_b = 0, 12  # first and last column of the first ring above the pole
    rows = np.arange(1, 8) * 13
    np.testing.assert_allclose(n[rows + seam_a], n[rows + seam_b], atol=1e-12)
    # One big and one small triangle around a vertex: the big one dominates.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0.1], [-0.1, 0, 0]], float)
    n = M.compute_vertex_normals(v, [[0, 1, 2], [0, 3, 4]])
    expected = np.cross([1, 0, 0], [0, 1, 0]) + np.cross([0, 0, 0.1], [-0.1, 0, 0])
    np.testing.assert_allclose(n[0], expected / np.linalg.norm(expected), atol=1e-12)


def test_obj_round_trip_through_trimesh_keeps_vertices_normals_uvs_and_texture(tmp_path):
    m = P.uv_sphere(0.1, n_lat=6, n_lon=8)
    rng = np.random.default_rng(0)
    tex = rng.integers(0, 256, size=(8, 16, 3), dtype=np.uint8)
    out = M.write_obj(m, tmp_path / "ball.obj", texture=tex)
    back = trimesh.load(out.obj, process=False)  # merges identical v/vt/vn corners
    assert len(back.faces) == len(m.faces)
    np.testing.assert_allclose(back.vertices[back.faces], m.vertices[m.faces], atol=1e-7)
    np.testing.assert_allclose(back.visual.uv[back.faces], M.uvs_of(m)[m.faces], atol=1e-6)
    # (trimesh.load may recompute normals; read the vn lines as written)
    vn = [ln.split()[1:] for ln in out.obj.read_text().splitlines() if ln.startswith("vn ")]
    np.testing.assert_allclose(np.asarray(vn, float), m.vertex_normals, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(back.visual.material.image.convert("RGB")), tex)


def test_glb_round_trip_keeps_geometry_uvs_and_texture(tmp_path):
    m = primitives.cylinder(0.05, 0.1, segments=16)
    tex = np.zeros((4, 8, 3), np.uint8)
    tex[:, :4] = (10, 200, 30)
    path = M.write_glb(m, tmp_path / "can.glb", texture=tex)
    scene = trimesh.load(path, process=False)
    (back,) = scene.geometry.values()
    np.testing.assert_allclose(back.vertices, m.vertices, atol=1e-6)
    np.testing.assert_allclose(back.visual.uv, M.uvs_of(m), atol=1e-6)
    image = back.visual.material.baseColorTexture
    np.testing.assert_array_equal(np.asarray(image.convert("RGB")), tex)
