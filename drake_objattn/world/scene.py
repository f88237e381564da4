"""The tabletop world of a Scenario, added to a MultibodyPlant.

Order of the random draws (all from one Generator seeded by
scenario.random_seed): the table texture, then object shapes and placements
in file order, then the clutter count, then each clutter object's shape and
placement.
So adding clutter never moves the task objects.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, Frame, RigidBody, SpatialInertia

from drake_objattn.scenario import ObjectPlacement, Scenario, resolve_path, sample_xy_yaw
from drake_objattn.world import shapes
from drake_objattn.world.container import ContainerCavity
from drake_objattn.world.objects import (
    DEFAULT_FRICTION,
    add_procedural_body,
    add_user_mesh_body,
    inspect_user_mesh,
    register_mesh_visual,
    register_procedural_geometry,
    spatial_inertia_of,
    write_textured_mesh,
)
from drake_objattn.world.pr2 import TOOL_FRAME, Pr2Model, add_pr2
from drake_objattn.world.primitives import box as box_mesh

#: How the held object sits in the tool frame T (x along the fingers, z up
#: when the gripper is level): the bottle's base 9 cm below the grasp point,
#: its axis along T's z.
X_TOOL_BOTTLE = RigidTransform([0.0, 0.0, -0.09])
#: The brush is held by the end of its handle, upright (its frame parallel to
#: T): the bristles hang 6.25 cm below the grasp point, the head 13 cm ahead
#: of it, the bristle line along T's y, so moving T forward sweeps.
X_TOOL_SWEEPER = RigidTransform([0.1332, 0.0, -0.0625])
#: [N/m] Point contact stiffness of an almond's sphere (Drake's default is 1e6
#: per geometry). A 1.2 g sphere that stiff against the arm's bottle made the
#: contact solver's problem badly conditioned: 14.9 Newton iterations per
#: step of a pour, 6.2 at 1e4 (benchmarks/plant_instructions.py). At 1e4 an
#: almond under the other seven sinks 10 um, and one landing at 1 m/s 0.35
#: mm, against its 6 mm radius and the 5 mm walls.
ALMOND_STIFFNESS = 1e4
#: Minimum gap [m] between bounding circles of objects placed from regions.
PLACEMENT_GAP = 0.01
MAX_PLACEMENT_TRIES = 200
#: When an object finds no free spot, the whole layout is drawn again (from
#: the seed and the attempt number) up to this many times.
MAX_SCENE_DRAWS = 20


class NoFreeSpotError(ValueError):
    """An object found no free spot in its region (the layout is redrawn)."""


@dataclasses.dataclass(frozen=True)
class PlacedObject:
    """An object on the table."""

    name: str
    kind: str
    variant: str
    role: str
    body: RigidBody
    X_WO: RigidTransform  # initial pose of the object frame (base centre)
    radius: float  # radius of the footprint circle in the table plane
    footprint_centre: tuple = (0.0, 0.0)  # that circle's centre in the object frame
    origin_radius: float = 0.0  # radius of the circle about the object origin
    # A container mesh's cavity (world/container.py), in the object frame.
    cavity: ContainerCavity | None = None
    # The uniform scale of a procedural object (ObjectPlacement.scale).
    scale: float = 1.0
    # Collision geometries (by primitive index) filtered against the table
    # (a vessel's wall boxes between its supports: families/vessels.py).
    off_table: tuple[int, ...] = ()

    def footprint_in_world(self, x: float, y: float, yaw: float) -> tuple[float, float]:
        """World centre of the footprint circle with the object at (x, y, yaw)."""
        return _world_centre(x, y, yaw, self.footprint_centre)


@dataclasses.dataclass(frozen=True)
class World:
    """Handles to everything in the plant."""

    pr2: Pr2Model
    table_top_z: float
    objects: dict[str, PlacedObject]
    held_body: RigidBody | None
    mouth_frame: Frame | None  # bottle mouth centre (kind bottle only)
    almonds: tuple[RigidBody, ...]
    almond_offsets: np.ndarray  # (N, 3) start positions in the bottle frame


def _make_object(placement: ObjectPlacement, rng: np.random.Generator):
    kind, variant = placement.kind, placement.variant
    if kind == "mug":
        if variant not in shapes.MUG_PRESETS:
            raise ValueError(f"object {placement.name!r}: mug variant {variant!r} is not one of "
                             f"{sorted(shapes.MUG_PRESETS)}")
        return shapes.make_mug(shapes.MUG_PRESETS[variant], name=placement.name)
    if kind == "cup":
        if variant not in shapes.CUP_PRESETS:
            raise ValueError(f"object {placement.name!r}: cup variant {variant!r} is not one of "
                             f"{sorted(shapes.CUP_PRESETS)}")
        return shapes.make_cup(shapes.CUP_PRESETS[variant], name=placement.name)
    if kind == "fruit":
        return shapes.make_fruit(variant, rng, name=placement.name)
    if kind == "bottle":
        return shapes.make_bottle(name=placement.name)
    if kind == "dustpan":
        return shapes.make_dustpan(name=placement.name)
    if kind == "sweeper":
        return shapes.make_sweeper(name=placement.name)
    if kind == "clutter":
        return shapes.make_clutter(rng, name=placement.name, kind=variant or None)
    raise ValueError(f"object {placement.name!r}: unknown kind {kind!r}")


def _footprint(obj) -> tuple[np.ndarray, float]:
    """(centre (2,), radius) of the circle around the object's footprint, in
    its own frame: centred on the bounding box, so long objects (the
    dustpan) are not treated as discs around their origin."""
    lo, hi = obj.visual.bounds
    return (lo[:2] + hi[:2]) / 2, float(np.linalg.norm(hi[:2] - lo[:2]) / 2)


def _place(placement: ObjectPlacement, footprint, placed: list, rng) -> tuple:
    """(x, y, yaw); region draws are rejected while their footprint circle
    overlaps one already placed (`placed` holds world (cx, cy, r))."""
    centre, radius = footprint
    for _ in range(MAX_PLACEMENT_TRIES if placement.region is not None else 1):
        x, y, yaw = sample_xy_yaw(placement, rng)
        cx, cy = _world_centre(x, y, yaw, centre)
        if all(np.hypot(cx - px, cy - py) >= radius + pr + PLACEMENT_GAP for px, py, pr in placed):
            return x, y, yaw
    if placement.region is None:
        return x, y, yaw  # a fixed pose is the user's choice, overlap or not
    raise NoFreeSpotError(f"object {placement.name!r}: no free spot in its region after "
                          f"{MAX_PLACEMENT_TRIES} draws")


def _world_centre(x, y, yaw, centre) -> tuple[float, float]:
    c, s = np.cos(yaw), np.sin(yaw)
    return x + c * centre[0] - s * centre[1], y + s * centre[0] + c * centre[1]


def add_table(plant: MultibodyPlant, scenario: Scenario, rng: np.random.Generator) -> float:
    """A welded box table; returns the height of its top."""
    table = scenario.table
    instance = plant.AddModelInstance("table")
    body = plant.AddRigidBody("table", instance, SpatialInertia.SolidBoxWithMass(
        20.0, table.size_xy[0], table.size_xy[1], table.thickness))
    X_WT = RigidTransform([table.center_xy[0], table.center_xy[1],
                           table.top_height - table.thickness / 2])
    plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WT)
    shape = Box(table.size_xy[0], table.size_xy[1], table.thickness)
    if table.texture:
        size = (table.size_xy[0], table.size_xy[1], table.thickness)
        texture = shapes.make_pattern_texture(
            table.texture, [table.rgba[:3], table.texture_rgb], rng, size=(256, 256),
            aspect=table.size_xy[1] / table.size_xy[0])
        path = write_textured_mesh(box_mesh(size), texture=texture, rgba=table.rgba, stem="table")
        register_mesh_visual(plant, body, path, name="table_visual", X_BG=RigidTransform())
    else:
        plant.RegisterVisualGeometry(body, RigidTransform(), shape, "table_visual",
                                     np.asarray(table.rgba, dtype=float))
    plant.RegisterCollisionGeometry(body, RigidTransform(), shape, "table_collision",
                                    DEFAULT_FRICTION)
    # Legs: visual only (nothing reaches under the table).
    leg = Box(0.04, 0.04, table.top_height - table.thickness)
    for sx in (-1, 1):
        for sy in (-1, 1):
            X_TL = RigidTransform([sx * (table.size_xy[0] / 2 - 0.04),
                                   sy * (table.size_xy[1] / 2 - 0.04),
                                   -(table.top_height - table.thickness) / 2 - table.thickness / 2])
            plant.RegisterVisualGeometry(body, X_TL, leg, f"table_leg_{sx}_{sy}",
                                         np.asarray(table.rgba, dtype=float) * [0.6, 0.6, 0.6, 1])
    return table.top_height


def add_world(plant: MultibodyPlant, scenario: Scenario) -> World:
    """Adds robot, table, held object, almonds and table objects (before Finalize)."""
    rng = np.random.default_rng(scenario.random_seed)
    pr2 = add_pr2(plant, scenario.pr2)
    top = add_table(plant, scenario, rng)

    for attempt in range(MAX_SCENE_DRAWS):
        # The first draw continues the scene's own stream (so every scene that
        # fits keeps its layout); a redraw starts from (seed, attempt).
        draw_rng = rng if attempt == 0 else np.random.default_rng([scenario.random_seed, attempt])
        try:
            layout = _draw_layout(scenario, draw_rng, top)
            break
        except NoFreeSpotError as e:
            last = e
    else:
        raise ValueError(f"{last} in any of {MAX_SCENE_DRAWS} layouts drawn from random_seed "
                         f"{scenario.random_seed} (the regions are too small for the objects)")

    objects = {}
    for placement, item, footprint, origin_radius, (x, y, yaw), z in layout:
        if placement.kind == "mesh":
            body = add_user_mesh_body(plant, item, instance_name=placement.name,
                                      rgba=placement.mesh.rgba, mass=placement.mesh.mass)
        else:
            body = add_procedural_body(plant, item, instance_name=placement.name)
        X_WO = RigidTransform(RollPitchYaw(0.0, 0.0, yaw), [x, y, z + 1e-4])
        if placement.welded:
            plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WO)
        else:
            plant.SetDefaultFloatingBaseBodyPose(body, X_WO)
        objects[placement.name] = PlacedObject(
            name=placement.name, kind=placement.kind, variant=placement.variant,
            role=placement.role, body=body, X_WO=X_WO, radius=footprint[1],
            footprint_centre=tuple(float(v) for v in footprint[0]),
            origin_radius=origin_radius, scale=float(placement.scale),
            cavity=item.cavity if placement.kind == "mesh" else None,
            off_table=(tuple(item.params.get("off_table", ())) if placement.kind != "mesh"
                       else ()))

    held_body, mouth_frame, almonds, offsets = _add_held_object(plant, scenario, pr2)
    return World(pr2=pr2, table_top_z=top, objects=objects, held_body=held_body,
                 mouth_frame=mouth_frame, almonds=almonds, almond_offsets=offsets)


def filter_table_contacts(plant: MultibodyPlant, scene_graph, world: World) -> None:
    """Excludes the table's contact with each object's `off_table`
    geometries (registered as "<name>_collision<i>", which the plant scopes
    by the model instance; before Finalize)."""
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

    table = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table"))
    inspector = scene_graph.model_inspector()
    for placed in world.objects.values():
        if not placed.off_table:
            continue
        names = {f"{placed.name}_collision{i}" for i in placed.off_table}
        off = [g for g in plant.GetCollisionGeometriesForBody(placed.body)
               if inspector.GetName(g).split("::")[-1] in names]
        if len(off) != len(names):
            raise ValueError(f"object {placed.name!r}: {len(names)} geometries to keep off "
                             f"the table, {len(off)} found")
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(GeometrySet(off), GeometrySet(table)))


def _draw_layout(scenario: Scenario, rng, top: float) -> list:
    """Every table object (the scenario's, then the clutter), made and placed
    without overlap: (placement, object or user mesh, footprint, origin radius,
    (x, y, yaw), z). Raises NoFreeSpotError when one finds no room."""
    placements = list(scenario.objects)
    clutter_count = int(rng.integers(scenario.clutter.count_min, scenario.clutter.count_max + 1))
    for i in range(clutter_count):
        placements.append(ObjectPlacement(name=f"clutter{i}", kind="clutter", role="clutter",
                                          region=scenario.clutter.region))
    layout, placed = [], []
    for placement in placements:
        if placement.variant_choices:
            placement = dataclasses.replace(
                placement, variant=str(rng.choice(placement.variant_choices)))
        if placement.kind == "mesh":
            spec = placement.mesh
            item = inspect_user_mesh(
                resolve_path(scenario, spec.path), spec.scale, collision=spec.collision,
                options=spec.decomposition_options(), container=spec.container)
            footprint = (np.zeros(2), item.half_extent_xy)
            origin_radius = item.half_extent_xy
            z = top - item.lowest_z
        else:
            item = shapes.scale_object(_make_object(placement, rng), placement.scale)
            footprint = _footprint(item)
            lo, hi = item.visual.bounds
            origin_radius = float(np.linalg.norm(np.maximum(np.abs(lo[:2]), np.abs(hi[:2]))))
            z = top
        pose = _place(placement, footprint, placed, rng)
        placed.append((*_world_centre(*pose, footprint[0]), footprint[1]))
        layout.append((placement, item, footprint, origin_radius, pose, z))
    return layout


def _add_held_object(plant: MultibodyPlant, scenario: Scenario, pr2: Pr2Model):
    """The held object becomes a body of the arm's model instance (so it shares
    the arm's counterbalance), welded to the tool frame."""
    kind = scenario.held.kind
    if kind == "none":
        return None, None, (), np.zeros((0, 3))
    if kind == "bottle":
        obj, X_TO = shapes.make_bottle(name="bottle"), X_TOOL_BOTTLE
    else:
        obj, X_TO = shapes.make_sweeper(name="sweeper"), X_TOOL_SWEEPER
    body = plant.AddRigidBody(obj.name, pr2.arm_instance, spatial_inertia_of(obj))
    register_procedural_geometry(plant, body, obj)
    plant.WeldFrames(pr2.frame(TOOL_FRAME), body.body_frame(), X_TO)
    if kind != "bottle":
        return body, None, (), np.zeros((0, 3))
    mouth_frame = plant.AddFrame(FixedOffsetFrame(
        "bottle_mouth", body.body_frame(), RigidTransform(np.asarray(obj.mouth_xyz)),
        pr2.arm_instance))
    almonds = tuple(_add_almonds(plant, scenario, obj))
    offsets = almond_offsets(obj, count=len(almonds), radius=scenario.held.almond_radius)
    return body, mouth_frame, almonds, offsets


def almond_offsets(bottle, *, count: int, radius: float) -> np.ndarray:
    """Start positions (body origins = sphere bottoms) of the almonds in the
    bottle frame: resting layers on the inner floor, each a centre almond plus
    a ring spaced evenly, so every full layer has its centre of mass on the
    bottle's axis and nothing shifts when the simulation starts."""
    ring = bottle.inner_radius - radius - 0.001
    slots = int(2 * np.pi * ring // (2.1 * radius)) if ring >= 2.1 * radius else 0
    per_layer = 1 + slots
    out = []
    for layer_start in range(0, count, per_layer):
        in_layer = min(per_layer, count - layer_start)
        z = bottle.floor_z + 1e-4 + (layer_start // per_layer) * 2.05 * radius
        out.append([0.0, 0.0, z])
        for k in range(in_layer - 1):
            angle = 2 * np.pi * k / (in_layer - 1)
            out.append([ring * np.cos(angle), ring * np.sin(angle), z])
    return np.array(out, dtype=float).reshape(-1, 3)


def _add_almonds(plant: MultibodyPlant, scenario: Scenario, bottle) -> list[RigidBody]:
    held = scenario.held
    instance = plant.AddModelInstance("almonds")
    bodies = []
    for i in range(held.num_almonds):
        almond = shapes.make_almond(radius=held.almond_radius, mass=held.almond_mass,
                                    name=f"almond{i}")
        body = plant.AddRigidBody(f"almond{i}", instance, spatial_inertia_of(almond))
        register_procedural_geometry(plant, body, almond, point_stiffness=ALMOND_STIFFNESS)
        bodies.append(body)
    return bodies
