"""Convex pieces by cutting a closed mesh with planes, no search.

- quarter_support_parts: each piece an object stands on cut into four
  quarters (four support points for Drake's point contact).
- container_columns: a container cut once just above its cavity's floor
  (cavity_floor), both parts into vertical columns on a square grid, each
  piece collided as its hull (why: world/convex_decomposition.py).
"""

from __future__ import annotations

import numpy as np

from drake_objattn.world.container import ContainerCavity, inside_solid

#: Pieces reaching within SUPPORT_BAND [m] of the lowest point carry the
#: object; those at least SUPPORT_MIN_SIZE [m] wide are quartered.
SUPPORT_BAND = 0.002
SUPPORT_MIN_SIZE = 0.02


def quarter_support_parts(pieces: list[tuple[np.ndarray, np.ndarray]]
                          ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each piece the object stands on (reaching within SUPPORT_BAND of the
    lowest point) and at least SUPPORT_MIN_SIZE wide in x and y is cut into
    four convex quarters by the vertical planes through its centre. Drake's
    point contact gives one contact point per pair of geometries, so a
    flat-bottomed object standing on a single piece rocks and walks on the
    table (measured: an exported mug on its one base piece slid 14 mm in 1 s
    under falling almonds); four pieces give four support points."""
    import trimesh

    lowest = min(float(v[:, 2].min()) for v, _ in pieces)
    out = []
    for vertices, faces in pieces:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        if lo[2] > lowest + SUPPORT_BAND or min(hi[:2] - lo[:2]) < SUPPORT_MIN_SIZE:
            out.append((vertices, faces))
            continue
        piece = trimesh.Trimesh(vertices, faces, process=True).convex_hull
        centre = (lo + hi) / 2
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                quarter = _clip_convex(piece, centre, np.array([sx, 0.0, 0.0]))
                quarter = quarter and _clip_convex(quarter, centre, np.array([0.0, sy, 0.0]))
                if quarter is not None:
                    out.append((quarter.vertices, quarter.faces))
    return out


def _clip_convex(hull, point: np.ndarray, normal: np.ndarray):
    """The part of a convex trimesh on the side of the plane (point, normal)
    that `normal` points to, as a convex hull; None when it has no volume."""

    side = (hull.vertices - point) @ normal
    kept = [hull.vertices[side >= 0]]
    a, b = hull.edges_unique.T
    crossing = (side[a] > 0) != (side[b] > 0)
    a, b = a[crossing], b[crossing]
    t = (side[a] / (side[a] - side[b]))[:, None]
    kept.append(hull.vertices[a] + t * (hull.vertices[b] - hull.vertices[a]))
    return _hull_or_none(np.concatenate(kept), min_volume=1e-12)


def _hull_or_none(points: np.ndarray, *, min_volume: float):
    """The convex hull (a trimesh) of `points`, or None when it has at most
    `min_volume` [m^3] or qhull cannot make one."""
    import trimesh

    if len(points) < 4:
        return None
    try:
        hull = trimesh.convex.convex_hull(points)
    except Exception:  # qhull refuses flat or degenerate point sets
        return None
    return hull if hull.volume > min_volume else None


#: Bumped when container_columns computes other pieces from the same input,
#: so that parts cached by an earlier revision are not reused.
COLUMNS_REVISION = 3
#: The floor search's height step [m] and how far above the lowest point
#: found in the cavity the floor cut goes (the floor piece's hull then
#: reaches at most this much into the cavity).
FLOOR_STEP, FLOOR_CUT_ABOVE = 0.001, 0.0005


def container_columns(solid, width: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces of a container (a closed trimesh, its frame's z up): in
    each column of a `width` grid over its bounding box, the hull of what
    lies below its cavity's floor and the hull of what lies above it. (The
    floor in columns too: each piece on the table is a support point of
    Drake's point contact, and a base of four quarters let the mug walk a
    few mm under falling almonds.)"""
    floor = cavity_floor(solid) + FLOOR_CUT_ABOVE
    triangles = np.asarray(solid.triangles, dtype=float)
    lo, hi = solid.bounds
    below = _clip(triangles, 2, floor, keep_above=False)
    above = _clip(triangles, 2, floor, keep_above=True)
    xs, ys = (np.linspace(lo[k], hi[k], max(1, int(np.ceil((hi[k] - lo[k]) / width))) + 1)
              for k in (0, 1))
    # The one kind of corner of a piece that is not on the clipped surface:
    # where a vertical grid line meets the floor cut inside the solid.
    corners = np.stack(np.meshgrid(xs, ys, [floor], indexing="ij"), -1).reshape(-1, 3)
    inside = inside_solid(solid, corners).reshape(len(xs), len(ys))
    pieces = []
    for part in (below, above):
        for i in range(len(xs) - 1):
            strip = _clip(_clip(part, 0, xs[i], keep_above=True), 0, xs[i + 1], keep_above=False)
            for j in range(len(ys) - 1):
                cell = _clip(_clip(strip, 1, ys[j], keep_above=True), 1, ys[j + 1],
                             keep_above=False)
                extra = [np.array([xs[a], ys[b], floor]) for a in (i, i + 1)
                         for b in (j, j + 1) if inside[a, b]]
                pieces.append(_hull_of(cell + ([np.array(extra)] if extra and cell else [])))
    pieces = [p for p in pieces if p is not None]
    if not pieces:
        raise ValueError("cutting it into columns left no piece with volume")
    return pieces


def cavity_floor(solid) -> float:
    """The height [m] of the lowest point of `solid`'s cavity (on a grid over
    its bounding box, to FLOOR_STEP / 10 in z), ValueError when it has none."""
    cavity = ContainerCavity.from_mesh(solid)
    lo, hi = solid.bounds
    xs, ys = (np.linspace(lo[k], hi[k], 13)[1:-1] for k in (0, 1))
    xy = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    def any_in(z):
        return cavity.contains(np.column_stack([xy, np.full(len(xy), z)])).any()

    for z in np.arange(lo[2], hi[2], FLOOR_STEP):
        if any_in(z):  # then to a tenth of the step below it
            fine = np.linspace(z - FLOOR_STEP, z, 11)[1:]
            return float(next(f for f in fine if any_in(f)))
    raise ValueError("no point of a grid over it lies in its cavity")


def _clip(polygons, axis: int, value: float, *, keep_above: bool):
    """The parts of `polygons` (a list of (k, 3) arrays, or an (N, 3, 3)
    array of triangles) on one side of the plane x[axis] = value
    (Sutherland-Hodgman)."""
    out = []
    for poly in polygons:
        side = (poly[:, axis] - value) if keep_above else (value - poly[:, axis])
        if (side >= 0).all():
            out.append(poly)
            continue
        if (side < 0).all():
            continue
        kept = []
        for i in range(len(poly)):
            j = (i + 1) % len(poly)
            if side[i] >= 0:
                kept.append(poly[i])
            if (side[i] >= 0) != (side[j] >= 0):
                kept.append(poly[i] + side[i] / (side[i] - side[j]) * (poly[j] - poly[i]))
        if len(kept) >= 3:
            out.append(np.asarray(kept))
    return out


def _hull_of(polygons):
    """(vertices, faces) of the hull of the polygons' corners, or None when
    they span no volume (the clipped surface of a solid: its hull is the
    hull of the solid's piece, whose cut faces have their corners on it)."""
    hull = _hull_or_none(np.concatenate(polygons), min_volume=1e-9) if polygons else None
    return None if hull is None else (hull.vertices, hull.faces)
