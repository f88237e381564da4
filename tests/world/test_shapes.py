"""Tests for drake_objattn.world.shapes (procedural object families) and their
mass properties (Drake, world.objects.spatial_inertia_of)."""

from __future__ import annotations

import colorsys

import numpy as np
import pytest

from drake_objattn.world import mesh as M
from drake_objattn.world import shapes as S
from drake_objattn.world.families.clutter import _FRUIT_HUES
from drake_objattn.world.objects import spatial_inertia_of


def min_sdf(obj: S.ProceduralObject, points) -> np.ndarray:
    """Signed distance from each point to the union of the collision primitives."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    return np.min([p.signed_distance(pts) for p in obj.collision], axis=0)


def assert_rays_blocked(obj: S.ProceduralObject, radii: np.ndarray, z: float, n_angles: int) -> None:
    """Every horizontal radial ray at height z, sampled at `radii`, hits a primitive."""
    th = np.linspace(0, 2 * np.pi, n_angles)[:, None]
    pts = np.stack(np.broadcast_arrays(radii * np.cos(th), radii * np.sin(th), z), -1)
    d = min_sdf(obj, pts.reshape(-1, 3)).reshape(n_angles, len(radii))
    open_angles = th[d.min(axis=1) >= 0, 0]
    assert open_angles.size == 0, (obj.name, z, np.degrees(open_angles))


def inertia_matrix(obj: S.ProceduralObject) -> np.ndarray:
    """Inertia about the centre of mass (object-frame axes), from Drake."""
    M_OOo = spatial_inertia_of(obj)
    np.testing.assert_allclose(M_OOo.get_mass(), obj.mass, rtol=1e-12)
    return M_OOo.Shift(M_OOo.get_com()).CalcRotationalInertia().CopyToFullMatrix3()


def assert_physically_valid(obj: S.ProceduralObject) -> None:
    assert obj.mass > 0
    moments = np.linalg.eigvalsh(inertia_matrix(obj))
    assert moments.min() > 0, (obj.name, moments)
    a, b, c = moments
    assert a + b >= c * (1 - 1e-9) and a + c >= b and b + c >= a, (obj.name, moments)


def assert_well_formed(obj: S.ProceduralObject) -> None:
    assert obj.family in S.FAMILIES
    m = obj.visual
    np.testing.assert_allclose(np.linalg.norm(m.vertex_normals, axis=1), 1.0, atol=1e-9)
    assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices)
    np.testing.assert_allclose(m.vertices[:, 2].min(), 0.0, atol=1e-9)  # rests on z = 0
    assert len(obj.rgba) == 4 and all(0.0 <= c <= 1.0 for c in obj.rgba)
    if obj.texture is not None:
        assert obj.texture.dtype == np.uint8 and obj.texture.ndim == 3 and obj.texture.shape[2] == 3
        assert M.uvs_of(m) is not None
    assert len(obj.collision) >= 1
    # Collision geometry rests on the table too (nothing far below z = 0).
    lows = []
    for p in obj.collision:
        lows.append(min_sdf_lowest_z(p))
    assert min(lows) > -1e-3, (obj.name, min(lows))
    assert_physically_valid(obj)


def min_sdf_lowest_z(p) -> float:
    """Lowest z of a primitive (sampled on its surface bounding points)."""
    if isinstance(p, S.SpherePrimitive):
        return p.xyz[2] - p.radius
    from drake_objattn.world.mesh import rpy_to_matrix

    R = rpy_to_matrix(p.rpy)
    if isinstance(p, S.BoxPrimitive):
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * np.asarray(p.size) / 2
    else:
        ang = np.linspace(0, 2 * np.pi, 33)
        ring = np.stack([p.radius * np.cos(ang), p.radius * np.sin(ang), np.zeros_like(ang)], 1)
        corners = np.vstack([ring + (0, 0, -p.length / 2), ring + (0, 0, p.length / 2)])
    return float((corners @ R.T + np.asarray(p.xyz))[:, 2].min())


ALL_MUGS = sorted(S.MUG_PRESETS)
ALL_CUPS = sorted(S.CUP_PRESETS)


@pytest.fixture(scope="module")
def mugs():
    return {k: S.make_mug(k) for k in ALL_MUGS}


@pytest.fixture(scope="module")
def bottle():
    return S.make_bottle()


def test_presets_exist():
    for k in ("brown", "pink", "white", "blue", "black_and_white", "tall_green", "short_red"):
        assert k in S.MUG_PRESETS
    assert set(S.CUP_PRESETS) == {"orange_cup", "green_cup", "purple_cup"}
    assert S.MUG_PRESETS["black_and_white"].texture is not None
    assert S.MUG_PRESETS["tall_green"].handle == "square"
    assert S.MUG_PRESETS["tall_green"].taper < 1
    short, brown = S.MUG_PRESETS["short_red"], S.MUG_PRESETS["brown"]
    assert short.body_radius > brown.body_radius and short.height < brown.height


@pytest.mark.parametrize("key", ALL_MUGS)
def test_mug_bounding_box_matches_params(mugs, key):
    obj, p = mugs[key], S.MUG_PRESETS[key]
    assert obj.family == "mug"
    assert_well_formed(obj)
    lo, hi = obj.visual.bounds
    r_max = p.body_radius * max(1.0, p.taper)
    # (the rim is rounded, so a flared mug is a fraction of a mm narrower at the top)
    np.testing.assert_allclose([lo[0], lo[1], hi[1]], [-r_max, -r_max, r_max], atol=0.5e-3)
    np.testing.assert_allclose([lo[2], hi[2]], [0.0, p.height], atol=1e-9)
    # The handle sticks out on +x by a plausible amount.
    assert 0.015 < hi[0] - r_max < 0.05
    np.testing.assert_allclose(obj.inner_radius, p.body_radius - p.wall)
    np.testing.assert_allclose(obj.floor_z, p.base)


def test_training_mug_dimensions():
    p = S.MUG_PRESETS["brown"]
    assert 0.035 <= p.body_radius <= 0.045 and 0.085 <= p.height <= 0.105
    assert p.handle == "round"


@pytest.mark.parametrize("key", ALL_MUGS + ALL_CUPS)
def test_vessel_cavity_is_open_and_walls_are_closed(key):
    if key in S.MUG_PRESETS:
        obj, p = S.make_mug(key), S.MUG_PRESETS[key]
    else:
        obj, p = S.make_cup(key), S.CUP_PRESETS[key]
    h = p.height
    # A point on the axis at half height is not inside any primitive ...
    assert min_sdf(obj, [0, 0, h / 2])[0] > 0
    # ... and a 6 mm particle fits anywhere near the axis from floor to rim.
    z = np.linspace(p.base + 0.0061, h + 0.01, 40)
    axis_pts = np.stack([np.zeros_like(z), np.zeros_like(z), z], 1)
    assert min_sdf(obj, axis_pts).min() >= 0.006
    off_axis = axis_pts + (0.008, 0.0, 0.0)
    assert min_sdf(obj, off_axis).min() >= 0.006
    # The floor is solid.
    assert min_sdf(obj, [0, 0, p.base / 2])[0] < 0
    # Walls have no gaps: every radial ray at several heights hits a primitive.
    for zz in (0.2 * h, 0.5 * h, 0.9 * h):
        r_wall = p.body_radius * (1 + (p.taper - 1) * zz / h)
        assert_rays_blocked(obj, np.linspace(r_wall - p.wall, r_wall, 12), zz, 181)


@pytest.mark.parametrize("key", ALL_MUGS + ALL_CUPS)
def test_the_rim_collides_as_the_visuals_rounded_lip(key):
    """The wall's collision ends in the half-round lip the visual has (centre
    wall / 2 below the top, radius wall / 2), not in flat box tops: around
    the rim, points just inside the lip's half-circle are solid and points
    just outside it, above the wall, are free (a flat top holds the ones at
    45 degrees), and nothing rises above the visual's top."""
    obj = S.make_mug(key) if key in S.MUG_PRESETS else S.make_cup(key)
    p = S.MUG_PRESETS.get(key) or S.CUP_PRESETS[key]
    half = 0.5 * p.wall
    z_lip = p.height - half
    r_c = p.body_radius * (1 + (p.taper - 1) * z_lip / p.height) - half  # lip centre
    th = np.linspace(0.0, 2 * np.pi, 73)[:-1]
    th = th[np.abs(np.angle(np.exp(1j * th))) > 0.6]  # away from the handle (+x)
    for a in np.deg2rad([20.0, 45.0, 90.0, 135.0, 160.0]):
        for scale, solid in ((0.8, True), (1.25, False)):
            r = r_c + scale * half * np.cos(a)
            pts = np.stack([r * np.cos(th), r * np.sin(th),
                            np.full_like(th, z_lip + scale * half * np.sin(a))], 1)
            d = min_sdf(obj, pts)
            assert ((d < 0) if solid else (d > 0)).all(), (key, np.degrees(a), scale, d.max())
    top = np.stack([r_c * np.cos(th), r_c * np.sin(th), np.full_like(th, p.height + 1e-4)], 1)
    assert (min_sdf(obj, top) > 0).all()


