"""Any container mesh can be the pour target: its cavity (world/container.py)
counts almonds as the preset mugs' cylinder does, and a procedural mug
exported as a mesh (collision: CoACD parts) catches the same almonds as the
preset (collision: boxes)."""

import numpy as np
import pytest
import trimesh

from drake_objattn.scenario import ScenarioError, load_scenario
from drake_objattn.tasks.pour.almond_drop import drop_almonds
from drake_objattn.tasks.pour.conditions import condition_scenario, target_container
from drake_objattn.world import shapes
from drake_objattn.world.container import RIM_TOLERANCE, ContainerCavity
from drake_objattn.world.objects import write_object_mesh

ALMOND_R = 0.006


def _preset_contains(mug, p):
    rim = mug.visual.bounds[1][2]
    return ((np.hypot(p[:, 0], p[:, 1]) < mug.inner_radius)
            & (mug.floor_z - 0.005 < p[:, 2]) & (p[:, 2] < rim + 0.01))


@pytest.mark.parametrize("variant", ["brown", "tall_green", "short_red"])
def test_cavity_agrees_with_the_preset_cylinder_wherever_an_almond_centre_can_be(variant):
    """Points an almond's centre can reach (a radius clear of the walls and
    floor, or far outside) are classified alike by the geometry and by the
    preset's cylinder; the handle loop and the space over the rim are out."""
    mug = shapes.make_mug(variant)
    cavity = ContainerCavity.from_mesh(mug.visual, name=variant)
    p = mug.params
    rim = mug.visual.bounds[1][2]
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.09, -0.09, -0.01], [0.09, 0.09, rim + 0.03], size=(4000, 3))
    r = np.hypot(pts[:, 0], pts[:, 1])
    inner_min = min(p["inner_radius"], p["top_radius"] - p["wall"])
    clear_inside = (r < inner_min - ALMOND_R) & (pts[:, 2] > p["base"] + ALMOND_R)
    clear_outside = r > max(p["body_radius"], p["top_radius"]) + ALMOND_R
    clear_above = pts[:, 2] > rim + RIM_TOLERANCE + 0.001
    keep = clear_inside | clear_outside | clear_above
    got, want = cavity.contains(pts[keep]), _preset_contains(mug, pts[keep])
    np.testing.assert_array_equal(got, want)
    assert got.sum() > 50 and (~got).sum() > 50  # both classes well represented
    # The handle's loop (on +x, at the handle's height) is outside.
    handle_z = mug.params["height"] * 0.52
    loop = np.array([[p["body_radius"] + 0.012, 0.0, handle_z]])
    assert not cavity.contains(loop).any()
    # Up to 1 cm over the rim counts, as for the preset; more does not.
    axis = np.array([[0, 0, rim + RIM_TOLERANCE - 0.001], [0, 0, rim + RIM_TOLERANCE + 0.001]])
    np.testing.assert_array_equal(cavity.contains(axis), [True, False])


def test_a_solid_is_no_container():
    with pytest.raises(ValueError, match="box.*container: true, but no point of it"):
        ContainerCavity.from_mesh(trimesh.creation.box((0.1, 0.1, 0.1)), name="box")


def test_an_open_tray_is_a_container_and_its_wall_is_not_cavity():
    tray = _tray(0.1, 0.06, 0.01)
    cavity = ContainerCavity.from_mesh(tray, name="tray")
    assert cavity.closed
    pts = np.array([[0, 0, 0.02],  # inside
                    [0.03, 0.03, 0.05],  # inside, near a corner
                    [0.045, 0.0, 0.03],  # in the wall
                    [0.0, 0.0, 0.005],  # in the floor
                    [0.08, 0.0, 0.02]])  # outside
    np.testing.assert_array_equal(cavity.contains(pts), [True, True, False, False, False])


def _tray(size, height, wall):
    """A closed square tray (open top, wall thickness `wall`) as a trimesh."""
    a, b = size / 2, size / 2 - wall
    rings = [(a, 0.0), (a, height), (b, height), (b, wall)]
    corners = [(1, 1), (-1, 1), (-1, -1), (1, -1)]
    vertices = [[sx * r, sy * r, z] for r, z in rings for sx, sy in corners]
    vertices += [[0, 0, 0], [0, 0, wall]]
    faces = []
    for k in range(3):  # outer wall, rim, inner wall
        for i in range(4):
            j = (i + 1) % 4
            p, q, r, s = 4 * k + i, 4 * k + j, 4 * (k + 1) + j, 4 * (k + 1) + i
            faces += [[p, q, r], [p, r, s]]
    for i in range(4):  # bottom (outer) and inner floor fans
        j = (i + 1) % 4
        faces += [[16, j, i], [17, 12 + i, 12 + j]]
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    trimesh.repair.fix_normals(mesh)
    return mesh


