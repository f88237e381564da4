"""Triangle meshes as ``trimesh.Trimesh``: construction, normals, transforms,
merging and OBJ / GLB export.

A mesh here is a ``trimesh.Trimesh`` built with ``process=False`` (vertex
order kept, nothing merged) that carries explicit per-vertex normals
(``mesh.vertex_normals``) and per-vertex UVs (``mesh.visual.uv``).  Vertices
are duplicated along creases and texture seams, so that every vertex has
exactly one normal and one UV.  Conventions:

* Triangles are wound counter-clockwise seen from the side their normals
  point to (the outside of a closed solid).
* UVs follow the OBJ convention: ``v = 0`` is the *bottom* row of the image.
* ``rpy`` follows Drake: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

The procedural surfaces themselves (revolved profiles, tubes, spheres) are
in :mod:`drake_objattn.world.profiles`, the primitive solids (box, cylinder,
cone, capsule, prism) in :mod:`drake_objattn.world.primitives`.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import trimesh
from trimesh.visual import TextureVisuals
from trimesh.visual.material import SimpleMaterial

from drake_objattn.atomic_io import atomic_write

__all__ = [
    "ObjPaths",
    "make_mesh",
    "rpy_to_matrix",
    "compute_vertex_normals",
    "merge",
    "transform",
    "set_uvs",
    "write_obj",
    "write_glb",
]

# One material for every part, so trimesh.util.concatenate keeps the UVs as
# they are (distinct materials would be packed into an atlas, remapping UVs).
# Colour and texture are the object's, attached when the mesh is written.
_PART_MATERIAL = SimpleMaterial(name="material_0")


class ObjPaths(NamedTuple):
    """Files written by :func:`write_obj`."""

    obj: Path
    mtl: Path
    texture: Path | None


def make_mesh(
    vertices: np.ndarray,
    normals: np.ndarray,
    faces: np.ndarray,
    uvs: np.ndarray | None = None,
) -> trimesh.Trimesh:
    """A ``trimesh.Trimesh`` with the given per-vertex normals (normalised
    here) and UVs, vertex order untouched.  Raises ValueError on malformed
    input (shape mismatch, zero normals, bad face indices, non-finite
    vertices)."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if n.shape != v.shape:
        raise ValueError(f"normals shape {n.shape} != vertices shape {v.shape}")
    lengths = np.linalg.norm(n, axis=1)
    if np.any(lengths < 1e-9):
        bad = int(np.argmin(lengths))
        raise ValueError(f"normal of vertex {bad} has zero length: {n[bad]!r}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"face indices must be in [0, {len(v)}), got [{f.min()}, {f.max()}]")
    if not np.all(np.isfinite(v)):
        raise ValueError("vertices contain non-finite values")
    visual = None
    if uvs is not None:
        uv = np.asarray(uvs, dtype=np.float64).reshape(-1, 2)
        if len(uv) != len(v):
            raise ValueError(f"uvs has {len(uv)} rows, expected {len(v)}")
        visual = TextureVisuals(uv=uv, material=_PART_MATERIAL)
    return trimesh.Trimesh(
        vertices=v, faces=f, vertex_normals=n / lengths[:, None], visual=visual, process=False
    )


def uvs_of(mesh: trimesh.Trimesh) -> np.ndarray | None:
    """The (V, 2) UVs of ``mesh``, or None."""
    uv = getattr(mesh.visual, "uv", None)
    return None if uv is None else np.asarray(uv)


def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (Drake convention)."""
    r, p, y = (float(a) for a in rpy)
    return trimesh.transformations.euler_matrix(r, p, y, "sxyz")[:3, :3]


def compute_vertex_normals(
    vertices: np.ndarray, faces: np.ndarray, *, weld_digits: int = 9
) -> np.ndarray:
    """Smooth area-weighted vertex normals, seamless across duplicated vertices.

    Vertices equal to ``weld_digits`` decimals are treated as one (UV seams and
    poles get one shared normal).  Faces must be wound outward.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    _, inverse = trimesh.grouping.unique_rows(v, digits=weld_digits)
    welded = inverse[f]
    p = v[f]
    area_weighted = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # |.| = 2 * area
    summed = trimesh.geometry.index_sparse(int(inverse.max()) + 1, welded).dot(area_weighted)
    out = summed[inverse]
    # Unreferenced or fully degenerate vertices: fall back to the radial direction.
    bad = np.linalg.norm(out, axis=1) < 1e-15
    if np.any(bad):
        out[bad] = v[bad] - v.mean(axis=0)
        out[bad & (np.linalg.norm(out, axis=1) < 1e-15)] = (0.0, 0.0, 1.0)
    return trimesh.util.unitize(out)


def merge(meshes: Sequence[trimesh.Trimesh], *, fill_uv: Sequence[float] = (0.0, 0.0)) -> trimesh.Trimesh:
    """Concatenate meshes into one (``trimesh.util.concatenate``).

    Inputs without UVs get ``fill_uv`` when any input has UVs.
    """
    meshes = list(meshes)
    if not meshes:
        raise ValueError("merge() needs at least one mesh")
    if any(uvs_of(m) is not None for m in meshes):
        meshes = [m if uvs_of(m) is not None else set_uvs(m, fill_uv) for m in meshes]
    return trimesh.util.concatenate(meshes)


def transform(
    mesh: trimesh.Trimesh,
    *,
    xyz: Sequence[float] = (0.0, 0.0, 0.0),
    rpy: Sequence[float] | None = None,
    rotation: np.ndarray | None = None,
    scale: float | Sequence[float] | None = None,
) -> trimesh.Trimesh:
    """A copy of ``mesh`` scaled, then rotated, then translated:
    ``p' = R @ (S * p) + xyz``.  Give the rotation as ``rpy`` or as a 3x3
    ``rotation`` (not both).  trimesh transforms the normals (adjugate) and
    flips the winding of a mirroring transform."""
    if rpy is not None and rotation is not None:
        raise ValueError("give either rpy or rotation, not both")
    R = rpy_to_matrix(rpy) if rpy is not None else (np.eye(3) if rotation is None else np.asarray(rotation, float))
    if R.shape != (3, 3):
        raise ValueError(f"rotation must be 3x3, got shape {R.shape}")
    s = np.ones(3) if scale is None else np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
    if np.any(s == 0):
        raise ValueError(f"scale={scale!r} must be non-zero")
    matrix = np.eye(4)
    matrix[:3, :3] = R * s  # == R @ diag(s)
    matrix[:3, 3] = np.asarray(xyz, dtype=np.float64)
    return mesh.copy(include_cache=True).apply_transform(matrix)


def set_uvs(mesh: trimesh.Trimesh, uvs: np.ndarray | Sequence[float]) -> trimesh.Trimesh:
    """A copy of ``mesh`` with new UVs (an (V, 2) array or one (u, v) pair)."""
    uv = np.asarray(uvs, dtype=np.float64)
    if uv.shape == (2,):
        uv = np.tile(uv, (len(mesh.vertices), 1))
    return make_mesh(mesh.vertices, mesh.vertex_normals, mesh.faces, uv)


# --------------------------------------------------------------------------
# Export
# --------------------------------------------------------------------------

# Precision of the OBJ text: positions to 7 significant digits, normals and
# UVs to 6 decimals.  The arrays are rounded to it before trimesh writes them
# (with enough digits to print the rounded values exactly), which keeps the
# files -- and Drake's renders of them -- as they have always been.
_OBJ_DIGITS = 12


def _rounded(a: np.ndarray, fmt: str) -> np.ndarray:
    """``a`` rounded as ``fmt % x`` prints it (e.g. ``"%.7g"``)."""
    return np.char.mod(fmt, np.asarray(a, dtype=np.float64)).astype(np.float64)


def _check_colour(rgba) -> np.ndarray:
    color = np.asarray((0.8, 0.8, 0.8, 1.0) if rgba is None else rgba, dtype=np.float64)
    if color.shape == (3,):
        color = np.append(color, 1.0)
    if color.shape != (4,) or np.any(color < 0) or np.any(color > 1):
        raise ValueError(f"rgba={rgba!r} must be 3 or 4 floats in [0, 1]")
    return color


def _check_texture(mesh: trimesh.Trimesh, texture) -> np.ndarray | None:
    if texture is None:
        return None
    tex = np.asarray(texture)
    if tex.ndim != 3 or tex.shape[2] != 3 or tex.dtype != np.uint8:
        raise ValueError(
            f"texture must be an (H, W, 3) uint8 RGB array, got shape {tex.shape} dtype {tex.dtype}"
        )
    if uvs_of(mesh) is None:
        raise ValueError("a texture was given but the mesh has no uvs")
    return tex


def write_obj(
    mesh: trimesh.Trimesh,
    path: str | os.PathLike,
    *,
    texture: np.ndarray | None = None,
    rgba: Sequence[float] | None = None,
    material_name: str = "material_0",
) -> ObjPaths:
    """Write ``mesh`` as ``<path>`` (.obj, with ``vn`` and ``vt``) +
    ``<stem>.mtl`` (+ ``<stem>.png``), the OBJ text by trimesh.

    Args:
        mesh: the mesh; must have UVs if ``texture`` is given.
        path: output OBJ path (parent directories are created).
        texture: optional (H, W, 3) uint8 **RGB** image, written as PNG and
            referenced with ``map_Kd``; ``Kd`` is then white (no tint).
        rgba: diffuse colour (floats in [0, 1]); default light grey.  Its alpha
            becomes the MTL ``d``.
        material_name: name used by ``newmtl``/``usemtl``.

    The MTL is written here rather than by trimesh, whose materials keep
    colours as 8-bit and have no alpha.  All files are written atomically;
    PNG and MTL before the OBJ, so an existing OBJ always refers to complete
    companions.
    """
    path = Path(path)
    if path.suffix.lower() != ".obj":
        raise ValueError(f"path={str(path)!r} must end with .obj")
    color = _check_colour(rgba)
    tex = _check_texture(mesh, texture)
    mtl_path = path.with_suffix(".mtl")
    png_path = None
    if tex is not None:
        import cv2  # local import: only needed for textures

        ok, buf = cv2.imencode(".png", np.ascontiguousarray(tex[:, :, ::-1]))
        if not ok:
            raise RuntimeError(f"cv2 failed to encode texture for {str(path)!r}")
        png_path = atomic_write(path.with_suffix(".png"), buf.tobytes())

    kd = (1.0, 1.0, 1.0) if tex is not None else tuple(color[:3])
    mtl = [
        "# generated by drake_objattn.world.mesh",
        f"newmtl {material_name}",
        "Ka {:.6f} {:.6f} {:.6f}".format(*kd),
        "Kd {:.6f} {:.6f} {:.6f}".format(*kd),
        "Ks 0.100000 0.100000 0.100000",
        "Ns 20.000000",
        f"d {color[3]:.6f}",
        "illum 2",
    ]
    if png_path is not None:
        mtl.append(f"map_Kd {png_path.name}")
    atomic_write(mtl_path, ("\n".join(mtl) + "\n").encode())

    uv = uvs_of(mesh)
    out = trimesh.Trimesh(
        vertices=_rounded(mesh.vertices, "%.7g"),
        faces=mesh.faces,
        vertex_normals=_rounded(mesh.vertex_normals, "%.6f"),
        visual=TextureVisuals(uv=None if uv is None else _rounded(uv, "%.6f"),
                              material=SimpleMaterial(name=material_name)),
        process=False,
    )
    out.metadata["name"] = path.stem
    text, _ = trimesh.exchange.obj.export_obj(
        out, include_normals=True, include_texture=uv is not None, return_texture=True,
        write_texture=False, digits=_OBJ_DIGITS, mtl_name=mtl_path.name,
        header="generated by drake_objattn.world.mesh (trimesh)",
    )
    if uv is None:  # no material was exported: reference ours
        text = f"mtllib {mtl_path.name}\nusemtl {material_name}\n" + text
    atomic_write(path, text.encode())
    return ObjPaths(path, mtl_path, png_path)


def write_glb(
    mesh: trimesh.Trimesh,
    path: str | os.PathLike,
    *,
    texture: np.ndarray | None = None,
    rgba: Sequence[float] | None = None,
) -> Path:
    """Write ``mesh`` as a binary glTF (normals, UVs and texture embedded)."""
    from PIL import Image

    path = Path(path)
    color = _check_colour(rgba)
    tex = _check_texture(mesh, texture)
    material = trimesh.visual.material.PBRMaterial(
        baseColorFactor=(1.0, 1.0, 1.0, color[3]) if tex is not None else color,
        baseColorTexture=None if tex is None else Image.fromarray(tex),
        metallicFactor=0.0,
        roughnessFactor=0.8,
    )
    out = mesh.copy()
    out.visual = TextureVisuals(uv=uvs_of(mesh), material=material)
    buf = io.BytesIO(trimesh.exchange.gltf.export_glb(out, include_normals=True))
    return atomic_write(path, buf.getvalue())