def test_mug_handle_has_collision_outside_body(mugs):
    for key, obj in mugs.items():
        p = S.MUG_PRESETS[key]
        zc = p.handle_height * p.height
        lo, hi = obj.visual.bounds
        x_mid = 0.5 * (p.body_radius * (1 + (p.taper - 1) * p.handle_height) + hi[0])
        # Some point of the handle's vertical span at x_mid is solid.
        zs = np.linspace(zc - p.handle_size / 2, zc + p.handle_size / 2, 60)
        pts = np.stack([np.full_like(zs, x_mid), np.zeros_like(zs), zs], 1)
        assert min_sdf(obj, pts).min() < 0, key


def test_cups_have_no_handle_and_are_tapered():
    for key in ALL_CUPS:
        obj = S.make_cup(key)
        assert obj.family == "cup"
        assert_well_formed(obj)
        p = S.CUP_PRESETS[key]
        lo, hi = obj.visual.bounds
        # No handle: the widest point is the (rounded) rim.
        np.testing.assert_allclose(hi[0], p.body_radius * p.taper, atol=0.5e-3)
        assert p.taper > 1.1


def test_mug_texture_is_generated_deterministically():
    a = S.make_mug("black_and_white")
    b = S.make_mug("black_and_white")
    assert a.texture is not None
    np.testing.assert_array_equal(a.texture, b.texture)
    # Black-and-white: both nearly black and nearly white pixels, little colour.
    t = a.texture.astype(int)
    assert (t.max(axis=2) < 40).mean() > 0.15 and (t.min(axis=2) > 215).mean() > 0.15
    assert np.abs(t[..., 0] - t[..., 2]).max() < 10
    for kind in ("stripes", "dots", "speckle"):
        obj = S.make_mug(S.MugParams(texture=kind), name=f"m_{kind}", rng=np.random.default_rng(3))
        assert len(np.unique(obj.texture.reshape(-1, 3), axis=0)) >= 2, kind


