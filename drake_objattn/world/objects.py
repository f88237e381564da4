"""Adds procedural objects (world/shapes.py) and user meshes to a plant.

The visual mesh of a ProceduralObject is written once as OBJ (+ MTL + PNG) to
a cache directory keyed by its content hash, so identical objects share files
and a rebuilt scenario reuses them. Collision is the object's list of
primitives (concave objects such as mugs and the bottle are many boxes, so
their cavities stay open for the almonds). Mass properties come from Drake
(CalcSpatialInertia of the collision shapes, scaled to the object's mass).

A user mesh (scenario `kind: mesh`) is rewritten once into the cache as an
OBJ with normals, keeping its MTL colours and textures; it collides as the
convex parts of a CoACD decomposition (world/convex_decomposition.py), one
Drake `Convex` each, its inertia that of those parts at uniform density, and
a container also gets its cavity (world/container.py) for the almond count.
"""

from __future__ import annotations

import dataclasses
import hashlib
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
    Rgba,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import CalcSpatialInertia, RigidBody, SpatialInertia

from drake_objattn.cache_paths import mesh_cache_dir
from drake_objattn.world.container import ContainerCavity
from drake_objattn.world.convex_decomposition import DecompositionOptions
from drake_objattn.world.mesh import uvs_of, write_obj
from drake_objattn.world.shapes import (
    BoxPrimitive,
    CylinderPrimitive,
    ProceduralObject,
    SpherePrimitive,
)

DEFAULT_FRICTION = CoulombFriction(static_friction=0.7, dynamic_friction=0.5)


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
) -> RigidBody:
    """A new model instance named `instance_name` with one body carrying the
    object's mesh (visual + perception) and collision primitives."""
    instance = plant.AddModelInstance(instance_name)
    body = plant.AddRigidBody(instance_name, instance, spatial_inertia_of(obj))
    register_procedural_geometry(plant, body, obj)
    return body


def register_procedural_geometry(
    plant: MultibodyPlant,
    body: RigidBody,
    obj: ProceduralObject,
    *,
    X_BO: RigidTransform | None = None,
    point_stiffness: float | None = None,
) -> None:
    """Registers `obj`'s visual mesh and collision primitives on `body`, the
    object frame O at X_BO in the body frame (identity by default), with the
    object's own friction or DEFAULT_FRICTION, and with `point_stiffness`
    [N/m] the point contact stiffness of its primitives (else Drake's
    default)."""
    from pydrake.geometry import AddContactMaterial, ProximityProperties

    X_BO = X_BO or RigidTransform()
    friction = DEFAULT_FRICTION if obj.friction is None else CoulombFriction(*obj.friction)
    register_mesh_visual(plant, body, write_object_mesh(obj), name=f"{obj.name}_visual",
                         X_BG=X_BO)
    material = friction
    if point_stiffness is not None:
        if not point_stiffness > 0:
            raise ValueError(f"point_stiffness={point_stiffness!r} must be > 0")
        material = ProximityProperties()
        AddContactMaterial(dissipation=None, point_stiffness=point_stiffness,
                           friction=friction, properties=material)
    for i, primitive in enumerate(obj.collision):
        shape, X_OG = _primitive_shape(primitive)
        plant.RegisterCollisionGeometry(body, X_BO @ X_OG, shape, f"{obj.name}_collision{i}",
                                        material)


def register_mesh_visual(plant: MultibodyPlant, body: RigidBody, mesh_path: Path, *,
                         name: str, X_BG: RigidTransform, scale: float = 1.0,
                         rgba=None) -> None:
    """An OBJ as illustration + perception geometry. Without `rgba` no diffuse
    colour is set: the MTL (Kd, map_Kd) carries colour and texture. The label
    image shows the body index, as for MultibodyPlant's own defaults."""
    instance = GeometryInstance(X_BG, Mesh(str(mesh_path), scale), name)
    illustration, perception = IllustrationProperties(), PerceptionProperties()
    if rgba is not None:
        colour = Rgba(*np.asarray(rgba, dtype=float))
        illustration.AddProperty("phong", "diffuse", colour)
        perception.AddProperty("phong", "diffuse", colour)
    instance.set_illustration_properties(illustration)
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


#: How a user mesh collides: "decomposition" = the convex parts of CoACD
#: (concave shapes keep their hollows), "hull" = its convex hull.
USER_MESH_COLLISIONS = ("decomposition", "hull")


@dataclasses.dataclass(frozen=True)
class UserMesh:
    """A user's mesh file as it sits on the table: its lowest collision point at z = 0."""

    path: Path  # the render-ready OBJ (normals, MTL, textures) in the cache
    scale: float
    lowest_z: float  # of the scaled collision geometry, in its own frame
    half_extent_xy: float  # bounding circle radius about the origin, for placement
    # Collision: (OBJ path, scale) of each convex piece; Drake's Convex of each.
    collision: tuple[tuple[Path, float], ...] = ()
    collision_method: str = "hull"  # "coacd" or "hull"
    # The file brings its own colour or texture (an MTL), so `rgba` is unused.
    has_material: bool = False
    # For a container (mesh.container: true): where poured things count as in.
    cavity: ContainerCavity | None = None
    # Every piece of the mesh's surface is closed: its inertia comes from the
    # volume it bounds, not from the collision pieces'.
    closed: bool = False


