"""Procedural object families: mugs, cups, bottles, fruit, dustpan, sweeper, clutter.

Pure numpy (no pydrake).  Every object is a :class:`ProceduralObject` holding a
visual :class:`~drake_objattn.world.mesh.TriMesh` (+ colour / texture), a list
of collision primitives, and mass properties.

Object frame convention: origin at the centre of the object's base, +z up,
the object resting on the plane z = 0 (fruit rests on its lowest point).
Concave objects (mug, cup, bottle, dustpan) use many thin primitives so that
their cavities stay open in the simulator (which would otherwise take convex
hulls).  Handles of mugs point along +x; the dustpan's open edge faces +x.

All randomness comes from an explicit ``numpy.random.Generator``; functions
that take an optional ``rng`` default to a fixed seed, so results are always
reproducible.
"""

from __future__ import annotations

import colorsys
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from drake_objattn.world import mesh as M
from drake_objattn.world.mesh import TriMesh

__all__ = [
    "FAMILIES",
    "BoxPrimitive",
    "CylinderPrimitive",
    "SpherePrimitive",
    "Primitive",
    "ProceduralObject",
    "mass_properties",
    "make_pattern_texture",
    "MugParams",
    "MUG_PRESETS",
    "CUP_PRESETS",
    "make_mug",
    "make_cup",
    "BottleParams",
    "make_bottle",
    "mouth_position",
    "make_almond",
    "FRUIT_KINDS",
    "make_fruit",
    "make_dustpan",
    "make_sweeper",
    "CLUTTER_KINDS",
    "make_clutter",
]

FAMILIES = ("mug", "cup", "bottle", "fruit", "dustpan", "sweeper", "clutter")

RGB = tuple[float, float, float]
RGBA = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


# --------------------------------------------------------------------------
# Collision primitives
# --------------------------------------------------------------------------


def _vec3(x: Sequence[float], what: str) -> Vec3:
    a = np.asarray(x, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}={x!r} must be 3 finite numbers")
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class BoxPrimitive:
    """Box of full extents ``size`` centred at ``xyz`` rotated by ``rpy``."""

    size: Vec3
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", _vec3(self.size, "size"))
        object.__setattr__(self, "xyz", _vec3(self.xyz, "xyz"))
        object.__setattr__(self, "rpy", _vec3(self.rpy, "rpy"))
        if min(self.size) <= 0:
            raise ValueError(f"box size={self.size!r} must be positive")

    @property
    def volume(self) -> float:
        """Volume in m^3."""
        return float(np.prod(self.size))

    def local_inertia(self, mass: float) -> np.ndarray:
        """3x3 inertia about the centre, in the primitive's own frame."""
        x, y, z = self.size
        return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (negative inside) from (N, 3) points (object frame)."""
        p = _to_local(points, self.xyz, self.rpy)
        q = np.abs(p) - np.asarray(self.size) / 2
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside


@dataclass(frozen=True)
class CylinderPrimitive:
    """Solid cylinder, axis along its local z, centred at ``xyz``, rotated by ``rpy``."""

    radius: float
    length: float
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "xyz", _vec3(self.xyz, "xyz"))
        object.__setattr__(self, "rpy", _vec3(self.rpy, "rpy"))
        if self.radius <= 0 or self.length <= 0:
            raise ValueError(
                f"cylinder radius={self.radius!r} and length={self.length!r} must be positive"
            )

    @property
    def volume(self) -> float:
        """Volume in m^3."""
        return float(np.pi * self.radius**2 * self.length)

    def local_inertia(self, mass: float) -> np.ndarray:
        """3x3 inertia about the centre, in the primitive's own frame."""
        r, h = self.radius, self.length
        ixx = mass * (3 * r * r + h * h) / 12.0
        return np.diag([ixx, ixx, mass * r * r / 2.0])

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (negative inside) from (N, 3) points (object frame)."""
        p = _to_local(points, self.xyz, self.rpy)
        d = np.stack(
            [np.linalg.norm(p[:, :2], axis=1) - self.radius, np.abs(p[:, 2]) - self.length / 2], 1
        )
        return np.minimum(d.max(axis=1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=1)


@dataclass(frozen=True)
class SpherePrimitive:
    """Sphere of ``radius`` centred at ``xyz``."""

    radius: float
    xyz: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "xyz", _vec3(self.xyz, "xyz"))
        if self.radius <= 0:
            raise ValueError(f"sphere radius={self.radius!r} must be positive")

    @property
    def rpy(self) -> Vec3:
        """Always zero (spheres are rotation invariant)."""
        return (0.0, 0.0, 0.0)

    @property
    def volume(self) -> float:
        """Volume in m^3."""
        return float(4.0 / 3.0 * np.pi * self.radius**3)

    def local_inertia(self, mass: float) -> np.ndarray:
        """3x3 inertia about the centre."""
        return np.eye(3) * 0.4 * mass * self.radius**2

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (negative inside) from (N, 3) points (object frame)."""
        p = np.atleast_2d(np.asarray(points, dtype=np.float64)) - np.asarray(self.xyz)
        return np.linalg.norm(p, axis=1) - self.radius


Primitive = BoxPrimitive | CylinderPrimitive | SpherePrimitive


def _to_local(points: np.ndarray, xyz: Vec3, rpy: Vec3) -> np.ndarray:
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    R = M.rpy_to_matrix(rpy)
    return (p - np.asarray(xyz)) @ R  # == R.T @ (p - xyz) row-wise


