"""The cavity of a container mesh: where poured things count as "in".

A point p (in the container's frame, z up) is in the cavity when
  - it is no higher than RIM_TOLERANCE above the rim (the mesh's top), like
    the preset mugs' count, which accepts a heap 1 cm over the rim;
  - the container surrounds it: a ray straight down and NUM_SIDE_RAYS rays
    in the horizontal plane, all from p (from just below the rim for points
    above it), hit the mesh. The open top is what lets things in; the side
    rays keep out the loop of a handle (rays along the loop's plane escape)
    and the outside of the wall;
  - it is not inside the solid (for a closed mesh: an odd number of
    crossings of one connected piece's faces along the downward ray, so that
    overlapping pieces such as a handle's bars count too), so the wall
    itself is not cavity.

It is a property of the geometry only, so any mesh that holds things has one;
ContainerCavity.from_mesh refuses a mesh without any (see has_cavity_error).
For the procedural mugs it agrees with their preset cylinder test
(tests/world/test_container.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: Points up to this far above the rim still count (as for the preset mugs).
RIM_TOLERANCE = 0.01
#: Horizontal rays per point; the angles are offset so that no ray runs along
#: the x or y axis (where the edges of boxy meshes lie).
NUM_SIDE_RAYS = 8
_SIDE_ANGLE_OFFSET = 0.1234
#: The "down" ray is tilted a little for the same reason.
_DOWN = np.array([0.00123, 0.00217, -1.0]) / np.linalg.norm([0.00123, 0.00217, -1.0])


@dataclasses.dataclass(frozen=True)
class ContainerCavity:
    """A container's triangles (object frame, scaled) and its rim height."""

    triangles: np.ndarray  # (T, 3, 3)
    piece: np.ndarray  # (T,) index of the connected piece each triangle belongs to
    rim_z: float  # highest point of the mesh
    floor_z: float  # lowest point of the mesh
    closed: bool  # every piece watertight: the inside-the-solid test applies

    @staticmethod
    def from_mesh(mesh, *, scale: float = 1.0, name: str = "mesh") -> ContainerCavity:
        """From a trimesh.Trimesh; ValueError when the mesh has no cavity."""
        from drake_objattn.world.solid import closed_solid, is_closed

        solid = closed_solid(mesh, scale)
        cavity = ContainerCavity(
            triangles=np.asarray(solid.triangles, dtype=float), piece=_piece_of_faces(solid),
            rim_z=float(solid.bounds[1][2]), floor_z=float(solid.bounds[0][2]),
            closed=is_closed(solid))
        error = cavity.has_cavity_error(solid.bounds)
        if error:
            raise ValueError(f"mesh {name}: container: true, but {error}")
        return cavity

    def has_cavity_error(self, bounds) -> str:
        """'' when some point of a grid over the bounding box is in the cavity."""
        lo, hi = np.asarray(bounds, dtype=float)
        axes = [np.linspace(lo[k], hi[k], 9)[1:-1] for k in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        if self.contains(grid).any():
            return ""
        return "no point of it is surrounded by the mesh below its rim (is it open at the top?)"

    def contains(self, p_O: np.ndarray) -> np.ndarray:
        """(N,) bools: which of the points (N, 3) in the object frame are in the cavity."""
        p = np.atleast_2d(np.asarray(p_O, dtype=float)).copy()
        inside = p[:, 2] <= self.rim_z + RIM_TOLERANCE
        p[:, 2] = np.minimum(p[:, 2], self.rim_z - 1e-3)
        down_hits = _ray_hits(self.triangles, p, _DOWN, self.piece)  # (N, pieces)
        inside &= down_hits.sum(axis=1) > 0
        if self.closed:  # inside a piece = an odd number of its faces below
            inside &= ~(down_hits % 2 == 1).any(axis=1)
        for k in range(NUM_SIDE_RAYS):
            if not inside.any():
                break
            angle = _SIDE_ANGLE_OFFSET + 2 * np.pi * k / NUM_SIDE_RAYS
            direction = np.array([np.cos(angle), np.sin(angle), 0.0])
            rows = np.flatnonzero(inside)
            hits = _ray_hits(self.triangles, p[rows], direction, self.piece)
            inside[rows] &= hits.sum(axis=1) > 0
        return inside


def inside_solid(solid, points: np.ndarray) -> np.ndarray:
    """(N,) bools: which points lie inside one of the closed pieces of
    `solid` (a trimesh; an odd number of a piece's faces below them)."""
    hits = _ray_hits(np.asarray(solid.triangles, dtype=float),
                     np.atleast_2d(np.asarray(points, dtype=float)), _DOWN,
                     _piece_of_faces(solid))
    return (hits % 2 == 1).any(axis=1)


def _piece_of_faces(solid) -> np.ndarray:
    """(F,) the index of the connected piece each face of `solid` belongs to."""
    piece = np.zeros(len(solid.faces), dtype=int)
    for k, faces in enumerate(_face_groups(solid)):
        piece[faces] = k
    return piece


def _face_groups(solid) -> list[np.ndarray]:
    """Face indices of each connected piece of `solid`."""
    import trimesh

    return list(trimesh.graph.connected_components(solid.face_adjacency,
                                                   nodes=np.arange(len(solid.faces))))


def _ray_hits(triangles: np.ndarray, origins: np.ndarray, direction: np.ndarray,
              piece: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(N, pieces): how many triangles of each piece the ray origin + t *
    direction (t > 0) crosses (Moller-Trumbore, vectorised)."""
    v0, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    pvec = np.cross(direction, e2)  # (T, 3)
    det = np.einsum("ij,ij->i", e1, pvec)
    ok = np.abs(det) > 1e-14
    v0, e1, e2, pvec, inv = v0[ok], e1[ok], e2[ok], pvec[ok], 1.0 / det[ok]
    one_hot = np.eye(int(piece.max()) + 1, dtype=int)[piece[ok]]  # (T, pieces)
    counts = np.zeros((len(origins), one_hot.shape[1]), dtype=int)
    for start in range(0, len(origins), chunk):
        o = origins[start:start + chunk]
        tvec = o[:, None, :] - v0[None]  # (n, T, 3)
        u = np.einsum("ntj,tj->nt", tvec, pvec) * inv
        qvec = np.cross(tvec, e1[None])
        v = (qvec @ direction) * inv
        t = np.einsum("ntj,tj->nt", qvec, e2) * inv
        hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        counts[start:start + chunk] = hit.astype(int) @ one_hot
    return counts