def inspect_user_mesh(path: Path, scale: float, *, collision: str = "decomposition",
                      options: DecompositionOptions | None = None,
                      container: bool = False) -> UserMesh:
    """Loads any mesh file trimesh reads (OBJ, STL, PLY, glTF/GLB, ...), with
    or without normals, and finds its collision pieces, resting height and
    footprint. Drake's renderer needs an OBJ with vertex normals, so the
    mesh is rewritten once as one (normals computed where missing, UVs,
    materials and textures kept) into the mesh cache, keyed by the file's
    content; that copy is what the plant sees. `collision`: one of
    USER_MESH_COLLISIONS (decomposition: world/convex_decomposition.py).
    `container`: also find its cavity (world/container.py); a mesh without
    one is a ValueError."""
    import trimesh

    from drake_objattn.world.convex_decomposition import convex_parts
    from drake_objattn.world.solid import closed_solid, is_closed

    if collision not in USER_MESH_COLLISIONS:
        raise ValueError(f"mesh {path}: collision={collision!r} is not one of "
                         f"{USER_MESH_COLLISIONS}")
    path = Path(path)
    digest = hashlib.sha1(path.read_bytes()).hexdigest()[:16]
    ready = mesh_cache_dir() / f"user_{path.stem}_{digest}" / "mesh.obj"
    if not ready.exists():
        _write_render_ready_obj(path, ready)
    surface = trimesh.load(str(ready), force="mesh", process=False)
    if collision == "hull":
        pieces, method = ((ready, float(scale)),), "hull"
    else:
        parts = convex_parts(surface, scale=scale, stem=path.stem,
                             options=options or DecompositionOptions())
        pieces, method = tuple((p, 1.0) for p in parts.paths), parts.method
    vertices = np.concatenate([_hull_vertices(p, s) for p, s in pieces])
    if vertices.size == 0:
        raise ValueError(f"mesh {path} has no vertices")
    hull = _hull_vertices(ready, scale)
    cavity = None
    if container:
        cavity = ContainerCavity.from_mesh(surface, scale=scale, name=str(path))
    return UserMesh(
        path=ready,
        scale=scale,
        lowest_z=float(vertices[:, 2].min()),
        half_extent_xy=float(np.linalg.norm(hull[:, :2], axis=1).max()),
        collision=pieces,
        collision_method=method,
        has_material="\nmtllib " in "\n" + ready.read_text(),
        cavity=cavity,
        closed=is_closed(closed_solid(surface, scale)),
    )


def _hull_vertices(path: Path, scale: float) -> np.ndarray:
    hull = Convex(str(path), scale).GetConvexHull()
    return np.array([hull.vertex(i) for i in range(hull.num_vertices())]).reshape(-1, 3)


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
    _check_textures_loaded(source, mesh)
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


def _check_textures_loaded(source: Path, mesh) -> None:
    """An OBJ whose MTL names a texture (map_Kd) that trimesh did not load
    (missing, or outside the OBJ's folder, which trimesh refuses) would render
    untextured without a word: a ValueError naming the MTL and image instead."""
    if source.suffix.lower() != ".obj":
        return
    wanted = []
    for line in source.read_text(errors="replace").splitlines():
        if line.startswith("mtllib "):
            mtl = source.parent / line.split(maxsplit=1)[1].strip()
            if mtl.is_file():
                wanted += [(mtl, row.split(maxsplit=1)[1].strip())
                           for row in mtl.read_text(errors="replace").splitlines()
                           if row.strip().startswith("map_Kd ") and len(row.split()) > 1]
    material = getattr(mesh.visual, "material", None)
    loaded = getattr(material, "image", None) is not None or getattr(
        material, "baseColorTexture", None) is not None
    if wanted and not loaded:
        mtl, image = wanted[0]
        raise ValueError(f"mesh {source}: the texture {image!r} named in {mtl} did not load "
                         f"(it must exist inside {source.parent})")


def add_user_mesh_body(
    plant: MultibodyPlant,
    mesh: UserMesh,
    *,
    instance_name: str,
    rgba,
    mass: float,
) -> RigidBody:
    """A body with the user's mesh as visual (its own MTL colours and
    textures, else `rgba`) and one `Convex` collision geometry per piece.
    Inertia: `mass` spread uniformly over the volume the mesh bounds when it
    is closed (Drake's CalcSpatialInertia of the Mesh), else over the volume
    of the pieces (CalcSpatialInertia of each, summed; CoACD's pieces barely
    overlap). A container's column pieces fill its handle's hole: the exported
    brown mug's centre of mass was 6.1 mm off its axis toward the handle
    from its pieces, 3.1 mm from its mesh (3.6 mm from the preset's
    primitives)."""
    if not mesh.collision:
        raise ValueError(f"mesh {mesh.path}: no collision pieces")
    total = SpatialInertia.Zero()
    if mesh.closed:
        total = CalcSpatialInertia(Mesh(str(mesh.path), mesh.scale), 1.0)
    else:
        for path, scale in mesh.collision:
            total += CalcSpatialInertia(Convex(str(path), scale), 1.0)
    instance = plant.AddModelInstance(instance_name)
    body = plant.AddRigidBody(instance_name, instance, _scaled_to_mass(total, mass))
    register_mesh_visual(plant, body, mesh.path, name=f"{instance_name}_visual",
                         X_BG=RigidTransform(), scale=mesh.scale,
                         rgba=None if mesh.has_material else rgba)
    for i, (path, scale) in enumerate(mesh.collision):
        plant.RegisterCollisionGeometry(body, RigidTransform(), Convex(str(path), scale),
                                        f"{instance_name}_collision{i}", DEFAULT_FRICTION)
    return body