def test_mug_params_validation_quotes_values():
    with pytest.raises(ValueError, match="wall=0.03"):
        S.make_mug(S.MugParams(wall=0.03))
    with pytest.raises(ValueError, match="'oval'"):
        S.make_mug(S.MugParams(handle="oval"))
    with pytest.raises(ValueError, match="'plaid'"):
        S.make_mug(S.MugParams(texture="plaid"))
    with pytest.raises(ValueError, match="'nope'"):
        S.make_mug("nope")


def test_bottle_mouth_and_dimensions(bottle):
    assert bottle.family == "bottle"
    assert_well_formed(bottle)
    p = S.BottleParams()
    np.testing.assert_allclose(S.mouth_position(bottle), [0.0, 0.0, p.height])
    np.testing.assert_allclose(bottle.mouth_xyz, [0.0, 0.0, p.height])
    lo, hi = bottle.visual.bounds
    np.testing.assert_allclose(hi[2], p.height)
    np.testing.assert_allclose(hi[0], p.body_radius, rtol=1e-6)
    assert 0.015 <= bottle.params["mouth_radius"] <= 0.02
    # The mouth really is open: the visual has no vertex on the axis near the top.
    r = np.linalg.norm(bottle.visual.vertices[:, :2], axis=1)
    top = bottle.visual.vertices[:, 2] > p.shoulder_top
    assert r[top].min() >= p.mouth_radius - 1e-9
    with pytest.raises(ValueError, match="mouth"):
        S.mouth_position(S.make_mug("brown"))


