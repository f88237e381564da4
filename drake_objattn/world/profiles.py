"""Our procedural curved surfaces: revolved (r, z) profiles, torus arcs and
deformable UV spheres (the primitive solids built from them, box, cylinder,
cone, capsule and prism: world/primitives.py).

They are kept rather than taken from ``trimesh.creation`` because their
vertex layout is what the shipped renders are made of: UV seams, creases
split into separate rings, flat-shaded box faces each mapping the whole UV
square (``trimesh.creation`` primitives carry no UVs and share corner
vertices, i.e. smooth normals).  Each returns a ``trimesh.Trimesh`` made by
:func:`drake_objattn.world.mesh.make_mesh`; conventions are those of
:mod:`drake_objattn.world.mesh`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import trimesh

from drake_objattn.world.mesh import compute_vertex_normals, make_mesh, merge

__all__ = [
    "revolve_profile",
    "torus_arc",
    "uv_sphere",
]

_EPS = 1e-12


def _normalize(a: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return a / np.maximum(n, _EPS)


def _grid_faces(rows: int, cols: int, *, offset: int = 0) -> np.ndarray:
    """Faces of a (rows x cols) vertex grid, row-major; quads split in two.

    Winding: (i,j) -> (i,j+1) -> (i+1,j+1) is CCW when rows grow along the
    surface's "up" tangent and columns along its "right" tangent with
    right x up = outward.
    """
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (i * cols + j).ravel() + offset
    b = a + 1
    c = a + cols + 1
    d = a + cols
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def _drop_degenerate(mesh_v: np.ndarray, faces: np.ndarray, tol: float = 1e-16) -> np.ndarray:
    p = mesh_v[faces]
    area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    return faces[area2 > tol]


# --------------------------------------------------------------------------
# Surfaces of revolution
# --------------------------------------------------------------------------


def revolve_profile(
    profile: Sequence[Sequence[float]],
    *,
    segments: int = 32,
    crease_deg: float = 40.0,
    v_coords: Sequence[float] | None = None,
    smooth_normals: bool = False,
) -> trimesh.Trimesh:
    """Revolve a 2D ``(r, z)`` polyline about the z axis.

    The profile is traversed so that the *material is on the right-hand side*
    of the direction of travel in the (r, z) plane, i.e. the outward normal of
    a segment with direction (dr, dz) is (dz, -dr).  Examples:

    * closed solid cylinder: ``[(0, 0), (R, 0), (R, H), (0, H)]``
      (bottom disk outward, wall up, top disk inward to the axis);
    * open cup with a wall: ``[(0, 0), (R, 0), (R, H), (R - w, H), (R - w, b), (0, b)]``
      (outer profile up, rim, inner profile down, inner bottom).

    Points with ``r == 0`` close the surface at the axis.  Interior profile
    points where the segment direction turns by more than ``crease_deg`` get
    split vertices (a sharp edge); otherwise normals are averaged (smooth).

    Args:
        profile: (N, 2) array of (r, z) points, N >= 2, r >= 0.
        segments: number of angular subdivisions (>= 3).
        crease_deg: angle threshold for sharp edges.
        v_coords: optional per-profile-point texture v; default is normalised
            arc length (0 at the first point, 1 at the last).
        smooth_normals: recompute normals from the triangles instead
            (useful after radial perturbation; ignores crease_deg).
    """
    prof = np.asarray(profile, dtype=np.float64)
    if prof.ndim != 2 or prof.shape[1] != 2 or len(prof) < 2:
        raise ValueError(f"profile must be (N>=2, 2) array of (r, z), got shape {prof.shape}")
    if np.any(prof[:, 0] < -1e-12):
        raise ValueError(f"profile radii must be >= 0, got min r={prof[:, 0].min()!r}")
    if segments < 3:
        raise ValueError(f"segments={segments!r} must be >= 3")
    seg = np.diff(prof, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    if np.any(seg_len < 1e-12):
        raise ValueError(f"profile has repeated consecutive points at index {int(np.argmin(seg_len))}")
    if v_coords is None:
        s = np.concatenate([[0.0], np.cumsum(seg_len)])
        vcoord = s / s[-1]
    else:
        vcoord = np.asarray(v_coords, dtype=np.float64)
        if vcoord.shape != (len(prof),):
            raise ValueError(f"v_coords must have {len(prof)} entries, got {vcoord.shape}")
    seg_n = np.stack([seg[:, 1], -seg[:, 0]], axis=1) / seg_len[:, None]

    # Build rings: each ring is (r, z, nr, nz, v).  seg_rings[k] = (ring index
    # at the start of segment k, ring index at its end).
    rings: list[tuple[float, float, float, float, float]] = []
    starts, ends = [], []
    cos_crease = np.cos(np.deg2rad(crease_deg))
    n_pts = len(prof)
    for i in range(n_pts):
        r, z = prof[i]
        r = max(r, 0.0)
        n_in = seg_n[i - 1] if i > 0 else None
        n_out = seg_n[i] if i < n_pts - 1 else None
        if n_in is None or n_out is None:
            n = n_in if n_out is None else n_out
            rings.append((r, z, n[0], n[1], vcoord[i]))
            idx = len(rings) - 1
            if n_in is not None:
                ends.append(idx)
            if n_out is not None:
                starts.append(idx)
            continue
        if float(n_in @ n_out) >= cos_crease:
            n = n_in + n_out
            n = n / max(np.linalg.norm(n), _EPS)
            rings.append((r, z, n[0], n[1], vcoord[i]))
            ends.append(len(rings) - 1)
            starts.append(len(rings) - 1)
        else:
            rings.append((r, z, n_in[0], n_in[1], vcoord[i]))
            ends.append(len(rings) - 1)
            rings.append((r, z, n_out[0], n_out[1], vcoord[i]))
            starts.append(len(rings) - 1)

    ring_arr = np.asarray(rings)
    cols = segments + 1  # duplicate seam column for UVs
    theta = np.linspace(0.0, 2.0 * np.pi, cols)
    ct, st = np.cos(theta), np.sin(theta)
    rr, zz, nr, nz, vv = (ring_arr[:, k][:, None] for k in range(5))
    verts = np.stack([rr * ct, rr * st, np.repeat(zz, cols, axis=1)], -1).reshape(-1, 3)
    norms = np.stack([nr * ct, nr * st, np.repeat(nz, cols, axis=1)], -1).reshape(-1, 3)
    u = np.broadcast_to(theta / (2 * np.pi), (len(ring_arr), cols))
    uvs = np.stack([u, np.repeat(vv, cols, axis=1)], -1).reshape(-1, 2)

    faces = []
    j = np.arange(segments)
    for a_ring, b_ring in zip(starts, ends, strict=True):
        a0 = a_ring * cols + j
        a1 = a0 + 1
        b0 = b_ring * cols + j
        b1 = b0 + 1
        faces.append(np.stack([a0, a1, b1], 1))
        faces.append(np.stack([a0, b1, b0], 1))
    f = _drop_degenerate(verts, np.concatenate(faces))
    if smooth_normals:
        norms = compute_vertex_normals(verts, f)
    return make_mesh(verts, norms, f, uvs)


def torus_arc(
    major_radius: float,
    minor_radius: float,
    *,
    arc_start: float = 0.0,
    arc_end: float = 2.0 * np.pi,
    major_segments: int = 32,
    minor_segments: int = 16,
    caps: bool = True,
) -> trimesh.Trimesh:
    """A torus (or an arc of one) in the xy plane, centred at the origin.

    The tube of radius ``minor_radius`` follows the circle of radius
    ``major_radius`` from angle ``arc_start`` to ``arc_end`` (CCW about +z).
    Open arcs get flat end caps when ``caps`` is true.  Rotate/translate the
    result with :func:`transform` (e.g. ``rpy=(pi/2, 0, 0)`` for the xz plane,
    as needed for a mug handle).
    """
    if not (0 < minor_radius < major_radius):
        raise ValueError(
            f"need 0 < minor_radius={minor_radius!r} < major_radius={major_radius!r}"
        )
    if arc_end <= arc_start:
        raise ValueError(f"arc_end={arc_end!r} must be > arc_start={arc_start!r}")
    full = arc_end - arc_start >= 2 * np.pi - 1e-9
    phi = np.linspace(arc_start, arc_end, major_segments + 1)  # along the ring
    psi = np.linspace(0.0, 2 * np.pi, minor_segments + 1)  # around the tube
    P, S = np.meshgrid(phi, psi, indexing="ij")
    radial = np.stack([np.cos(P), np.sin(P), np.zeros_like(P)], -1)
    up = np.array([0.0, 0.0, 1.0])
    n = np.cos(S)[..., None] * radial + np.sin(S)[..., None] * up
    centre = major_radius * radial
    v = centre + minor_radius * n
    # Rows along phi ("right" = d/dphi is the tangent), columns along psi.
    # d/dphi x d/dpsi points outward -> index (i, j) with rows=phi, cols=psi
    # and CCW order (i,j),(i+1,j),(i+1,j+1) is outward; build accordingly.
    rows, cols = P.shape
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (i * cols + j).ravel()
    b = a + cols
    c = b + 1
    d = a + 1
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    uv = np.stack([(P - arc_start) / (arc_end - arc_start), S / (2 * np.pi)], -1)
    mesh = make_mesh(v.reshape(-1, 3), n.reshape(-1, 3), faces, uv.reshape(-1, 2))
    if full or not caps:
        return mesh
    pieces = [mesh]
    for ang, sign in ((arc_start, -1.0), (arc_end, 1.0)):
        tangent = np.array([-np.sin(ang), np.cos(ang), 0.0]) * sign
        rad = np.array([np.cos(ang), np.sin(ang), 0.0])
        c0 = major_radius * rad
        ring = c0 + minor_radius * (np.cos(psi[:-1])[:, None] * rad + np.sin(psi[:-1])[:, None] * up)
        verts = np.vstack([c0, ring])
        m = len(ring)
        k = np.arange(m)
        cap_f = np.stack([np.zeros(m, int), 1 + k, 1 + (k + 1) % m], 1)
        # Orient the fan to face along `tangent`.
        p = verts[cap_f[0]]
        if np.cross(p[1] - p[0], p[2] - p[0]) @ tangent < 0:
            cap_f = cap_f[:, [0, 2, 1]]
        cap_uv = np.full((m + 1, 2), 0.5)
        pieces.append(make_mesh(verts, np.tile(tangent, (m + 1, 1)), cap_f, cap_uv))
    return merge(pieces)


def uv_sphere(
    radius: float = 1.0,
    *,
    radii: Sequence[float] | None = None,
    n_lat: int = 24,
    n_lon: int = 48,
    radial_fn: Callable[[np.ndarray], np.ndarray] | None = None,
) -> trimesh.Trimesh:
    """A UV sphere / ellipsoid centred at the origin with poles on the z axis.

    The surface point for unit direction ``d`` is
    ``d * radii * (1 + radial_fn(d))`` where ``radii = radius * (1, 1, 1)``
    unless given explicitly.  ``radial_fn`` maps an (N, 3) array of unit
    directions to an (N,) array of relative radius offsets (e.g. noise for
    fruit dimples); it must keep ``1 + radial_fn(d) > 0``.

    Normals are recomputed from the (possibly deformed) surface and are
    seamless across the UV seam and at the poles.  UVs: ``u`` = longitude/2pi,
    ``v`` = 0 at the south pole, 1 at the north pole.
    """
    if n_lat < 2 or n_lon < 3:
        raise ValueError(f"need n_lat >= 2 and n_lon >= 3, got {n_lat!r}, {n_lon!r}")
    ax = np.full(3, float(radius)) if radii is None else np.asarray(radii, dtype=np.float64)
    if ax.shape != (3,) or np.any(ax <= 0):
        raise ValueError(f"radii must be 3 positive numbers, got {radii!r} (radius={radius!r})")
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)  # rows: south -> north
    lon = np.linspace(0.0, 2 * np.pi, n_lon + 1)
    LA, LO = np.meshgrid(lat, lon, indexing="ij")
    d = np.stack([np.cos(LA) * np.cos(LO), np.cos(LA) * np.sin(LO), np.sin(LA)], -1).reshape(-1, 3)
    # Snap pole directions exactly.
    d[np.abs(d[:, 2]) > 1 - 1e-12, :2] = 0.0
    d = _normalize(d)
    scale = np.ones(len(d))
    if radial_fn is not None:
        off = np.asarray(radial_fn(d), dtype=np.float64).reshape(-1)
        if off.shape != (len(d),):
            raise ValueError(f"radial_fn returned shape {off.shape}, expected ({len(d)},)")
        if np.any(1 + off <= 0):
            raise ValueError(f"radial_fn makes the radius non-positive (min offset {off.min()!r})")
        scale = 1 + off
    v = d * ax * scale[:, None]
    # Rows go up (north), columns go east (+lon).  east x north = outward, so
    # (i,j) -> (i,j+1) -> (i+1,j+1) is CCW from outside.
    faces = _drop_degenerate(v, _grid_faces(n_lat + 1, n_lon + 1))
    normals = compute_vertex_normals(v, faces)
    uv = np.stack([LO / (2 * np.pi), (LA + np.pi / 2) / np.pi], -1).reshape(-1, 2)
    return make_mesh(v, normals, faces, uv)
