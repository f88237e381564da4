"""What every object family shares: collision primitives, the
:class:`ProceduralObject` container and small mesh placement helpers.

Object frame convention: origin at the centre of the object's base, +z up,
the object resting on the plane z = 0 (fruit rests on its lowest point).
Concave objects (mug, cup, bottle, dustpan) use many thin primitives so that
their cavities stay open in the simulator (which would otherwise take convex
hulls).  Pure numpy + trimesh; the Drake adapter is world/objects.py, which
also computes mass properties (Drake's CalcSpatialInertia of the primitives).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import trimesh

from drake_objattn.world import mesh as M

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

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (negative inside) from (N, 3) points (object frame)."""
        p = np.atleast_2d(np.asarray(points, dtype=np.float64)) - np.asarray(self.xyz)
        return np.linalg.norm(p, axis=1) - self.radius


Primitive = BoxPrimitive | CylinderPrimitive | SpherePrimitive


def _to_local(points: np.ndarray, xyz: Vec3, rpy: Vec3) -> np.ndarray:
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    R = M.rpy_to_matrix(rpy)
    return (p - np.asarray(xyz)) @ R  # == R.T @ (p - xyz) row-wise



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
        texture: (H, W, 3) uint8 RGB image mapped through ``visual.visual.uv``, or None.
        collision: primitives in the object frame.
        mass: kg, spread uniformly over the collision primitives (Drake
            computes the inertia from them: world.objects.spatial_inertia_of).
        frames: named points in the object frame (e.g. ``"mouth"`` of a bottle).
        params: free-form metadata (kind, dimensions, ...).
        friction: (static, dynamic) Coulomb friction of the collision
            primitives; None: the scene's default (world.objects.DEFAULT_FRICTION).
    """

    name: str
    family: str
    visual: trimesh.Trimesh
    rgba: RGBA
    texture: np.ndarray | None
    collision: list[Primitive]
    mass: float
    frames: dict[str, Vec3] = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    friction: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"family={self.family!r} must be one of {FAMILIES!r}")
        if self.friction is not None and not 0 < self.friction[1] <= self.friction[0]:
            raise ValueError(f"friction={self.friction!r} must be (static, dynamic) with "
                             "static >= dynamic > 0")
        if self.mass <= 0:
            raise ValueError(f"mass={self.mass!r} must be positive")
        if self.texture is not None:
            t = np.asarray(self.texture)
            if t.ndim != 3 or t.shape[2] != 3 or t.dtype != np.uint8:
                raise ValueError(f"texture must be (H, W, 3) uint8, got {t.shape} {t.dtype}")
            if M.uvs_of(self.visual) is None:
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


def build(
    name: str,
    family: str,
    visual: trimesh.Trimesh,
    rgba: Sequence[float],
    texture: np.ndarray | None,
    collision: list[Primitive],
    mass: float,
    *,
    frames: dict[str, Vec3] | None = None,
    params: dict | None = None,
    friction: tuple[float, float] | None = None,
) -> ProceduralObject:
    return ProceduralObject(
        name=name,
        family=family,
        visual=visual,
        rgba=tuple(float(c) for c in rgba),  # type: ignore[arg-type]
        texture=texture,
        collision=list(collision),
        mass=float(mass),
        frames=dict(frames or {}),
        params=dict(params or {}),
        friction=None if friction is None else (float(friction[0]), float(friction[1])),
    )



#: The entries of ProceduralObject.params that are lengths [m] (scale_object scales them).
LENGTH_PARAMS = ("body_radius", "top_radius", "height", "wall", "base", "inner_radius")


def scale_object(obj: ProceduralObject, scale: float) -> ProceduralObject:
    """The same object `scale` times larger (uniformly): mesh, collision
    primitives and frames scale by `scale`, mass by scale^3 (same density)."""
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
        frames={k: tuple(v * s for v in xyz) for k, xyz in obj.frames.items()},
        params={**obj.params, **{k: obj.params[k] * s for k in LENGTH_PARAMS if k in obj.params},
                "scale": obj.params.get("scale", 1.0) * s},
    )


def rest_on_table(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, float]:
    """Translate so the lowest vertex is at z = 0; returns (mesh, dz applied)."""
    dz = -float(mesh.vertices[:, 2].min())
    return M.transform(mesh, xyz=(0, 0, dz)), dz


def remap_uvs(mesh: trimesh.Trimesh, u: tuple[float, float], v: tuple[float, float]) -> trimesh.Trimesh:
    """UVs squeezed from [0, 1]^2 into [u0, u1] x [v0, v1] (a texture atlas cell)."""
    uv = M.uvs_of(mesh).copy()
    uv[:, 0] = u[0] + (u[1] - u[0]) * uv[:, 0]
    uv[:, 1] = v[0] + (v[1] - v[0]) * uv[:, 1]
    return M.set_uvs(mesh, uv)
