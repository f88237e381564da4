"""A triangle mesh as a solid: its vertices welded so a closed surface is
watertight, and the test that every piece of it is closed. Shared by the
cavity test (world/container.py) and the collision pieces
(world/convex_decomposition.py, world/convex_cuts.py)."""

from __future__ import annotations

import numpy as np


def closed_solid(mesh, scale: float):
    """`mesh` (a trimesh.Trimesh) scaled, with the vertices that texture seams
    and normals split merged again, so a closed surface is watertight."""
    import trimesh

    solid = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float) * scale,
                            np.asarray(mesh.faces), process=True)
    solid.merge_vertices(merge_tex=True, merge_norm=True)
    return solid


def is_closed(solid) -> bool:
    """Every connected piece of `solid` is watertight (a union of closed
    pieces that touch, like a mug's handle bars, is not watertight as one
    trimesh but still bounds a solid)."""
    return bool(solid.is_watertight) or all(
        piece.is_watertight for piece in solid.split(only_watertight=False))
