"""Random non-container distractors (2-12 cm) resting on z = 0."""

from __future__ import annotations

import colorsys

import numpy as np

from drake_objattn.world import mesh as M
from drake_objattn.world import primitives
from drake_objattn.world import profiles as P
from drake_objattn.world.families.base import (
    RGB,
    BoxPrimitive,
    CylinderPrimitive,
    Primitive,
    ProceduralObject,
    SpherePrimitive,
    build,
    rest_on_table,
)
from drake_objattn.world.families.fruit import wave_field
from drake_objattn.world.textures import make_pattern_texture

CLUTTER_KINDS = ("box", "cylinder", "cone", "capsule", "torus", "hex_prism", "wedge", "blob")
#: Kinds only made when asked for by name (a scenario's clutter `variant`);
#: a random draw never picks them, so the scenes of CLUTTER_KINDS stay as
#: they were. product_box: a tall, thin, label-printed box (a cereal or tea
#: carton), the occluder of `eval-proposals --occluders` and
#: `pretrain-proposals --occluders` (random_scenes.SceneSetConfig.occluder_pool).
NAMED_CLUTTER_KINDS = ("product_box",)

# Hue ranges (degrees) typical of fruit peels; blobs avoid them.
_FRUIT_HUES = (0.0, 140.0)


def _random_colour(rng: np.random.Generator, *, avoid_fruit: bool = False) -> RGB:
    if avoid_fruit:
        hue = rng.uniform(175.0, 320.0)
    else:
        hue = rng.uniform(0.0, 360.0)
    sat = rng.uniform(0.35, 0.95)
    val = rng.uniform(0.35, 0.95)
    if rng.uniform() < 0.15 and not avoid_fruit:
        sat = rng.uniform(0.0, 0.1)  # greys
    r, g, b = colorsys.hsv_to_rgb(hue / 360.0, sat, val)
    return (float(r), float(g), float(b))