def mass_properties(
    primitives: Sequence[Primitive], mass: float
) -> tuple[Vec3, tuple[float, float, float, float, float, float]]:
    """COM and inertia of ``mass`` spread uniformly over the primitives' volume.

    Overlaps are counted twice (a fine approximation).  Returns
    ``(com_xyz, (ixx, iyy, izz, ixy, ixz, iyz))`` with the inertia about the
    COM in the object frame -- physically valid by construction.
    """
    if mass <= 0:
        raise ValueError(f"mass={mass!r} must be positive")
    if not primitives:
        raise ValueError("need at least one primitive")
    vols = np.array([p.volume for p in primitives])
    masses = mass * vols / vols.sum()
    centres = np.array([p.xyz for p in primitives])
    com = (masses[:, None] * centres).sum(0) / mass
    inertia = np.zeros((3, 3))
    for prim, m, c in zip(primitives, masses, centres, strict=True):
        R = M.rpy_to_matrix(prim.rpy)
        d = c - com
        inertia += R @ prim.local_inertia(m) @ R.T + m * (d @ d * np.eye(3) - np.outer(d, d))
    inertia = 0.5 * (inertia + inertia.T)
    return (
        (float(com[0]), float(com[1]), float(com[2])),
        (
            float(inertia[0, 0]),
            float(inertia[1, 1]),
            float(inertia[2, 2]),
            float(inertia[0, 1]),
            float(inertia[0, 2]),
            float(inertia[1, 2]),
        ),
    )


# --------------------------------------------------------------------------
# The object container
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ProceduralObject:
    """A generated object, ready to be written out and added to a plant.

    Attributes:
        name: unique-ish identifier (also used as the OBJ file stem).
        family: one of :data:`FAMILIES`.
        visual: render mesh in the object frame.
        rgba: base colour (also the MTL Kd when there is no texture).
        texture: (H, W, 3) uint8 RGB image mapped through ``visual.uvs``, or None.
        collision: primitives in the object frame.
        mass: kg.
        com: centre of mass in the object frame.
        inertia: (ixx, iyy, izz, ixy, ixz, iyz) about the COM, object-frame axes.
        frames: named points in the object frame (e.g. ``"mouth"`` of a bottle).
        params: free-form metadata (kind, dimensions, ...).
    """

    name: str
    family: str
    visual: TriMesh
    rgba: RGBA
    texture: np.ndarray | None
    collision: list[Primitive]
    mass: float
    com: Vec3
    inertia: tuple[float, float, float, float, float, float]
    frames: dict[str, Vec3] = field(default_factory=dict)
    params: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"family={self.family!r} must be one of {FAMILIES!r}")
        if self.mass <= 0:
            raise ValueError(f"mass={self.mass!r} must be positive")
        if self.texture is not None:
            t = np.asarray(self.texture)
            if t.ndim != 3 or t.shape[2] != 3 or t.dtype != np.uint8:
                raise ValueError(f"texture must be (H, W, 3) uint8, got {t.shape} {t.dtype}")
            if self.visual.uvs is None:
                raise ValueError("texture given but visual mesh has no uvs")

    @property
    def mouth_xyz(self) -> Vec3:
        """Mouth centre (bottles) in the object frame; ValueError if there is none."""
        if "mouth" not in self.frames:
            raise ValueError(f"object {self.name!r} (family {self.family!r}) has no 'mouth' frame")
        return self.frames["mouth"]

    @property
    def inner_radius(self) -> float:
        """Inner radius of a vessel's cavity just above its floor (mug, cup, bottle)."""
        if "inner_radius" not in self.params:
            raise ValueError(f"object {self.name!r} (family {self.family!r}) has no cavity")
        return float(self.params["inner_radius"])

    @property
    def floor_z(self) -> float:
        """Height of a vessel's inner floor in the object frame (mug, cup, bottle)."""
        if "cavity_bottom" not in self.frames:
            raise ValueError(f"object {self.name!r} (family {self.family!r}) has no cavity")
        return float(self.frames["cavity_bottom"][2])

    def write_visual(self, directory: str | Path) -> M.ObjPaths:
        """Write ``<directory>/<safe name>.obj`` (+ .mtl, + .png if textured)."""
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", self.name) or "object"
        return M.write_obj(
            self.visual, Path(directory) / f"{stem}.obj", texture=self.texture, rgba=self.rgba
        )


def _build(
    name: str,
    family: str,
    visual: TriMesh,
    rgba: Sequence[float],
    texture: np.ndarray | None,
    collision: list[Primitive],
    mass: float,
    *,
    frames: dict[str, Vec3] | None = None,
    params: dict | None = None,
) -> ProceduralObject:
    com, inertia = mass_properties(collision, mass)
    return ProceduralObject(
        name=name,
        family=family,
        visual=visual,
        rgba=tuple(float(c) for c in rgba),  # type: ignore[arg-type]
        texture=texture,
        collision=list(collision),
        mass=float(mass),
        com=com,
        inertia=inertia,
        frames=dict(frames or {}),
        params=dict(params or {}),
    )


# --------------------------------------------------------------------------
# Procedural textures
# --------------------------------------------------------------------------


def _value_noise(
    rng: np.random.Generator,
    shape: tuple[int, int],
    cells: tuple[int, int],
    *,
    octaves: int = 3,
    persistence: float = 0.5,
) -> np.ndarray:
    """Smooth value noise in [0, 1], periodic along the columns (u wraps)."""
    h, w = shape
    out = np.zeros((h, w))
    amp, total = 1.0, 0.0
    cy, cx = cells
    for _ in range(octaves):
        grid = rng.random((cy + 1, cx))
        y = np.linspace(0, cy, h, endpoint=True)
        x = np.linspace(0, cx, w, endpoint=False)
        y0 = np.clip(np.floor(y).astype(int), 0, cy - 1)
        x0 = np.floor(x).astype(int) % cx
        fy = y - y0
        fx = x - np.floor(x)
        sy = fy * fy * (3 - 2 * fy)
        sx = fx * fx * (3 - 2 * fx)
        x1 = (x0 + 1) % cx
        g00 = grid[y0][:, x0]
        g01 = grid[y0][:, x1]
        g10 = grid[y0 + 1][:, x0]
        g11 = grid[y0 + 1][:, x1]
        top = g00 + (g01 - g00) * sx
        bot = g10 + (g11 - g10) * sx
        out += amp * (top + (bot - top) * sy[:, None])
        total += amp
        amp *= persistence
        cy, cx = cy * 2, cx * 2
    out /= total
    lo, hi = out.min(), out.max()
    return (out - lo) / max(hi - lo, 1e-12)