def test_bottle_lets_almonds_sit_inside_and_pour_out(bottle):
    p = S.BottleParams()
    radius = 0.006
    # Along the axis from the floor up through the neck and out of the mouth.
    z = np.linspace(p.base + radius + 1e-4, p.height + 0.02, 120)
    pts = np.stack([np.zeros_like(z), np.zeros_like(z), z], 1)
    assert min_sdf(bottle, pts).min() >= radius
    # Off-axis inside the neck (the path of a particle sliding along it when tilted).
    off = p.mouth_radius - radius - 0.0005
    zn = np.linspace(p.shoulder_top, p.height, 20)
    for th in np.linspace(0, 2 * np.pi, 13):
        q = np.stack([np.full_like(zn, off * np.cos(th)), np.full_like(zn, off * np.sin(th)), zn], 1)
        assert min_sdf(bottle, q).min() >= radius - 1e-4
    # Off-axis in the body, next to the wall.
    off_b = p.body_radius - p.wall - radius - 0.0005
    zb = np.linspace(p.base + radius + 1e-3, p.body_height, 20)
    q = np.stack([np.full_like(zb, off_b), np.zeros_like(zb), zb], 1)
    assert min_sdf(bottle, q).min() >= radius - 1e-4
    # The floor stops them.
    assert min_sdf(bottle, [0, 0, p.base / 2])[0] < 0
    # Walls (body, shoulder, neck) have no gaps a particle could pass.
    from drake_objattn.world.families.bottle import _shoulder_curve

    sh = _shoulder_curve(p.body_radius, p.mouth_radius + p.neck_wall, p.body_height, p.shoulder_top, 9)
    samples = [(p.body_radius, zz) for zz in (0.03, 0.1)] + [tuple(q) for q in sh[1:-1:2]]
    samples += [(p.mouth_radius + p.neck_wall, 0.5 * (p.shoulder_top + p.height))]
    for r_out, zz in samples:
        assert_rays_blocked(bottle, np.linspace(r_out - 0.6 * p.wall, r_out - 0.1 * p.wall, 6), zz, 121)
    np.testing.assert_allclose(bottle.floor_z, p.base)
    assert bottle.inner_radius - radius > 0.02


def test_almond():
    a = S.make_almond()
    assert_well_formed(a)
    assert 0.0005 <= a.mass <= 0.002
    assert isinstance(a.collision[0], S.SpherePrimitive)
    np.testing.assert_allclose(a.collision[0].radius, 0.006)
    np.testing.assert_allclose(a.collision[0].xyz, [0, 0, 0.006])
    r, g, b = a.rgba[:3]
    assert r > g > b  # brown
    heavy = S.make_almond(radius=0.007, mass=0.002)
    np.testing.assert_allclose(heavy.mass, 0.002)
    with pytest.raises(ValueError, match="radius=0.5"):
        S.make_almond(radius=0.5)


# Expected extents (metres): (min largest-dimension, max largest-dimension).
FRUIT_SIZES = {
    "orange": (0.065, 0.09),
    "lemon": (0.075, 0.10),
    "lime": (0.04, 0.06),
    "apple": (0.06, 0.09),
    "apricot": (0.038, 0.055),
}


@pytest.mark.parametrize("kind", S.FRUIT_KINDS)
def test_fruit_sizes_textures_and_determinism(kind):
    a = S.make_fruit(kind, np.random.default_rng(11))
    b = S.make_fruit(kind, np.random.default_rng(11))
    c = S.make_fruit(kind, np.random.default_rng(12))
    assert a.family == "fruit"
    assert_well_formed(a)
    lo, hi = a.visual.bounds
    lo_ok, hi_ok = FRUIT_SIZES[kind]
    assert lo_ok <= (hi - lo).max() <= hi_ok, (kind, hi - lo)
    np.testing.assert_array_equal(a.visual.vertices, b.visual.vertices)
    np.testing.assert_array_equal(a.visual.vertex_normals, b.visual.vertex_normals)
    np.testing.assert_array_equal(a.texture, b.texture)
    assert not np.array_equal(a.texture, c.texture)
    # Peel has colour variation.
    assert a.texture.reshape(-1, 3).std(axis=0).max() > 3
    # Collision spheres touch the table where the mesh does.
    np.testing.assert_allclose(min(p.xyz[2] - p.radius for p in a.collision), 0.0, atol=1e-9)
    if kind == "lemon":
        assert (hi - lo)[0] > 1.3 * (hi - lo)[1]  # elongated, lying along x


def test_fruit_kind_validation():
    with pytest.raises(ValueError, match="'banana'"):
        S.make_fruit("banana", np.random.default_rng(0))