def _mug_scene(variant, as_mesh):
    mug = shapes.make_mug(variant)
    if as_mesh:
        obj = (f"{{name: mug, kind: mesh, role: target, xy_yaw: [0.75, -0.1, 20], mesh: "
               f"{{path: {write_object_mesh(mug)}, container: true, mass: {mug.mass}}}}}")
    else:
        obj = f"{{name: mug, kind: mug, variant: {variant}, xy_yaw: [0.75, -0.1, 20]}}"
    return load_scenario(text=f"held: {{kind: none}}\nobjects:\n  - {obj}\n"), mug


def _drop_points(mug):
    """Five drops well inside (apart, so they land on the floor, not on each
    other), two on the table beside the mug, one onto the wall's top."""
    p, rim = mug.params, mug.visual.bounds[1][2]
    inner = min(p["inner_radius"], p["top_radius"] - p["wall"]) - ALMOND_R - 0.002
    pts = [[0.0, 0.0, rim + 0.01]]
    pts += [[inner * np.cos(a), inner * np.sin(a), rim + 0.015] for a in (0.6, 2.2, 3.8, 5.4)]
    outside = max(p["body_radius"], p["top_radius"]) + 0.03
    pts += [[-outside, 0.0, 0.02], [0.0, outside, 0.02]]
    wall = p["top_radius"] - p["wall"] / 2
    pts += [[0.0, -wall, rim + 0.01]]
    return np.array(pts)


@pytest.mark.parametrize("variant", ["brown", "pink", "tall_green"])
def test_an_exported_mug_catches_the_almonds_the_preset_catches(variant):
    """The issue's test: the procedural mug written as OBJ and loaded as
    `kind: mesh, container: true` counts within one almond of the preset.
    Measured: equal counts for both mugs (7 inside, 1 bounced out; the wall
    drop may go either way with other collision pieces)."""
    counts, shifts = {}, {}
    for as_mesh in (False, True):
        scenario, mug = _mug_scene(variant, as_mesh)
        out = drop_almonds(scenario, target="mug", drops_M=_drop_points(mug), duration=0.8)
        counts[as_mesh], shifts[as_mesh] = out["in_cavity"], out["target_shift"]
    preset, mesh = counts[False], counts[True]
    np.testing.assert_array_equal(preset[:7], [True] * 5 + [False] * 2)
    np.testing.assert_array_equal(mesh[:7], [True] * 5 + [False] * 2)
    assert abs(int(preset.sum()) - int(mesh.sum())) <= 1, (preset, mesh)
    assert shifts[True] < 0.002 and shifts[False] < 0.002, shifts  # neither mug walks


def test_a_mesh_pour_target_must_be_a_container(tmp_path):
    path = write_object_mesh(shapes.make_mug("brown"))
    text = ("objects:\n  - {name: mug, kind: mesh, role: target, mesh: {path: %s%s}}\n")
    with pytest.raises(ScenarioError, match=r"objects\[0\]\.mesh\.container: a mesh pour "
                                            r"target must hold things"):
        load_scenario(text=text % (path, ""))
    scenario = load_scenario(text=text % (path, ", container: true"))
    assert target_container(scenario).name == "mug"
    moved = condition_scenario(scenario, (0.7, -0.1, 30.0))
    assert target_container(moved).xy_yaw == [0.7, -0.1, 30.0]
    with pytest.raises(ValueError, match="'mug' is a mesh, not a mug: mug preset 'pink'"):
        condition_scenario(scenario, (0.7, -0.1, 30.0), mug_variant="pink")
    with pytest.raises(ScenarioError,
                       match=r"objects\[0\]\.mesh: a mesh block on kind 'mug' would be ignored"):
        load_scenario(text="objects:\n  - {name: m, kind: mug, variant: brown, "
                           "mesh: {path: x.obj}}\n")
