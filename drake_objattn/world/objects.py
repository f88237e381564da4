"""Adds procedural objects (world/shapes.py) and user meshes to a plant.

The visual mesh of a ProceduralObject is written once as OBJ (+ MTL + PNG) to
a cache directory keyed by its content hash, so identical objects share files
and a rebuilt scenario reuses them. Collision is the object's list of
primitives (concave objects such as mugs and the bottle are many boxes, so
their cavities stay open for the almonds). Mass properties come from Drake
(CalcSpatialInertia of the collision shapes, scaled to the object's mass).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    Box,
    Convex,
    Cylinder,
    GeometryInstance,
    IllustrationProperties,
    Mesh,
    PerceptionProperties,
    RenderLabel,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import CalcSpatialInertia, RigidBody, SpatialInertia

from drake_objattn.world.mesh import uvs_of, write_obj
from drake_objattn.world.shapes import (
    BoxPrimitive,
    CylinderPrimitive,
    ProceduralObject,
    SpherePrimitive,
)

DEFAULT_FRICTION = CoulombFriction(static_friction=0.7, dynamic_friction=0.5)


def mesh_cache_dir() -> Path:
    """Where generated meshes live: $DRAKE_OBJATTN_CACHE or ~/.cache/drake_objattn."""
    root = os.environ.get("DRAKE_OBJATTN_CACHE") or Path.home() / ".cache" / "drake_objattn"
    path = Path(root) / "meshes"
    path.mkdir(parents=True, exist_ok=True)
    return path


def write_object_mesh(obj: ProceduralObject) -> Path:
    """The OBJ file of `obj`'s visual mesh (written on first use)."""
    return write_textured_mesh(obj.visual, texture=obj.texture, rgba=obj.rgba, stem=obj.family)


def spatial_inertia_of(obj: ProceduralObject) -> SpatialInertia:
    """`obj.mass` spread uniformly over the volume of its collision primitives
    (overlaps counted twice), about the object frame's origin: Drake's
    CalcSpatialInertia of each shape at unit density, moved into the object
    frame and summed, then scaled to the mass."""
    if not obj.collision:
        raise ValueError(f"object {obj.name!r} has no collision primitives")
    total = SpatialInertia.Zero()
    for primitive in obj.collision:
        total += _shape_inertia_in(primitive)
    return _scaled_to_mass(total, obj.mass)


def _shape_inertia_in(primitive) -> SpatialInertia:
    """Unit-density spatial inertia of `primitive` about, and expressed in, the object frame."""
    shape, X_OG = _primitive_shape(primitive)
    M_GGo_G = CalcSpatialInertia(shape, 1.0)
    return M_GGo_G.ReExpress(X_OG.rotation()).Shift(-X_OG.translation())


def _scaled_to_mass(M_unit_density: SpatialInertia, mass: float) -> SpatialInertia:
    """The same geometry (centre of mass, unit inertia) carrying `mass`."""
    if mass <= 0:
        raise ValueError(f"mass={mass!r} must be positive")
    return SpatialInertia(mass, M_unit_density.get_com(), M_unit_density.get_unit_inertia())


def _primitive_shape(p):
    if isinstance(p, BoxPrimitive):
        return Box(*p.size), RigidTransform(RollPitchYaw(p.rpy), np.asarray(p.xyz))
    if isinstance(p, CylinderPrimitive):
        return Cylinder(p.radius, p.length), RigidTransform(RollPitchYaw(p.rpy), np.asarray(p.xyz))
    if isinstance(p, SpherePrimitive):
        return Sphere(p.radius), RigidTransform(np.asarray(p.xyz))
    raise TypeError(f"unknown collision primitive {p!r}")


def add_procedural_body(
    plant: MultibodyPlant,
    obj: ProceduralObject,
    *,
    instance_name: str,
    friction: CoulombFriction = DEFAULT_FRICTION,
) -> RigidBody:
    """A new model instance named `instance_name` with one body carrying the
    object's mesh (visual + perception) and collision primitives."""
    instance = plant.AddModelInstance(instance_name)
    body = plant.AddRigidBody(instance_name, instance, spatial_inertia_of(obj))
    register_procedural_geometry(plant, body, obj, friction=friction)
    return body


def register_procedural_geometry(
    plant: MultibodyPlant,
    body: RigidBody,
    obj: ProceduralObject,
    *,
    X_BO: RigidTransform | None = None,
    friction: CoulombFriction = DEFAULT_FRICTION,
) -> None:
    """Registers `obj`'s visual mesh and collision primitives on `body`, the
    object frame O at X_BO in the body frame (identity by default)."""
    X_BO = X_BO or RigidTransform()
    register_mesh_visual(plant, body, write_object_mesh(obj), name=f"{obj.name}_visual",
                         X_BG=X_BO)
    for i, primitive in enumerate(obj.collision):
        shape, X_OG = _primitive_shape(primitive)
        plant.RegisterCollisionGeometry(body, X_BO @ X_OG, shape, f"{obj.name}_collision{i}",
                                        friction)