def make_clutter(rng: np.random.Generator, name: str = "clutter", *, kind: str | None = None) -> ProceduralObject:
    """A random non-container distractor (2-12 cm), resting on z = 0.

    ``kind`` (default: random) is one of :data:`CLUTTER_KINDS`.  No clutter
    object is hollow, and blobs are elongated and never in fruit colours.
    Half of the objects get a random stripes / checker / noise texture.
    """
    if kind is None:
        kind = str(CLUTTER_KINDS[int(rng.integers(len(CLUTTER_KINDS)))])
    if kind not in CLUTTER_KINDS + NAMED_CLUTTER_KINDS:
        raise ValueError(f"clutter kind={kind!r} must be one of "
                         f"{CLUTTER_KINDS + NAMED_CLUTTER_KINDS!r}")
    if kind == "product_box":
        return _product_box(rng, name)
    U = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    collision: list[Primitive]
    info: dict = {"kind": kind}
    if kind == "box":
        size = (U(0.02, 0.12), U(0.02, 0.12), U(0.02, 0.08))
        c = (0.0, 0.0, size[2] / 2)
        mesh = primitives.box(size, center=c)
        collision = [BoxPrimitive(size, c)]
        info["size"] = size
    elif kind == "cylinder":
        r, length = U(0.012, 0.045), U(0.02, 0.12)
        if length <= r:  # squat puck, standing
            mesh = primitives.cylinder(r, length, center=(0, 0, length / 2))
            collision = [CylinderPrimitive(r, length, (0, 0, length / 2))]
            info["orientation"] = "standing"
        else:  # lying on its side along x (a solid rod/can, never a cup)
            rpy = (0.0, np.pi / 2, 0.0)
            mesh = M.transform(primitives.cylinder(r, length), rpy=rpy, xyz=(0, 0, r))
            collision = [CylinderPrimitive(r, length, (0, 0, r), rpy)]
            info["orientation"] = "lying"
        info.update(radius=r, length=length)
    elif kind == "cone":
        r, hgt = U(0.015, 0.05), U(0.03, 0.12)
        mesh = primitives.cone(r, hgt, center=(0, 0, hgt / 2))
        collision = []
        for k in range(3):
            za, zb = hgt * k / 3, hgt * (k + 1) / 3
            rm = r * (1 - 0.5 * (za + zb) / hgt)
            collision.append(CylinderPrimitive(rm, zb - za, (0, 0, 0.5 * (za + zb))))
        info.update(radius=r, height=hgt)
    elif kind == "capsule":
        r, length = U(0.01, 0.03), U(0.01, 0.06)
        rpy = (0.0, np.pi / 2, 0.0)
        mesh = M.transform(primitives.capsule(r, length), rpy=rpy, xyz=(0, 0, r))
        collision = [
            CylinderPrimitive(r, length, (0, 0, r), rpy),
            SpherePrimitive(r, (length / 2, 0, r)),
            SpherePrimitive(r, (-length / 2, 0, r)),
        ]
        info.update(radius=r, length=length)
    elif kind == "torus":
        R = U(0.02, 0.045)
        tube = R * U(0.3, 0.5)
        mesh = M.transform(P.torus_arc(R, tube, major_segments=36, minor_segments=14), xyz=(0, 0, tube))
        n = 12
        chord = 2 * R * np.sin(np.pi / n)
        collision = []
        for k in range(n):
            a = 2 * np.pi * (k + 0.5) / n
            rc = R * np.cos(np.pi / n)
            collision.append(
                CylinderPrimitive(tube, chord + tube * 0.5, (rc * np.cos(a), rc * np.sin(a), tube),
                                  (0.0, np.pi / 2, a + np.pi / 2))
            )
        info.update(major_radius=R, minor_radius=tube)
    elif kind == "hex_prism":
        Rc, hgt = U(0.015, 0.05), U(0.02, 0.08)
        ang = np.arange(6) * np.pi / 3
        mesh = primitives.extrude_polygon(np.stack([Rc * np.cos(ang), Rc * np.sin(ang)], 1), hgt)
        apo = Rc * np.sqrt(3) / 2
        collision = [
            BoxPrimitive((Rc, 2 * apo, hgt), (0, 0, hgt / 2), (0, 0, a)) for a in (0.0, np.pi / 3, 2 * np.pi / 3)
        ]
        info.update(circumradius=Rc, height=hgt)
    elif kind == "wedge":
        length, wid, hgt = U(0.04, 0.12), U(0.02, 0.08), U(0.02, 0.06)
        tri = [(-length / 2, 0.0), (length / 2, 0.0), (-length / 2, hgt)]
        mesh = M.transform(primitives.extrude_polygon(tri, wid), rpy=(np.pi / 2, 0, 0), xyz=(0, wid / 2, 0))
        collision = []
        steps = 4
        for k in range(steps):
            za, zb = hgt * k / steps, hgt * (k + 1) / steps
            xl = length * (1 - 0.5 * (za + zb) / hgt)  # ramp length at mid-slab
            collision.append(BoxPrimitive((xl, wid, zb - za), (-length / 2 + xl / 2, 0, 0.5 * (za + zb))))
        info.update(length=length, width=wid, height=hgt)
    else:  # blob: elongated, lumpy, never fruit-coloured
        c_ax = U(0.01, 0.02)
        a_ax = min(c_ax * U(1.8, 2.8), 0.045)
        b_ax = c_ax * U(1.0, 1.5)
        field = wave_field(rng, 6, 3.0, 0.2)
        mesh = P.uv_sphere(1.0, radii=(a_ax, b_ax, c_ax), n_lat=20, n_lon=32,
                           radial_fn=lambda d: np.clip(field(d)[0], -0.25, 0.25))
        yaw = U(0, np.pi)
        mesh = M.transform(mesh, rpy=(0, 0, yaw))
        mesh, dz = rest_on_table(mesh)
        lo, hi = mesh.bounds
        # Spheres along the long axis, shrinking like the ellipsoid's section.
        axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        collision = []
        for t in np.linspace(-(a_ax - c_ax), a_ax - c_ax, 5):
            r_t = dz * np.sqrt(max(1.0 - (t / a_ax) ** 2, 0.05))
            collision.append(SpherePrimitive(float(r_t), tuple(axis * t + (0.0, 0.0, dz))))
        info.update(radii=(a_ax, b_ax, c_ax), extent=tuple((hi - lo).tolist()))
    rgb = _random_colour(rng, avoid_fruit=(kind == "blob"))
    texture = None
    if kind != "blob" and rng.uniform() < 0.5:
        tkind = ("stripes", "checker", "noise")[int(rng.integers(3))]
        other = _random_colour(rng)
        texture = make_pattern_texture(tkind, [rgb, other], rng, size=(128, 256), aspect=0.5)
        info["texture"] = tkind
    info["rgb"] = rgb
    lo = mesh.vertices[:, 2].min()
    if abs(lo) > 1e-9:
        mesh = M.transform(mesh, xyz=(0, 0, -lo))
    volume = sum(p.volume for p in collision)
    density = U(150.0, 900.0)
    mass = float(np.clip(volume * density, 0.005, 1.0))
    return build(name, "clutter", mesh, (*rgb, 1.0), texture, collision, mass, params=info)



def _product_box(rng: np.random.Generator, name: str) -> ProceduralObject:
    """A carton 8-20 cm wide (x), 3-8 cm deep (y) and 6-26 cm tall, every
    face printed with a random label collage (textures.make_label_texture)."""
    from drake_objattn.world.textures import make_label_texture

    size = (float(rng.uniform(0.08, 0.20)), float(rng.uniform(0.03, 0.08)),
            float(rng.uniform(0.06, 0.26)))
    c = (0.0, 0.0, size[2] / 2)
    rgb = _random_colour(rng)
    texture = make_label_texture(rng, base=rgb, size=(256, 256))
    mass = float(np.clip(size[0] * size[1] * size[2] * rng.uniform(150.0, 400.0), 0.05, 1.0))
    return build(name, "clutter", primitives.box(size, center=c), (*rgb, 1.0), texture,
                 [BoxPrimitive(size, c)], mass,
                 params={"kind": "product_box", "size": size, "rgb": rgb, "texture": "label"})