def _to_uint8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)


def _rows_for_band(h: int, band: tuple[float, float]) -> tuple[int, int]:
    """Image rows [r0, r1) covering OBJ v in [band[0], band[1]] (v=0 is the bottom row)."""
    v0, v1 = band
    return int(np.floor((1 - v1) * h)), int(np.ceil((1 - v0) * h))


TEXTURE_KINDS = ("stripes", "checker", "dots", "speckle", "noise")


def make_pattern_texture(
    kind: str,
    colors: Sequence[Sequence[float]],
    rng: np.random.Generator,
    *,
    size: tuple[int, int] = (256, 512),
    aspect: float = 0.5,
    band: tuple[float, float] = (0.0, 1.0),
    scale: float = 1.0,
) -> np.ndarray:
    """A procedural (H, W, 3) uint8 RGB pattern.

    Args:
        kind: one of ``"stripes"`` (horizontal bands), ``"checker"``,
            ``"dots"``, ``"speckle"``, ``"noise"``.
        colors: at least two RGB colours in [0, 1] (background, foreground).
        rng: source of randomness (dot jitter, speckles, noise, stripe count).
        size: (H, W) in pixels.
        aspect: physical height / width of the patterned band, used to keep
            checks square and dots round on the final surface.
        band: OBJ v range that gets the pattern; the rest is ``colors[0]``.
        scale: pattern frequency multiplier.
    """
    if kind not in TEXTURE_KINDS:
        raise ValueError(f"texture kind={kind!r} must be one of {TEXTURE_KINDS!r}")
    cols = np.asarray(colors, dtype=np.float64)
    if cols.ndim != 2 or cols.shape[0] < 2 or cols.shape[1] != 3:
        raise ValueError(f"colors={colors!r} must be >= 2 RGB triples")
    if np.any(cols < 0) or np.any(cols > 1):
        raise ValueError(f"colors={colors!r} must be in [0, 1]")
    h, w = size
    img = np.tile(cols[0], (h, w, 1))
    r0, r1 = _rows_for_band(h, band)
    bh = max(r1 - r0, 1)
    # Pattern coordinates in "physical" units: x in [0, 1) around, y in [0, aspect].
    y, x = np.meshgrid(np.linspace(0, aspect, bh), np.linspace(0, 1, w, endpoint=False), indexing="ij")
    if kind == "stripes":
        n = int(rng.integers(3, 7) * scale)
        t = (y / aspect * n) % 1.0
        mask = t < rng.uniform(0.35, 0.6)
        img[r0:r1][mask] = cols[1]
    elif kind == "checker":
        n = int(round(12 * scale))  # checks around
        mask = ((np.floor(x * n) + np.floor(y * n)) % 2).astype(bool)
        img[r0:r1][mask] = cols[1]
    elif kind == "dots":
        n = int(round(10 * scale))
        ny = max(int(round(aspect * n)), 1)
        cx = (np.floor(x * n) + 0.5) / n
        cy = (np.floor(y / aspect * ny) + 0.5) / ny * aspect
        jit = rng.uniform(-0.15, 0.15, size=(ny + 1, n + 1, 2)) / n
        iy = np.clip(np.floor(y / aspect * ny).astype(int), 0, ny)
        ix = np.floor(x * n).astype(int)
        dx = x - cx - jit[iy, ix, 0]
        dx = (dx + 0.5) % 1.0 - 0.5
        dy = y - cy - jit[iy, ix, 1]
        rad = 0.28 / n
        mask = dx * dx + dy * dy < rad * rad
        img[r0:r1][mask] = cols[1]
    elif kind == "speckle":
        density = 0.02 * scale
        mask = rng.random((bh, w)) < density
        # Grow speckles to 2x2 blobs.
        mask = mask | np.roll(mask, 1, 0) | np.roll(mask, 1, 1)
        shade = 0.9 + 0.1 * _value_noise(rng, (bh, w), (4, 8))[..., None]
        img[r0:r1] = img[r0:r1] * shade
        img[r0:r1][mask] = cols[1]
    else:  # noise
        t = _value_noise(rng, (bh, w), (max(int(4 * aspect * scale), 2), int(8 * scale)), octaves=4)
        img[r0:r1] = cols[0] * (1 - t[..., None]) + cols[1] * t[..., None]
    return _to_uint8(img)


# --------------------------------------------------------------------------
# Shared builders for vessels
# --------------------------------------------------------------------------


def _ring_of_boxes(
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


def _mug_handle(p: MugParams) -> tuple[TriMesh | None, list[Primitive]]:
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
        arc = M.torus_arc(R, 0.5 * t, arc_start=-phi0, arc_end=phi0, major_segments=28, minor_segments=12)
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
        mesh = M.merge([M.box(s, center=c) for s, c in parts])
        prims = [BoxPrimitive(size=s, xyz=c) for s, c in parts]
    return M.set_uvs(mesh, plain_uv), prims


def _make_vessel(p: MugParams, name: str, family: str, rng: np.random.Generator) -> ProceduralObject:
    p.validate()
    prof, vs = _vessel_profile(p)
    body = M.revolve_profile(prof, segments=p.segments, v_coords=vs, crease_deg=50.0)
    r0, r1 = p.body_radius, p.body_radius * p.taper
    count = 24 if max(r0, r1) > 0.03 else 20
    collision: list[Primitive] = [
        CylinderPrimitive(radius=r0 - 0.5 * p.wall, length=p.base, xyz=(0, 0, p.base / 2))
    ]
    collision += _ring_of_boxes(
        r_outer_a=r0, z_a=0.0, r_outer_b=r1, z_b=p.height, thickness=p.wall, count=count
    )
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
    }
    frames = {"opening": (0.0, 0.0, p.height), "cavity_bottom": (0.0, 0.0, p.base)}
    return _build(name, family, visual, p.rgba, texture, collision, p.mass, frames=frames, params=params)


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