def register_mesh_visual(plant: MultibodyPlant, body: RigidBody, mesh_path: Path, *,
                         name: str, X_BG: RigidTransform) -> None:
    """An OBJ as illustration + perception geometry. No diffuse colour is set:
    the MTL (Kd, map_Kd) carries colour and texture. The label image shows the
    body index, as for MultibodyPlant's own defaults."""
    instance = GeometryInstance(X_BG, Mesh(str(mesh_path)), name)
    instance.set_illustration_properties(IllustrationProperties())
    perception = PerceptionProperties()
    perception.AddProperty("label", "id", RenderLabel(int(body.index())))
    instance.set_perception_properties(perception)
    plant.RegisterVisualGeometry(body, instance)


def write_textured_mesh(mesh, *, texture, rgba, stem: str) -> Path:
    """A cached OBJ of a TriMesh with an optional texture, keyed by content."""
    h = hashlib.sha1()
    arrays = [mesh.vertices, mesh.vertex_normals, mesh.faces, np.asarray(rgba, dtype=float)]
    arrays += [a for a in (uvs_of(mesh), texture) if a is not None]
    for array in arrays:
        h.update(np.ascontiguousarray(array).tobytes())
    path = mesh_cache_dir() / f"{stem}_{h.hexdigest()[:16]}.obj"
    if not path.is_file():
        write_obj(mesh, path, texture=texture, rgba=rgba)
    return path


@dataclasses.dataclass(frozen=True)
class UserMesh:
    """A user's mesh file as it sits on the table: bottom at z = 0."""

    path: Path
    scale: float
    lowest_z: float  # of the scaled mesh, in its own frame
    half_extent_xy: float  # bounding circle radius, for placement


def inspect_user_mesh(path: Path, scale: float) -> UserMesh:
    """Loads any mesh file trimesh reads (OBJ, STL, PLY, glTF/GLB, ...), with
    or without normals, and finds its resting height and footprint. Drake's
    renderer needs an OBJ with vertex normals, so the mesh is rewritten once
    as one (normals computed where missing, UVs, materials and textures
    kept) into the mesh cache, keyed by the file's content; that copy is what
    the plant sees."""
    import hashlib

    path = Path(path)
    digest = hashlib.sha1(path.read_bytes()).hexdigest()[:16]
    ready = mesh_cache_dir() / f"user_{path.stem}_{digest}" / "mesh.obj"
    if not ready.exists():
        _write_render_ready_obj(path, ready)
    hull = Convex(str(ready), scale).GetConvexHull()
    vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    if vertices.size == 0:
        raise ValueError(f"mesh {path} has no vertices")
    return UserMesh(
        path=ready,
        scale=scale,
        lowest_z=float(vertices[:, 2].min()),
        half_extent_xy=float(np.linalg.norm(vertices[:, :2], axis=1).max()),
    )


def _write_render_ready_obj(source: Path, target: Path) -> None:
    """`source` as an OBJ with normals (+ MTL/PNG) in `target`'s folder, atomically."""
    import shutil
    import tempfile

    import trimesh

    try:
        mesh = trimesh.load(str(source), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise ValueError(f"mesh {source}: not a mesh file trimesh can read ({exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"mesh {source} has no faces")
    target.parent.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".user_", dir=target.parent.parent))
    try:
        mesh.export(str(tmp / target.name), file_type="obj", include_normals=True)
        try:
            tmp.rename(target.parent)
        except OSError:  # another process wrote the same content first
            pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def add_user_mesh_body(
    plant: MultibodyPlant,
    mesh: UserMesh,
    *,
    instance_name: str,
    rgba,
    mass: float,
) -> RigidBody:
    """A body with the user's mesh as visual and its convex hull as collision.
    Inertia: `mass` spread uniformly over the convex hull (Drake)."""
    hull = Convex(str(mesh.path), mesh.scale)
    instance = plant.AddModelInstance(instance_name)
    body = plant.AddRigidBody(instance_name, instance,
                              _scaled_to_mass(CalcSpatialInertia(hull, 1.0), mass))
    plant.RegisterVisualGeometry(body, RigidTransform(), Mesh(str(mesh.path), mesh.scale),
                                 f"{instance_name}_visual", np.asarray(rgba, dtype=float))
    plant.RegisterCollisionGeometry(body, RigidTransform(), Convex(str(mesh.path), mesh.scale),
                                    f"{instance_name}_collision", DEFAULT_FRICTION)
    return body

