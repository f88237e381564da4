"""Mugs and handle-less cups: a revolved wall profile with a rounded rim,
a handle (torus arc or three bars), and thin boxes tiling the wall for
collision so the cavity stays open, ending in a ring of cylinders that is
the rim's rounded lip.  Handles point along +x."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import trimesh

from drake_objattn.world import mesh as M
from drake_objattn.world import primitives
from drake_objattn.world import profiles as P
from drake_objattn.world.families.base import (
    RGB,
    RGBA,
    BoxPrimitive,
    CylinderPrimitive,
    Primitive,
    ProceduralObject,
    build,
)
from drake_objattn.world.textures import TEXTURE_KINDS, make_pattern_texture


def ring_of_boxes(
    *,
    r_outer_a: float,
    z_a: float,
    r_outer_b: float,
    z_b: float,
    thickness: float,
    count: int,
    extend: float = 0.0,
) -> list[BoxPrimitive]:
    """Thin boxes tiling a (possibly conical) wall between two outer-surface points.

    The wall's outer surface goes from radius ``r_outer_a`` at height ``z_a`` to
    ``r_outer_b`` at ``z_b``; boxes are ``thickness`` thick, inward of it.  Their
    tangential width covers the outer circumference so there are no gaps.
    ``extend`` lengthens each box at both ends (to overlap adjacent bands).
    """
    dr, dz = r_outer_b - r_outer_a, z_b - z_a
    length = float(np.hypot(dr, dz))
    if length <= 0:
        raise ValueError("wall band has zero length")
    n_r, n_z = dz / length, -dr / length  # outward normal in (r, z)
    r_c = 0.5 * (r_outer_a + r_outer_b) - 0.5 * thickness * n_r
    z_c = 0.5 * (z_a + z_b) - 0.5 * thickness * n_z
    pitch = float(np.arctan2(dr, dz))
    width = 2.0 * max(r_outer_a, r_outer_b) * np.tan(np.pi / count) * 1.04
    out = []
    for k in range(count):
        th = 2 * np.pi * k / count
        out.append(
            BoxPrimitive(
                size=(thickness, width, length + 2 * extend),
                xyz=(r_c * np.cos(th), r_c * np.sin(th), z_c),
                rpy=(0.0, pitch, th),
            )
        )
    return out


def rounded_rim(*, r_outer: float, z_centre: float, thickness: float, count: int
                 ) -> list[CylinderPrimitive]:
    """The rounded lip of a wall ``thickness`` thick whose outer surface is at
    radius ``r_outer`` where the lip's half-round starts (height
    ``z_centre``): ``count`` cylinders of radius thickness / 2 along the
    rim's circle, as long as the wall boxes of ring_of_boxes are wide.

    Flat box tops there instead, tilted inwards with a tapered wall, sent
    almonds that hit the rim into the cup: dropped over a tall mug, its preset
    caught 5.6 of 8 and the same mug as a mesh (whose lip is round) 4.0-4.6;
    with this lip the preset catches 4.9
    (benchmarks/mesh_vs_preset_mug.py --drops 10)."""
    r_c = r_outer - 0.5 * thickness
    length = 2.0 * r_outer * np.tan(np.pi / count) * 1.04
    out = []
    for k in range(count):
        th = 2 * np.pi * k / count
        out.append(CylinderPrimitive(radius=0.5 * thickness, length=length,
                                     xyz=(r_c * np.cos(th), r_c * np.sin(th), z_centre),
                                     rpy=(np.pi / 2, 0.0, th)))
    return out


def _chain_cylinders(points: np.ndarray, radius: float) -> list[CylinderPrimitive]:
    """Cylinders along consecutive points of a polyline in the xz plane.

    Interior joints are overlapped by ``radius / 2``; the two ends are not
    extended (so they stay where the polyline ends, e.g. inside a mug wall).
    """
    out = []
    n = len(points) - 1
    for k, (p0, p1) in enumerate(zip(points[:-1], points[1:], strict=True)):
        d = p1 - p0
        length = float(np.linalg.norm(d))
        u = d / length
        ext0 = 0.5 * radius if k > 0 else 0.0
        ext1 = 0.5 * radius if k < n - 1 else 0.0
        a, b = p0 - ext0 * u, p1 + ext1 * u
        pitch = float(np.arctan2(d[0], d[2]))
        out.append(
            CylinderPrimitive(
                radius=radius, length=length + ext0 + ext1, xyz=tuple((a + b) / 2), rpy=(0.0, pitch, 0.0)
            )
        )
    return out


HANDLE_KINDS = ("round", "square", "none")


@dataclass(frozen=True)
class MugParams:
    """Shape and appearance of a mug (or, with ``handle="none"``, a cup).

    Lengths in metres.  ``body_radius`` is the outer radius at the bottom;
    the outer radius at the top is ``body_radius * taper``.  ``wall`` is the
    (horizontal) wall thickness and ``base`` the bottom thickness.  The
    handle is centred at ``handle_height`` (fraction of ``height``) on the +x
    side; ``handle_size`` is its vertical extent and ``handle_thickness`` the
    diameter of its bar.  ``texture`` (if any) is drawn on the outer wall with
    ``texture_colors`` (RGB floats); otherwise the mug is plain ``rgba``.
    """

    body_radius: float = 0.04
    height: float = 0.095
    wall: float = 0.005
    base: float = 0.008
    taper: float = 1.0
    handle: str = "round"
    handle_size: float = 0.055
    handle_thickness: float = 0.011
    handle_height: float = 0.52
    rgba: RGBA = (0.45, 0.27, 0.13, 1.0)
    texture: str | None = None
    texture_colors: tuple[RGB, ...] = ((1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    mass: float = 0.32
    segments: int = 48

    def validate(self) -> None:
        """Raise ValueError on inconsistent parameters."""
        r, h = self.body_radius, self.height
        if not 0.01 <= r <= 0.2:
            raise ValueError(f"body_radius={r!r} must be in [0.01, 0.2] m")
        if not 0.01 <= h <= 0.4:
            raise ValueError(f"height={h!r} must be in [0.01, 0.4] m")
        if not 0.3 <= self.taper <= 2.0:
            raise ValueError(f"taper={self.taper!r} must be in [0.3, 2.0]")
        r_min = min(r, r * self.taper)
        if not 0 < self.wall < 0.5 * r_min:
            raise ValueError(f"wall={self.wall!r} must be in (0, {0.5 * r_min!r}) for radius {r_min!r}")
        if not 0 < self.base < 0.5 * h:
            raise ValueError(f"base={self.base!r} must be in (0, height/2={0.5 * h!r})")
        if self.handle not in HANDLE_KINDS:
            raise ValueError(f"handle={self.handle!r} must be one of {HANDLE_KINDS!r}")
        if self.handle != "none":
            if not 0 < self.handle_size < h:
                raise ValueError(f"handle_size={self.handle_size!r} must be in (0, height={h!r})")
            if not 0 < self.handle_thickness < 0.4 * self.handle_size:
                raise ValueError(
                    f"handle_thickness={self.handle_thickness!r} must be < 0.4 * handle_size"
                )
            half = 0.5 * self.handle_size / h
            if not half <= self.handle_height <= 1 - half:
                raise ValueError(
                    f"handle_height={self.handle_height!r} puts the handle outside the body"
                )
        if self.texture is not None and self.texture not in TEXTURE_KINDS:
            raise ValueError(f"texture={self.texture!r} must be None or one of {TEXTURE_KINDS!r}")
        if self.mass <= 0:
            raise ValueError(f"mass={self.mass!r} must be positive")
        if len(self.rgba) != 4:
            raise ValueError(f"rgba={self.rgba!r} must have 4 entries")


MUG_PRESETS: dict[str, MugParams] = {
    "brown": MugParams(),
    "pink": MugParams(rgba=(0.93, 0.55, 0.68, 1.0), body_radius=0.041, height=0.094),
    "white": MugParams(rgba=(0.93, 0.93, 0.91, 1.0), body_radius=0.040, height=0.097),
    "blue": MugParams(rgba=(0.15, 0.3, 0.75, 1.0), body_radius=0.039, height=0.096, taper=1.05),
    "black_and_white": MugParams(
        rgba=(1.0, 1.0, 1.0, 1.0),
        texture="checker",
        texture_colors=((0.95, 0.95, 0.95), (0.05, 0.05, 0.05)),
    ),
    "tall_green": MugParams(
        body_radius=0.036,
        height=0.125,
        taper=0.82,
        handle="square",
        handle_size=0.065,
        handle_thickness=0.01,
        rgba=(0.2, 0.55, 0.25, 1.0),
        mass=0.36,
    ),
    "short_red": MugParams(
        body_radius=0.05,
        height=0.065,
        wall=0.006,
        handle_size=0.042,
        handle_thickness=0.01,
        handle_height=0.5,
        rgba=(0.8, 0.1, 0.1, 1.0),
        mass=0.3,
    ),
}

CUP_PRESETS: dict[str, MugParams] = {
    "orange_cup": MugParams(
        body_radius=0.03, height=0.10, taper=1.3, wall=0.003, base=0.006, handle="none",
        rgba=(0.95, 0.5, 0.1, 1.0), mass=0.12,
    ),
    "green_cup": MugParams(
        body_radius=0.028, height=0.085, taper=1.4, wall=0.003, base=0.006, handle="none",
        rgba=(0.3, 0.75, 0.3, 1.0), mass=0.1,
    ),
    "purple_cup": MugParams(
        body_radius=0.033, height=0.11, taper=1.2, wall=0.003, base=0.006, handle="none",
        rgba=(0.5, 0.2, 0.65, 1.0), mass=0.14,
    ),
}

# Texture v-layout of a vessel: [0, V_WALL0) bottom, [V_WALL0, V_WALL1] outer wall,
# (V_WALL1, 1] rim + inside.  Only the outer wall gets the pattern.
_V_WALL0, _V_WALL1 = 0.1, 0.9


def _vessel_profile(p: MugParams) -> tuple[np.ndarray, np.ndarray]:
    """(r, z) profile and v texture coordinates of a vessel with a rounded rim."""
    r0, r1, h, w, b = p.body_radius, p.body_radius * p.taper, p.height, p.wall, p.base
    half = w / 2
    z_rim = h - half
    r_at = lambda z: r0 + (r1 - r0) * z / h  # noqa: E731  outer radius at z
    pts: list[tuple[float, float]] = [(0.0, 0.0), (r0 * 0.96, 0.0), (r0, 0.0025 * (h / 0.1))]
    vs = [0.0, 0.08, _V_WALL0]
    pts.append((r_at(z_rim), z_rim))
    vs.append(_V_WALL1)
    c = np.array([r_at(z_rim) - half, z_rim])
    for a in np.linspace(0, np.pi, 7)[1:-1]:
        pts.append((c[0] + half * np.cos(a), c[1] + half * np.sin(a)))
        vs.append(_V_WALL1 + 0.02 * a / np.pi)
    pts.append((r_at(z_rim) - w, z_rim))
    vs.append(0.92)
    pts.append((r_at(b) - w, b))
    vs.append(0.99)
    pts.append((0.0, b))
    vs.append(1.0)
    return np.asarray(pts), np.asarray(vs)


def _vessel_texture(p: MugParams, rng: np.random.Generator) -> np.ndarray | None:
    if p.texture is None:
        return None
    circumference = 2 * np.pi * p.body_radius * (1 + p.taper) / 2
    return make_pattern_texture(
        p.texture,
        p.texture_colors,
        rng,
        size=(256, 512),
        aspect=p.height / circumference,
        band=(_V_WALL0, _V_WALL1),
    )


def _mug_handle(p: MugParams) -> tuple[trimesh.Trimesh | None, list[Primitive]]:
    """Handle mesh (uvs in the plain band) and collision primitives, on +x."""
    if p.handle == "none":
        return None, []
    r0, r1, h = p.body_radius, p.body_radius * p.taper, p.height
    zc = p.handle_height * h
    r_wall = r0 + (r1 - r0) * zc / h
    t = p.handle_thickness
    plain_uv = (0.5, 0.5 * (_V_WALL1 + 1.0))
    if p.handle == "round":
        R = 0.5 * p.handle_size - 0.5 * t
        phi0 = np.deg2rad(115.0)
        pen = 0.5 * p.wall  # handle ends sit in the middle of the wall
        xc = r_wall - pen - R * np.cos(phi0)
        arc = P.torus_arc(R, 0.5 * t, arc_start=-phi0, arc_end=phi0, major_segments=28, minor_segments=12)
        mesh = M.transform(arc, rpy=(np.pi / 2, 0.0, 0.0), xyz=(xc, 0.0, zc))
        ang = np.linspace(-phi0, phi0, 7)
        pts = np.stack([xc + R * np.cos(ang), np.zeros_like(ang), zc + R * np.sin(ang)], 1)
        prims: list[Primitive] = list(_chain_cylinders(pts, 0.5 * t))
    else:  # square
        hs = p.handle_size
        x_out = r_wall + 0.55 * hs
        parts = []
        for z_bar in (zc + hs / 2 - t / 2, zc - hs / 2 + t / 2):
            # Start each bar half-way into the wall at its own height.
            x_in = r0 + (r1 - r0) * z_bar / h - 0.5 * p.wall
            parts.append(((x_out - x_in, t, t), ((x_in + x_out) / 2, 0.0, z_bar)))
        parts.append(((t, t, hs), (x_out - t / 2, 0.0, zc)))
        mesh = M.merge([primitives.box(s, center=c) for s, c in parts])
        prims = [BoxPrimitive(size=s, xyz=c) for s, c in parts]
    return M.set_uvs(mesh, plain_uv), prims


#: Every SUPPORT_STRIDE-th box of a vessel's wall (with the base cylinder)
#: takes the table's contact; the boxes between are filtered against the
#: table (ProceduralObject.params["off_table"], world/scene.py). A vessel
#: standing on the table touched it with the cylinder and all 24 wall boxes:
#: 25 of the 36 point contacts of a pour's step, all on one flat face; with 7
#: the plant's step takes 8 % fewer instructions (more while the contact
#: solver iterated more) and the pour's outcomes are unchanged
#: (benchmarks/plant_instructions.py, docs/speed.md). The wall keeps
#: every box for everything else (almonds, arm, bottle).
SUPPORT_STRIDE = 4


def _make_vessel(p: MugParams, name: str, family: str, rng: np.random.Generator) -> ProceduralObject:
    p.validate()
    prof, vs = _vessel_profile(p)
    body = P.revolve_profile(prof, segments=p.segments, v_coords=vs, crease_deg=50.0)
    r0, r1 = p.body_radius, p.body_radius * p.taper
    count = 24 if max(r0, r1) > 0.03 else 20
    collision: list[Primitive] = [
        CylinderPrimitive(radius=r0 - 0.5 * p.wall, length=p.base, xyz=(0, 0, p.base / 2))
    ]
    # The wall up to where the visual's half-round lip starts, then the lip.
    z_lip = p.height - 0.5 * p.wall
    r_lip = r0 + (r1 - r0) * z_lip / p.height
    collision += ring_of_boxes(
        r_outer_a=r0, z_a=0.0, r_outer_b=r_lip, z_b=z_lip, thickness=p.wall, count=count
    )
    collision += rounded_rim(r_outer=r_lip, z_centre=z_lip, thickness=p.wall, count=count)
    handle_mesh, handle_prims = _mug_handle(p)
    visual = body if handle_mesh is None else M.merge([body, handle_mesh])
    collision += handle_prims
    texture = _vessel_texture(p, rng)
    params = {
        "body_radius": p.body_radius,
        "top_radius": r1,
        "height": p.height,
        "wall": p.wall,
        "base": p.base,
        "inner_radius": r0 - p.wall,
        "handle": p.handle,
        # Indices into `collision` of the wall boxes that never take the
        # table's contact (the base cylinder is index 0, the wall boxes 1..count).
        "off_table": tuple(1 + k for k in range(count) if k % SUPPORT_STRIDE),
    }
    frames = {"opening": (0.0, 0.0, p.height), "cavity_bottom": (0.0, 0.0, p.base)}
    return build(name, family, visual, p.rgba, texture, collision, p.mass, frames=frames, params=params)


def make_mug(
    params: MugParams | str = "brown", name: str | None = None, *, rng: np.random.Generator | None = None
) -> ProceduralObject:
    """A mug open at the top, handle on +x.

    Args:
        params: a :class:`MugParams` or the key of a :data:`MUG_PRESETS` entry.
        name: object name (default: the preset key, or ``"mug"``).
        rng: randomness for the texture (default: a fixed seed).
    """
    if isinstance(params, str):
        if params not in MUG_PRESETS:
            raise ValueError(f"unknown mug preset {params!r}; choose from {sorted(MUG_PRESETS)!r}")
        name = name or f"mug_{params}"
        params = MUG_PRESETS[params]
    rng = np.random.default_rng(0) if rng is None else rng
    return _make_vessel(params, name or "mug", "mug", rng)


def make_cup(
    params: MugParams | str = "orange_cup",
    name: str | None = None,
    *,
    rng: np.random.Generator | None = None,
) -> ProceduralObject:
    """A handle-less tumbler (distractor), open at the top.

    ``params`` is a :class:`MugParams` (its handle is ignored) or a key of
    :data:`CUP_PRESETS`.
    """
    if isinstance(params, str):
        if params not in CUP_PRESETS:
            raise ValueError(f"unknown cup preset {params!r}; choose from {sorted(CUP_PRESETS)!r}")
        name = name or params
        params = CUP_PRESETS[params]
    rng = np.random.default_rng(0) if rng is None else rng
    return _make_vessel(replace(params, handle="none"), name or "cup", "cup", rng)