# --------------------------------------------------------------------------
# Bottle and almonds
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class BottleParams:
    """An open-mouthed bottle: straight body, curved shoulder, straight neck.

    ``body_height`` is where the shoulder starts, ``shoulder_top`` where the
    neck starts; ``height`` is the mouth (top of the neck).  ``mouth_radius``
    is the inner radius of the neck.
    """

    body_radius: float = 0.035
    height: float = 0.20
    body_height: float = 0.125
    shoulder_top: float = 0.165
    mouth_radius: float = 0.018
    wall: float = 0.003
    neck_wall: float = 0.0035
    base: float = 0.005
    rgba: RGBA = (0.25, 0.55, 0.4, 1.0)
    mass: float = 0.12
    segments: int = 48

    def validate(self) -> None:
        """Raise ValueError on inconsistent parameters."""
        if not 0 < self.wall < 0.3 * self.body_radius:
            raise ValueError(f"wall={self.wall!r} must be < 0.3 * body_radius={self.body_radius!r}")
        r_neck = self.mouth_radius + self.neck_wall
        if not 0 < self.mouth_radius < r_neck < self.body_radius - self.wall:
            raise ValueError(
                f"mouth_radius={self.mouth_radius!r} + neck_wall={self.neck_wall!r} "
                f"must be < body_radius - wall = {self.body_radius - self.wall!r}"
            )
        if not 0 < self.base < self.body_height < self.shoulder_top < self.height:
            raise ValueError(
                f"need 0 < base={self.base!r} < body_height={self.body_height!r} "
                f"< shoulder_top={self.shoulder_top!r} < height={self.height!r}"
            )
        if self.mass <= 0:
            raise ValueError(f"mass={self.mass!r} must be positive")