def test_dustpan_is_open_at_the_front_and_walled_at_the_back():
    d = S.make_dustpan()
    assert d.family == "dustpan"
    assert_well_formed(d)
    depth, width = d.params["depth"], d.params["width"]
    x_front = depth / 2
    # Just above the floor near the front edge: free space, floor below is solid.
    assert min_sdf(d, [x_front - 0.01, 0.0, 0.012])[0] > 0.005
    assert min_sdf(d, [x_front - 0.01, 0.0, 0.001])[0] < 0
    # A particle can be pushed onto the floor from the front (nothing stands there).
    ys = np.linspace(-width / 2 + 0.01, width / 2 - 0.01, 30)
    entry = np.stack([np.full_like(ys, x_front + 0.005), ys, np.full_like(ys, 0.006)], 1)
    assert min_sdf(d, entry).min() > 0.004
    # Back and sides are walls.
    assert min_sdf(d, [-depth / 2 + 0.002, 0.0, 0.03])[0] < 0
    assert min_sdf(d, [0.0, width / 2 - 0.002, 0.01])[0] < 0
    assert min_sdf(d, [0.0, -width / 2 + 0.002, 0.01])[0] < 0


def test_sweeper():
    s = S.make_sweeper()
    assert s.family == "sweeper"
    assert_well_formed(s)
    lo, hi = s.visual.bounds
    assert 0.1 <= (hi - lo)[1] <= 0.2
    assert s.texture is not None


CLUTTER_SEEDS = range(40)


@pytest.fixture(scope="module")
def clutter():
    return [S.make_clutter(np.random.default_rng(seed), f"c{seed}") for seed in CLUTTER_SEEDS]


def test_clutter_is_well_formed_and_in_size_range(clutter):
    kinds = set()
    for obj in clutter:
        assert obj.family == "clutter"
        assert_well_formed(obj)
        kinds.add(obj.params["kind"])
        lo, hi = obj.visual.bounds
        ext = hi - lo
        assert 0.02 - 1e-9 <= ext.max() <= 0.125, (obj.params, ext)
    assert len(kinds) >= 6  # the seeds cover most shape kinds


def test_clutter_contains_no_hollow_shapes(clutter):
    objs = list(clutter) + [S.make_clutter(np.random.default_rng(1), kind=k) for k in S.CLUTTER_KINDS]
    for obj in objs:
        kind = obj.params["kind"]
        assert kind in S.CLUTTER_KINDS
        assert len(obj.collision) <= 12  # no rings of thin wall boxes
        lo, hi = obj.visual.bounds
        c = 0.5 * (lo + hi)
        if kind == "torus":
            # A ring lying flat: a thick tube, not a container (no floor, no walls).
            assert obj.params["minor_radius"] >= 0.3 * obj.params["major_radius"] - 1e-12
            assert hi[2] - lo[2] <= 2 * obj.params["minor_radius"] + 1e-9
            continue
        # Solid: the centre of the footprint is filled at mid height, and there is
        # no open cavity at the top centre.
        probe_z = lo[2] + 0.4 * (hi[2] - lo[2])
        assert min_sdf(obj, [c[0], c[1], probe_z])[0] < 0, obj.params


def test_blobs_are_not_fruit_like():
    for seed in range(15):
        obj = S.make_clutter(np.random.default_rng(seed), kind="blob")
        a, b, c = obj.params["radii"]
        assert a >= 1.7 * c  # elongated, not a near-sphere
        h, s, v = colorsys.rgb_to_hsv(*obj.rgba[:3])
        assert not (_FRUIT_HUES[0] <= h * 360 <= _FRUIT_HUES[1]), obj.rgba
        assert obj.texture is None


def test_clutter_is_deterministic_and_uses_only_the_given_generator():
    np.random.seed(123)
    state = np.random.get_state()[1].copy()
    a = S.make_clutter(np.random.default_rng(5), "x")
    b = S.make_clutter(np.random.default_rng(5), "x")
    np.testing.assert_array_equal(np.random.get_state()[1], state)
    np.testing.assert_array_equal(a.visual.vertices, b.visual.vertices)
    np.testing.assert_array_equal(a.visual.faces, b.visual.faces)
    assert a.rgba == b.rgba and a.params == b.params
    if a.texture is not None:
        np.testing.assert_array_equal(a.texture, b.texture)
    others = [S.make_clutter(np.random.default_rng(s), "x").params for s in range(6, 12)]
    assert any(o != a.params for o in others)
    with pytest.raises(ValueError, match="'sphere'"):
        S.make_clutter(np.random.default_rng(0), kind="sphere")


def _object_of(primitives, mass):
    unit = M.make_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1]] * 3, [[0, 1, 2]])
    return S.ProceduralObject("p", "clutter", unit, (1, 1, 1, 1), None, list(primitives), mass)


