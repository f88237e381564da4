"""Primitive solids of the procedural objects: the flat-shaded box, the
revolved cylinder, cone and capsule (from world/profiles.py's
revolve_profile), and the extruded convex prism.

Kept rather than taken from ``trimesh.creation`` for the same reason as the
profiles: their vertex layout (flat-shaded box faces each mapping the whole
UV square, creases split) is what the shipped renders are made of. Each
returns a ``trimesh.Trimesh`` made by :func:`drake_objattn.world.mesh.make_mesh`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from drake_objattn.world.mesh import make_mesh, transform
from drake_objattn.world.profiles import revolve_profile

__all__ = ["box", "cylinder", "cone", "capsule", "extrude_polygon"]


def box(size: Sequence[float], *, center: Sequence[float] = (0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """Axis-aligned box with flat-shaded faces (24 vertices, 12 triangles).

    Each face maps the full [0, 1]^2 UV square.
    """
    s = np.asarray(size, dtype=np.float64)
    if s.shape != (3,) or np.any(s <= 0):
        raise ValueError(f"box size must be 3 positive numbers, got {size!r}")
    h = s / 2
    verts, norms, faces, uvs = [], [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            # Two tangents (t1, t2) with t1 x t2 = n.
            t1 = np.zeros(3)
            t1[(axis + 1) % 3] = 1.0
            t2 = np.cross(n, t1)
            base = len(verts)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append(n * h + a * t1 * h + b * t2 * h)
                norms.append(n)
                uvs.append(((a + 1) / 2, (b + 1) / 2))
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    v = np.asarray(verts) + np.asarray(center, dtype=np.float64)
    return make_mesh(v, norms, faces, uvs)


def cylinder(
    radius: float, length: float, *, segments: int = 32, center: Sequence[float] = (0.0, 0.0, 0.0)
) -> trimesh.Trimesh:
    """Closed solid cylinder with axis along z, centred at ``center``."""
    if radius <= 0 or length <= 0:
        raise ValueError(f"cylinder needs radius={radius!r} > 0 and length={length!r} > 0")
    h = length / 2
    m = revolve_profile([(0, -h), (radius, -h), (radius, h), (0, h)], segments=segments)
    return transform(m, xyz=center)


def cone(
    radius: float, length: float, *, segments: int = 32, center: Sequence[float] = (0.0, 0.0, 0.0)
) -> trimesh.Trimesh:
    """Closed cone, axis along z, base at ``z = -length/2``, apex at ``+length/2``."""
    if radius <= 0 or length <= 0:
        raise ValueError(f"cone needs radius={radius!r} > 0 and length={length!r} > 0")
    h = length / 2
    m = revolve_profile([(0, -h), (radius, -h), (0, h)], segments=segments)
    return transform(m, xyz=center)


def capsule(
    radius: float,
    length: float,
    *,
    segments: int = 32,
    cap_rings: int = 8,
    center: Sequence[float] = (0.0, 0.0, 0.0),
) -> trimesh.Trimesh:
    """Capsule along z: a cylinder of ``length`` plus two hemispherical caps.

    Total extent along z is ``length + 2 * radius``.
    """
    if radius <= 0 or length < 0:
        raise ValueError(f"capsule needs radius={radius!r} > 0 and length={length!r} >= 0")
    h = length / 2
    a = np.linspace(-np.pi / 2, 0, cap_rings + 1)
    lower = np.stack([radius * np.cos(a), -h + radius * np.sin(a)], 1)
    upper = np.stack([radius * np.cos(-a[::-1]), h + radius * np.sin(-a[::-1])], 1)
    prof = np.vstack([lower, upper[1:] if length == 0 else upper])
    prof[0, 0] = prof[-1, 0] = 0.0
    m = revolve_profile(prof, segments=segments, crease_deg=89.0)
    return transform(m, xyz=center)


def extrude_polygon(
    polygon_xy: Sequence[Sequence[float]], height: float, *, z0: float = 0.0
) -> trimesh.Trimesh:
    """Prism: extrude a simple *convex* 2D polygon along +z from ``z0``.

    The polygon may be given in either orientation.  Side faces are flat
    shaded; caps are triangulated as fans (hence convexity is required).
    """
    poly = np.asarray(polygon_xy, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise ValueError(f"polygon must be (N>=3, 2), got shape {poly.shape}")
    if height <= 0:
        raise ValueError(f"height={height!r} must be > 0")
    area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    if abs(area2) < 1e-15:
        raise ValueError("polygon has zero area")
    if area2 < 0:
        poly = poly[::-1]
    n = len(poly)
    verts, norms, faces, uvs = [], [], [], []
    lo, hi = z0, z0 + height
    span = np.ptp(poly, axis=0).max()
    for z, nz in ((lo, -1.0), (hi, 1.0)):
        base = len(verts)
        for p in poly:
            verts.append((p[0], p[1], z))
            norms.append((0, 0, nz))
            uvs.append(tuple((p - poly.min(axis=0)) / span))
        for k in range(1, n - 1):
            tri = (base, base + k, base + k + 1) if nz > 0 else (base, base + k + 1, base + k)
            faces.append(tri)
    perim = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(np.vstack([poly, poly[:1]]), axis=0), axis=1))])
    perim /= perim[-1]
    for k in range(n):
        p0, p1 = poly[k], poly[(k + 1) % n]
        e = p1 - p0
        nrm = np.array([e[1], -e[0], 0.0])
        nrm /= np.linalg.norm(nrm)
        base = len(verts)
        verts += [(p0[0], p0[1], lo), (p1[0], p1[1], lo), (p1[0], p1[1], hi), (p0[0], p0[1], hi)]
        norms += [nrm] * 4
        uvs += [(perim[k], 0), (perim[k + 1], 0), (perim[k + 1], 1), (perim[k], 1)]
        faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return make_mesh(verts, norms, faces, uvs)