def _shoulder_curve(r_a: float, r_b: float, z_a: float, z_b: float, n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    r = r_b + (r_a - r_b) * (1 + np.cos(np.pi * t)) / 2
    return np.stack([r, z_a + t * (z_b - z_a)], 1)


def make_bottle(
    params: BottleParams | None = None, name: str = "bottle"
) -> ProceduralObject:
    """An open bottle whose collision lets small spheres sit inside and pour out.

    The mouth centre is ``obj.frames["mouth"]`` (also :func:`mouth_position`);
    ``obj.params["mouth_radius"]`` is the inner neck radius.
    """
    p = params or BottleParams()
    p.validate()
    R, H, w = p.body_radius, p.height, p.wall
    r_no = p.mouth_radius + p.neck_wall
    outer_sh = _shoulder_curve(R, r_no, p.body_height, p.shoulder_top, 9)
    inner_sh = _shoulder_curve(R - w, p.mouth_radius, p.body_height + 0.3 * w, p.shoulder_top + 0.5 * w, 9)
    prof = (
        [(0.0, 0.0), (R * 0.97, 0.0), (R, 0.002)]
        + [tuple(q) for q in outer_sh]
        + [(r_no, H), (p.mouth_radius, H)]
        + [tuple(q) for q in inner_sh[::-1]]
        + [(R - w, p.base), (0.0, p.base)]
    )
    visual = M.revolve_profile(prof, segments=p.segments, crease_deg=35.0)

    collision: list[Primitive] = [CylinderPrimitive(radius=R * 0.97, length=p.base, xyz=(0, 0, p.base / 2))]
    collision += _ring_of_boxes(
        r_outer_a=R, z_a=0.0, r_outer_b=R, z_b=p.body_height, thickness=w, count=24
    )
    # Shoulder: a few conical bands following the curve.
    knots = outer_sh[[0, 2, 4, 6, 8]]
    for (ra, za), (rb, zb) in zip(knots[:-1], knots[1:], strict=True):
        thick = max(w, p.neck_wall) if rb < 0.6 * R else w
        collision += _ring_of_boxes(
            r_outer_a=ra, z_a=za, r_outer_b=rb, z_b=zb, thickness=thick, count=24, extend=0.5 * thick
        )
    collision += _ring_of_boxes(
        r_outer_a=r_no, z_a=p.shoulder_top, r_outer_b=r_no, z_b=H, thickness=p.neck_wall, count=16
    )
    mouth = (0.0, 0.0, float(H))
    params_d = {
        "body_radius": R,
        "height": H,
        "mouth_radius": p.mouth_radius,
        "neck_outer_radius": r_no,
        "inner_radius": R - w,
        "wall": w,
        "base": p.base,
    }
    return _build(
        name, "bottle", visual, p.rgba, None, collision, p.mass,
        frames={"mouth": mouth, "cavity_bottom": (0.0, 0.0, p.base)}, params=params_d,
    )


def mouth_position(obj: ProceduralObject) -> np.ndarray:
    """Mouth centre of a bottle in its object frame, as a (3,) array."""
    return np.asarray(obj.mouth_xyz, dtype=np.float64)


def make_almond(
    radius: float = 0.006,
    name: str = "almond",
    *,
    mass: float = 0.0012,
    rng: np.random.Generator | None = None,
) -> ProceduralObject:
    """A small brown sphere (pouring particle).  Family ``"fruit"`` (it is a nut)."""
    if not 0.001 <= radius <= 0.03:
        raise ValueError(f"radius={radius!r} must be in [0.001, 0.03] m")
    rng = np.random.default_rng(0) if rng is None else rng
    visual = M.transform(M.uv_sphere(radius, n_lat=10, n_lon=16), xyz=(0, 0, radius))
    tex = make_pattern_texture(
        "noise", [(0.55, 0.35, 0.2), (0.4, 0.24, 0.12)], rng, size=(32, 64), scale=1.5
    )
    rgba = (0.5, 0.32, 0.18, 1.0)
    return _build(
        name, "fruit", visual, rgba, tex, [SpherePrimitive(radius, (0, 0, radius))], mass,
        params={"kind": "almond", "radius": radius},
    )


# --------------------------------------------------------------------------
# Fruit
# --------------------------------------------------------------------------

FRUIT_KINDS = ("orange", "lemon", "lime", "apple", "apricot")
_V_STEM = 0.05  # fruit textures reserve OBJ v in [0, 0.05) for stem colour


def _wave_field(rng: np.random.Generator, n: int, freq: float, amp: float):
    """Random smooth scalar field on directions: sum of plane waves.

    Returns ``f(d) -> (value (N,), gradient (N, 3))``.
    """
    k = rng.normal(size=(n, 3))
    k /= np.linalg.norm(k, axis=1, keepdims=True)
    k *= freq * rng.uniform(0.7, 1.3, size=(n, 1))
    phase = rng.uniform(0, 2 * np.pi, size=n)
    a = amp * rng.uniform(0.5, 1.0, size=n) / np.sqrt(n)

    def field(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        arg = d @ k.T + phase
        return np.sin(arg) @ a, (np.cos(arg) * a) @ k

    return field


def _perturb_normals(mesh: TriMesh, centre: np.ndarray, field, strength: float) -> TriMesh:
    """Bump-map style normal perturbation (fake dimples) by a direction field."""
    d = mesh.vertices - centre
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    _, g = field(d)
    n = mesh.normals
    g_t = g - (g * n).sum(1, keepdims=True) * n
    return TriMesh(mesh.vertices, n - strength * g_t, mesh.faces, mesh.uvs)


def _fruit_uv_remap(mesh: TriMesh) -> TriMesh:
    uv = mesh.uvs.copy()
    uv[:, 1] = _V_STEM + (1 - _V_STEM) * uv[:, 1]
    return M.set_uvs(mesh, uv)


def _peel_texture(
    rng: np.random.Generator,
    base: RGB,
    alt: RGB,
    *,
    pores: float = 0.0,
    streaks: float = 0.0,
    blush: RGB | None = None,
    size: tuple[int, int] = (128, 256),
) -> np.ndarray:
    """Peel texture: colour variation + optional pores, vertical streaks, blush."""
    h, w = size
    base_a, alt_a = np.asarray(base), np.asarray(alt)
    t = _value_noise(rng, (h, w), (3, 6), octaves=4)
    img = base_a * (1 - 0.6 * t[..., None]) + alt_a * 0.6 * t[..., None]
    if streaks > 0:
        s = _value_noise(rng, (h, w), (2, 40), octaves=2)
        img = img * (1 - streaks * s[..., None]) + alt_a * streaks * s[..., None]
    if blush is not None:
        u = np.linspace(0, 1, w, endpoint=False)
        centre = rng.uniform(0, 1)
        du = np.minimum(np.abs(u - centre), 1 - np.abs(u - centre))
        wgt = np.exp(-(du / 0.18) ** 2)[None, :] * (0.4 + 0.6 * _value_noise(rng, (h, w), (3, 6)))
        img = img * (1 - 0.7 * wgt[..., None]) + np.asarray(blush) * 0.7 * wgt[..., None]
    if pores > 0:
        dots = rng.random((h, w)) < pores
        img[dots] *= 0.82
    img *= 0.93 + 0.07 * _value_noise(rng, (h, w), (16, 32), octaves=1)[..., None]
    img[h - int(np.ceil(_V_STEM * h)) :] = (0.35, 0.24, 0.12)  # stem band (bottom rows)
    return _to_uint8(img)


def _jitter_colour(rng: np.random.Generator, rgb: RGB, amount: float = 0.05) -> RGB:
    c = np.clip(np.asarray(rgb) + rng.uniform(-amount, amount, 3), 0, 1)
    return (float(c[0]), float(c[1]), float(c[2]))


def _rest_on_table(mesh: TriMesh) -> tuple[TriMesh, float]:
    """Translate so the lowest vertex is at z = 0; returns (mesh, dz applied)."""
    dz = -float(mesh.vertices[:, 2].min())
    return M.transform(mesh, xyz=(0, 0, dz)), dz


def _apple_mesh(rng: np.random.Generator, R: float) -> tuple[TriMesh, float]:
    """Apple body (revolved profile with top/bottom dimples, lobes, noise) and its top-pole z."""
    phi = np.linspace(0, np.pi, 33)
    widen = 0.9 + 0.14 * (1 - np.cos(phi)) / 2
    r = R * np.sin(phi) * widen
    z = -R * 0.88 * np.cos(phi)
    z -= 0.22 * R * np.exp(-(((np.pi - phi) / 0.38) ** 2))  # top dimple
    z += 0.1 * R * np.exp(-((phi / 0.3) ** 2))  # bottom dimple
    r[0] = r[-1] = 0.0
    prof = np.stack([r, z], 1)
    body = M.revolve_profile(prof, segments=48, crease_deg=89.0)
    # Lumpy deformation (apples have 5 shallow lobes near the bottom).
    field = _wave_field(rng, 6, 3.0, 0.03)
    c = np.array([0.0, 0.0, 0.0])
    d = body.vertices - c
    dn = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    theta = np.arctan2(dn[:, 1], dn[:, 0])
    lobes = 0.025 * np.cos(5 * theta + rng.uniform(0, 2 * np.pi)) * np.clip(-dn[:, 2], 0, 1)
    v = body.vertices * (1 + field(dn)[0] + lobes)[:, None]
    faces = body.faces
    body = TriMesh(v, M.compute_vertex_normals(v, faces), faces, body.uvs)
    z_top = float(z[-1]) * (1 + float(field(np.array([[0.0, 0.0, 1.0]]))[0][0]))
    return body, z_top


def make_fruit(kind: str, rng: np.random.Generator, name: str | None = None) -> ProceduralObject:
    """A piece of fruit with a procedural peel.

    ``kind`` is one of :data:`FRUIT_KINDS`.  Sizes (diameters): orange ~7.5 cm,
    lemon ~8.5 x 5.8 cm (lies on its side, long axis x), lime ~5 cm,
    apple ~7.5 cm (with stem), apricot ~4.5 cm (with crease).
    """
    if kind not in FRUIT_KINDS:
        raise ValueError(f"fruit kind={kind!r} must be one of {FRUIT_KINDS!r}")
    s = float(rng.uniform(0.92, 1.08))  # size variation
    name = name or kind
    stem: TriMesh | None = None
    if kind == "orange":
        R = 0.038 * s
        field = _wave_field(rng, 8, 2.5, 0.02)
        mesh = M.uv_sphere(R, radii=(R, R, 0.95 * R), n_lat=28, n_lon=48, radial_fn=lambda d: field(d)[0])
        mesh = _perturb_normals(mesh, np.zeros(3), _wave_field(rng, 40, 60.0, 1.0 / 60.0), 0.25)
        tex = _peel_texture(rng, _jitter_colour(rng, (1.0, 0.55, 0.05)), (0.95, 0.42, 0.02), pores=0.08)
        rgba, mass = (1.0, 0.55, 0.05, 1.0), 0.19 * s**3
    elif kind == "lime":
        R = 0.025 * s
        field = _wave_field(rng, 6, 2.5, 0.02)
        mesh = M.uv_sphere(R, radii=(R, R, 1.05 * R), n_lat=24, n_lon=40, radial_fn=lambda d: field(d)[0])
        mesh = _perturb_normals(mesh, np.zeros(3), _wave_field(rng, 40, 70.0, 1.0 / 70.0), 0.18)
        tex = _peel_texture(rng, _jitter_colour(rng, (0.35, 0.7, 0.15)), (0.2, 0.5, 0.08), pores=0.06)
        rgba, mass = (0.35, 0.7, 0.15, 1.0), 0.067 * s**3
    elif kind == "lemon":
        a, b = 0.0425 * s, 0.029 * s
        field = _wave_field(rng, 6, 2.5, 0.015)

        def lemon_fn(d: np.ndarray) -> np.ndarray:
            tip = np.exp(-(1 - np.abs(d[:, 2])) / 0.04)  # pointed ends
            return 0.16 * tip + field(d)[0]

        mesh = M.uv_sphere(1.0, radii=(b, b, a * 0.86), n_lat=32, n_lon=40, radial_fn=lemon_fn)
        mesh = _perturb_normals(mesh, np.zeros(3), _wave_field(rng, 40, 60.0, 1.0 / 60.0), 0.2)
        mesh = M.transform(mesh, rpy=(0.0, np.pi / 2, 0.0))  # long axis along x
        tex = _peel_texture(rng, _jitter_colour(rng, (0.98, 0.88, 0.15)), (0.9, 0.75, 0.05), pores=0.07)
        rgba, mass = (0.98, 0.88, 0.15, 1.0), 0.11 * s**3
    elif kind == "apricot":
        R = 0.0225 * s
        field = _wave_field(rng, 5, 2.0, 0.02)

        def apricot_fn(d: np.ndarray) -> np.ndarray:
            crease = 0.07 * np.exp(-((d[:, 1] / 0.12) ** 2)) * np.clip(d[:, 0] + 0.3, 0, 1)
            return field(d)[0] - crease

        mesh = M.uv_sphere(R, radii=(R, 0.95 * R, 1.05 * R), n_lat=24, n_lon=40, radial_fn=apricot_fn)
        tex = _peel_texture(
            rng, _jitter_colour(rng, (0.98, 0.62, 0.2)), (0.95, 0.72, 0.3), blush=(0.85, 0.3, 0.1)
        )
        rgba, mass = (0.98, 0.62, 0.2, 1.0), 0.045 * s**3
    else:  # apple
        R = 0.037 * s
        mesh, z_top = _apple_mesh(rng, R)
        red = rng.uniform() < 0.7
        base = (0.8, 0.1, 0.1) if red else (0.55, 0.8, 0.2)
        alt = (0.95, 0.75, 0.25) if red else (0.85, 0.85, 0.3)
        tex = _peel_texture(rng, _jitter_colour(rng, base), alt, pores=0.01, streaks=0.35)
        rgba, mass = (*base, 1.0), 0.18 * s**3
        tilt = rng.uniform(-0.25, 0.25, 2)
        stem = M.transform(
            M.cylinder(0.0022, 0.02, segments=8, center=(0, 0, 0.01)),
            rpy=(tilt[0], tilt[1], 0.0),
            xyz=(0, 0, z_top - 0.004),
        )
        stem = M.set_uvs(stem, (0.5, 0.5 * _V_STEM))
    mesh = _fruit_uv_remap(mesh)
    if stem is not None:
        mesh = M.merge([mesh, stem])
    mesh, dz = _rest_on_table(mesh)
    # Collision: spheres that touch z = 0 where the mesh does.
    if kind == "lemon":
        collision: list[Primitive] = [
            SpherePrimitive(dz, (0.0, 0.0, dz)),
            SpherePrimitive(0.6 * dz, (0.45 * a, 0.0, dz)),
            SpherePrimitive(0.6 * dz, (-0.45 * a, 0.0, dz)),
        ]
    else:
        collision = [SpherePrimitive(dz, (0.0, 0.0, dz))]
    lo, hi = mesh.bounds()
    return _build(
        name, "fruit", mesh, rgba, tex, collision, mass,
        params={"kind": kind, "size_scale": s, "extent": tuple((hi - lo).tolist())},
    )


# --------------------------------------------------------------------------
# Dustpan and sweeper
# --------------------------------------------------------------------------


def _remap_uvs(mesh: TriMesh, u: tuple[float, float], v: tuple[float, float]) -> TriMesh:
    uv = mesh.uvs.copy()
    uv[:, 0] = u[0] + (u[1] - u[0]) * uv[:, 0]
    uv[:, 1] = v[0] + (v[1] - v[0]) * uv[:, 1]
    return M.set_uvs(mesh, uv)


def make_dustpan(
    name: str = "dustpan",
    *,
    width: float = 0.22,
    depth: float = 0.18,
    back_height: float = 0.07,
    front_height: float = 0.015,
    wall: float = 0.004,
    rgba: RGBA = (0.2, 0.35, 0.8, 1.0),
    mass: float = 0.15,
) -> ProceduralObject:
    """A dustpan: floor, back wall, sloped side walls and a handle.

    The open front edge is the +x side at table level (floor thickness
    ``wall``); the handle leaves the back wall towards -x, rising slightly.
    """
    if not 0 < wall < 0.2 * min(width, depth):
        raise ValueError(f"wall={wall!r} must be positive and small compared to width/depth")
    if not 0 < front_height <= back_height:
        raise ValueError(f"need 0 < front_height={front_height!r} <= back_height={back_height!r}")
    x0, x1 = -depth / 2, depth / 2
    parts: list[TriMesh] = []
    collision: list[Primitive] = []
    floor_size = (depth, width, wall)
    floor_c = (0.0, 0.0, wall / 2)
    parts.append(M.box(floor_size, center=floor_c))
    collision.append(BoxPrimitive(floor_size, floor_c))
    back_size = (wall, width, back_height)
    back_c = (x0 + wall / 2, 0.0, back_height / 2)
    parts.append(M.box(back_size, center=back_c))
    collision.append(BoxPrimitive(back_size, back_c))
    side_poly = [(x0, 0.0), (x1, 0.0), (x1, front_height), (x0, back_height)]
    steps = 5
    for sign in (-1.0, 1.0):
        y_outer = sign * width / 2
        prism = M.extrude_polygon(side_poly, wall)  # polygon (x, z) in xy, extruded along +z
        # Rx(pi/2): (x, y, z) -> (x, -z, y): polygon y -> height, extrusion -> -y.
        y_off = y_outer + wall if sign < 0 else y_outer
        parts.append(M.transform(prism, rpy=(np.pi / 2, 0.0, 0.0), xyz=(0.0, y_off, 0.0)))
        for k in range(steps):
            xa = x0 + depth * k / steps
            xb = x0 + depth * (k + 1) / steps
            xm = 0.5 * (xa + xb)
            hz = back_height + (front_height - back_height) * (xm - x0) / depth
            collision.append(BoxPrimitive((xb - xa, wall, hz), (xm, y_outer - sign * wall / 2, hz / 2)))
    # Handle: from the top of the back wall, rising 15 degrees towards -x.
    h_len, h_rad = 0.12, 0.011
    pitch = -(np.pi / 2 - np.deg2rad(15.0))  # cylinder z axis -> pointing -x and up
    d = np.array([np.sin(pitch), 0.0, np.cos(pitch)])
    start = np.array([x0 + wall, 0.0, back_height - h_rad])
    centre = start + d * h_len / 2
    handle = M.transform(M.cylinder(h_rad, h_len, segments=20), rpy=(0.0, pitch, 0.0), xyz=centre)
    parts.append(handle)
    collision.append(CylinderPrimitive(h_rad, h_len, tuple(centre), (0.0, pitch, 0.0)))
    visual = M.merge(parts)
    return _build(
        name, "dustpan", visual, rgba, None, collision, mass,
        frames={"front_edge": (x1, 0.0, 0.0)},
        params={"width": width, "depth": depth, "back_height": back_height, "front_height": front_height},
    )


def make_sweeper(
    name: str = "sweeper",
    *,
    head_length: float = 0.13,
    head_width: float = 0.045,
    bristle_height: float = 0.022,
    head_height: float = 0.018,
    handle_length: float = 0.12,
    handle_radius: float = 0.009,
    mass: float = 0.1,
    rng: np.random.Generator | None = None,
) -> ProceduralObject:
    """A small hand brush: bristles (down), wooden head, handle along -x.

    The brush rests on its bristles; its long side is along y.
    """
    if min(head_length, head_width, bristle_height, head_height, handle_length, handle_radius) <= 0:
        raise ValueError("all sweeper dimensions must be positive")
    rng = np.random.default_rng(0) if rng is None else rng
    bristle_size = (head_width * 0.85, head_length * 0.95, bristle_height)
    bristle_c = (0.0, 0.0, bristle_height / 2)
    head_size = (head_width, head_length, head_height)
    head_c = (0.0, 0.0, bristle_height + head_height / 2)
    bristles = _remap_uvs(M.box(bristle_size, center=bristle_c), (0.0, 1.0), (0.0, 0.5))
    head = _remap_uvs(M.box(head_size, center=head_c), (0.0, 1.0), (0.5, 1.0))
    pitch = -(np.pi / 2 - np.deg2rad(10.0))
    d = np.array([np.sin(pitch), 0.0, np.cos(pitch)])
    start = np.array([-head_width / 2 + handle_radius, 0.0, bristle_height + head_height * 0.6])
    centre = start + d * handle_length / 2
    handle = M.transform(M.cylinder(handle_radius, handle_length, segments=16), rpy=(0.0, pitch, 0.0), xyz=centre)
    handle = _remap_uvs(handle, (0.0, 1.0), (0.55, 0.95))
    visual = M.merge([bristles, head, handle])
    # Texture: bottom half = bristles (fine vertical lines), top half = wood grain.
    h, w = 128, 256
    img = np.zeros((h, w, 3))
    wood = _value_noise(rng, (h // 2, w), (2, 24), octaves=3)
    img[: h // 2] = np.array([0.62, 0.42, 0.22]) * (0.8 + 0.2 * wood[..., None])
    lines = rng.uniform(0.6, 1.0, size=w)
    img[h // 2 :] = np.array([0.12, 0.1, 0.08])[None, None, :] * (0.6 + 0.6 * lines[None, :, None])
    collision: list[Primitive] = [
        BoxPrimitive(bristle_size, bristle_c),
        BoxPrimitive(head_size, head_c),
        CylinderPrimitive(handle_radius, handle_length, tuple(centre), (0.0, pitch, 0.0)),
    ]
    return _build(
        name, "sweeper", visual, (0.62, 0.42, 0.22, 1.0), _to_uint8(img), collision, mass,
        params={"head_length": head_length, "head_width": head_width},
    )


# --------------------------------------------------------------------------
# Clutter
# --------------------------------------------------------------------------

CLUTTER_KINDS = ("box", "cylinder", "cone", "capsule", "torus", "hex_prism", "wedge", "blob")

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
    if kind not in CLUTTER_KINDS:
        raise ValueError(f"clutter kind={kind!r} must be one of {CLUTTER_KINDS!r}")
    U = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    collision: list[Primitive]
    info: dict = {"kind": kind}
    if kind == "box":
        size = (U(0.02, 0.12), U(0.02, 0.12), U(0.02, 0.08))
        c = (0.0, 0.0, size[2] / 2)
        mesh = M.box(size, center=c)
        collision = [BoxPrimitive(size, c)]
        info["size"] = size
    elif kind == "cylinder":
        r, length = U(0.012, 0.045), U(0.02, 0.12)
        if length <= r:  # squat puck, standing
            mesh = M.cylinder(r, length, center=(0, 0, length / 2))
            collision = [CylinderPrimitive(r, length, (0, 0, length / 2))]
            info["orientation"] = "standing"
        else:  # lying on its side along x (a solid rod/can, never a cup)
            rpy = (0.0, np.pi / 2, 0.0)
            mesh = M.transform(M.cylinder(r, length), rpy=rpy, xyz=(0, 0, r))
            collision = [CylinderPrimitive(r, length, (0, 0, r), rpy)]
            info["orientation"] = "lying"
        info.update(radius=r, length=length)
    elif kind == "cone":
        r, hgt = U(0.015, 0.05), U(0.03, 0.12)
        mesh = M.cone(r, hgt, center=(0, 0, hgt / 2))
        collision = []
        for k in range(3):
            za, zb = hgt * k / 3, hgt * (k + 1) / 3
            rm = r * (1 - 0.5 * (za + zb) / hgt)
            collision.append(CylinderPrimitive(rm, zb - za, (0, 0, 0.5 * (za + zb))))
        info.update(radius=r, height=hgt)
    elif kind == "capsule":
        r, length = U(0.01, 0.03), U(0.01, 0.06)
        rpy = (0.0, np.pi / 2, 0.0)
        mesh = M.transform(M.capsule(r, length), rpy=rpy, xyz=(0, 0, r))
        collision = [
            CylinderPrimitive(r, length, (0, 0, r), rpy),
            SpherePrimitive(r, (length / 2, 0, r)),
            SpherePrimitive(r, (-length / 2, 0, r)),
        ]
        info.update(radius=r, length=length)
    elif kind == "torus":
        R = U(0.02, 0.045)
        tube = R * U(0.3, 0.5)
        mesh = M.transform(M.torus_arc(R, tube, major_segments=36, minor_segments=14), xyz=(0, 0, tube))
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
        mesh = M.extrude_polygon(np.stack([Rc * np.cos(ang), Rc * np.sin(ang)], 1), hgt)
        apo = Rc * np.sqrt(3) / 2
        collision = [
            BoxPrimitive((Rc, 2 * apo, hgt), (0, 0, hgt / 2), (0, 0, a)) for a in (0.0, np.pi / 3, 2 * np.pi / 3)
        ]
        info.update(circumradius=Rc, height=hgt)
    elif kind == "wedge":
        length, wid, hgt = U(0.04, 0.12), U(0.02, 0.08), U(0.02, 0.06)
        tri = [(-length / 2, 0.0), (length / 2, 0.0), (-length / 2, hgt)]
        mesh = M.transform(M.extrude_polygon(tri, wid), rpy=(np.pi / 2, 0, 0), xyz=(0, wid / 2, 0))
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
        field = _wave_field(rng, 6, 3.0, 0.2)
        mesh = M.uv_sphere(1.0, radii=(a_ax, b_ax, c_ax), n_lat=20, n_lon=32,
                           radial_fn=lambda d: np.clip(field(d)[0], -0.25, 0.25))
        yaw = U(0, np.pi)
        mesh = M.transform(mesh, rpy=(0, 0, yaw))
        mesh, dz = _rest_on_table(mesh)
        lo, hi = mesh.bounds()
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
    return _build(name, "clutter", mesh, (*rgb, 1.0), texture, collision, mass, params=info)


def scale_object(obj: ProceduralObject, scale: float) -> ProceduralObject:
    """The same object `scale` times larger (uniformly): mesh, collision
    primitives and frames scale by `scale`, mass by scale^3 (same density),
    inertia by scale^5."""
    if not (np.isfinite(scale) and 0.05 <= scale <= 20.0):
        raise ValueError(f"scale={scale!r} must be in [0.05, 20]")
    if scale == 1.0:
        return obj
    s = float(scale)

    def scaled(p):
        if isinstance(p, BoxPrimitive):
            return replace(p, size=tuple(v * s for v in p.size), xyz=tuple(v * s for v in p.xyz))
        if isinstance(p, CylinderPrimitive):
            return replace(p, radius=p.radius * s, length=p.length * s,
                           xyz=tuple(v * s for v in p.xyz))
        return replace(p, radius=p.radius * s, xyz=tuple(v * s for v in p.xyz))

    return replace(
        obj,
        visual=M.transform(obj.visual, scale=s),
        collision=[scaled(p) for p in obj.collision],
        mass=obj.mass * s**3,
        com=tuple(v * s for v in obj.com),
        inertia=tuple(v * s**5 for v in obj.inertia),
        frames={k: tuple(v * s for v in xyz) for k, xyz in obj.frames.items()},
        params={**obj.params, "scale": obj.params.get("scale", 1.0) * s},
    )