def test_drake_inertia_of_a_box_and_a_rotated_cylinder_match_the_formulas():
    box = S.BoxPrimitive((0.1, 0.2, 0.3), (1.0, 2.0, 3.0))
    M_OOo = spatial_inertia_of(_object_of([box], 2.0))
    np.testing.assert_allclose(M_OOo.get_mass(), 2.0)
    np.testing.assert_allclose(M_OOo.get_com(), [1.0, 2.0, 3.0])
    I_cm = M_OOo.Shift(M_OOo.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    np.testing.assert_allclose(
        I_cm, np.diag([2 / 12 * (0.04 + 0.09), 2 / 12 * (0.01 + 0.09), 2 / 12 * (0.01 + 0.04)]), atol=1e-12
    )  # (shifted out to the origin and back: round-off of 2 kg * 14 m^2)
    # Rotating a cylinder by 90 degrees about y swaps its axial moment to x.
    cyl = S.CylinderPrimitive(0.1, 0.5, rpy=(0.0, np.pi / 2, 0.0))
    I_O = spatial_inertia_of(_object_of([cyl], 1.0)).CalcRotationalInertia().CopyToFullMatrix3()
    np.testing.assert_allclose(np.diag(I_O), [0.5 * 0.01, (3 * 0.01 + 0.25) / 12, (3 * 0.01 + 0.25) / 12], rtol=1e-9)
    np.testing.assert_allclose(I_O - np.diag(np.diag(I_O)), 0.0, atol=1e-15)


def test_drake_inertia_spreads_the_mass_by_volume_over_primitives():
    # Two unit spheres of radius 1 and 2: mass splits 1 : 8, com at 8/9 of the way.
    a, b = S.SpherePrimitive(1.0, (0, 0, 0)), S.SpherePrimitive(2.0, (9, 0, 0))
    M_OOo = spatial_inertia_of(_object_of([a, b], 9.0))
    np.testing.assert_allclose(M_OOo.get_com(), [8.0, 0.0, 0.0])
    I_O = M_OOo.CalcRotationalInertia().CopyToFullMatrix3()  # about the origin
    expected_xx = 0.4 * 1 * 1**2 + 0.4 * 8 * 2**2
    np.testing.assert_allclose(I_O[0, 0], expected_xx, rtol=1e-12)
    np.testing.assert_allclose(I_O[1, 1], expected_xx + 8 * 81, rtol=1e-12)


def test_scaled_objects_keep_density_and_inertia_scales_with_the_fifth_power():
    mug = S.make_mug("brown")
    big = S.scale_object(mug, 1.5)
    np.testing.assert_allclose(big.mass, mug.mass * 1.5**3)
    np.testing.assert_allclose(inertia_matrix(big), inertia_matrix(mug) * 1.5**5, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(spatial_inertia_of(big).get_com(), spatial_inertia_of(mug).get_com() * 1.5,
                               atol=1e-12)


def test_primitive_signed_distances():
    box = S.BoxPrimitive((2.0, 2.0, 2.0), rpy=(0.0, 0.0, np.pi / 4))
    np.testing.assert_allclose(box.signed_distance([[0, 0, 0], [0, 0, 3]]), [-1.0, 2.0])
    np.testing.assert_allclose(box.signed_distance([[np.sqrt(2), 0, 0]]), [0.0], atol=1e-12)
    cyl = S.CylinderPrimitive(1.0, 2.0, xyz=(0, 0, 1))
    np.testing.assert_allclose(cyl.signed_distance([[0, 0, 1], [2, 0, 1], [0, 0, 3]]), [-1.0, 1.0, 1.0])
    sph = S.SpherePrimitive(0.5, (1, 0, 0))
    np.testing.assert_allclose(sph.signed_distance([[1, 0, 0], [2, 0, 0]]), [-0.5, 0.5])
    with pytest.raises(ValueError, match="-1"):
        S.BoxPrimitive((1, -1, 1))


def test_every_object_writes_obj_files(tmp_path):
    rng = np.random.default_rng(0)
    objs = [S.make_mug("black_and_white"), S.make_bottle(), S.make_fruit("apple", rng), S.make_clutter(rng, "c/1")]
    for obj in objs:
        paths = obj.write_visual(tmp_path)
        assert paths.obj.is_file() and paths.mtl.is_file()
        assert (paths.texture is not None) == (obj.texture is not None)
        text = paths.obj.read_text()
        assert text.count("\nf ") == len(obj.visual.faces)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
