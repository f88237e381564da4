"""Typed scenario description, loaded from YAML with Drake's typed loader.

A scenario is everything needed to build one world: the PR2's posture, the
table, the head camera, the held bottle with its almonds, and the objects on
the table. One ``random_seed`` feeds all randomness (random placement regions,
clutter shapes and colours, textures), so the same file gives the same world.

Example (see diagrams/pour.yaml)::

    random_seed: 0
    objects:
      - name: mug
        kind: mug
        variant: brown
        region: {low: [0.80, -0.20, -30], high: [0.90, -0.05, 30]}
"""



import dataclasses
import math
import re
import types
import typing
from dataclasses import field
from pathlib import Path

import numpy as np
import yaml

#: Object kinds a scenario may place, and what `variant` means for each.
OBJECT_KINDS = {
    "mug": "a MUG_PRESETS name (brown, pink, white, blue, black_and_white, tall_green, short_red)",
    "cup": "a CUP_PRESETS name (orange_cup, green_cup, purple_cup)",
    "bottle": "ignored (the open bottle, standing)",
    "fruit": "orange, lemon, lime, apple or apricot",
    "dustpan": "ignored",
    "sweeper": "ignored",
    "clutter": "empty: a random clutter shape drawn from the scenario seed; or one clutter "
               "kind (box, cylinder, cone, capsule, torus, hex_prism, wedge, blob, product_box)",
    "mesh": "ignored (a user mesh: set `mesh`)",
}


@dataclasses.dataclass
class PlacementRegion:
    """Uniform box of (x [m], y [m], yaw [deg]) on the table top, world frame."""

    low: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    high: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclasses.dataclass
class MeshFile:
    """A user-supplied mesh: any file trimesh reads (OBJ with MTL and
    textures, STL, PLY, glTF/GLB), in metres, z up; it rests on the table by
    its lowest point."""

    # Path to the mesh file; relative paths are resolved against the YAML
    # file; "cache:foreign/<name>/<name>.obj" names a file that
    # scripts/fetch_foreign_objects.sh put in the cache (cache_paths.py).
    path: str = ""
    # Uniform scale applied to the mesh.
    scale: float = 1.0
    # Colour (r, g, b, a in [0, 1]) used when the file carries no material.
    rgba: list[float] = field(default_factory=lambda: [0.6, 0.6, 0.6, 1.0])
    # Mass [kg], spread uniformly over the volume of the collision pieces.
    mass: float = 0.2
    # Collision: "decomposition" (CoACD convex parts, so hollows stay open)
    # or "hull" (the convex hull, one piece).
    collision: str = "decomposition"
    # At most this many convex parts (more = truer shape, slower contact);
    # empty: CONTAINER_DECOMPOSITION for a container, else MESH_DECOMPOSITION.
    # A container given neither this nor decomposition_threshold is cut into
    # CONTAINER_COLUMNS columns instead of CoACD (world/convex_decomposition.py).
    max_convex_parts: int | None = None
    # CoACD's concavity threshold (relative to the mesh size; lower = more
    # parts); empty: as for max_convex_parts.
    decomposition_threshold: float | None = None
    # The mesh holds things (open at the top): it may be a pour target and
    # the almonds in its cavity are counted (world/container.py).
    container: bool = False

    def decomposition(self) -> tuple[int, float]:
        """(max_convex_parts, decomposition_threshold), the empty ones filled
        in: a container's walls need finer parts than a solid's outline."""
        parts, threshold = CONTAINER_DECOMPOSITION if self.container else MESH_DECOMPOSITION
        return (parts if self.max_convex_parts is None else int(self.max_convex_parts),
                threshold if self.decomposition_threshold is None
                else float(self.decomposition_threshold))

    def decomposition_options(self):
        """The DecompositionOptions of this mesh's collision pieces: a
        container given no CoACD knob is cut into CONTAINER_COLUMNS columns."""
        from drake_objattn.world.convex_decomposition import DecompositionOptions

        parts, threshold = self.decomposition()
        columns = (CONTAINER_COLUMNS if self.container and self.max_convex_parts is None
                   and self.decomposition_threshold is None else 0.0)
        return DecompositionOptions(threshold=threshold, max_convex_hull=parts,
                                    container_columns=columns)


#: CoACD (max parts, concavity threshold) of a solid mesh ...
MESH_DECOMPOSITION = (16, 0.05)
#: ... and of a container. With 16 parts at 0.05, our brown mug exported as a
#: mesh lost 4 of 8 poured almonds at held-out positions 3 and 14 (they
#: left through its coarse walls and floor, and the mug slid 9 mm); with 32
#: at 0.02 it kept all 8 at both, as the box-built preset does.
CONTAINER_DECOMPOSITION = (32, 0.02)
#: The column width [m] a container is cut into when no CoACD knob is given
#: (convex_decomposition.container_columns). With CoACD's 32 parts at 0.02
#: our tall mug exported as a mesh kept 6.44 of 8 almonds a pour (48
#: held-out positions); as columns 7.33, as its preset with the rounded rim.
CONTAINER_COLUMNS = 0.01


@dataclasses.dataclass
class ObjectPlacement:
    """One object on the table."""

    # Unique model-instance name (also the label in the label image).
    name: str = ""
    # One of OBJECT_KINDS.
    kind: str = "mug"
    # The preset within the kind (see OBJECT_KINDS).
    variant: str = ""
    # When not empty, the variant is drawn from these with the scenario seed
    # (e.g. [orange, lemon, lime] for citrus demonstrations).
    variant_choices: list[str] = field(default_factory=list)
    # Role in the task: target, distractor or clutter. A pour target is a mug
    # or a mesh with mesh.container: true.
    role: str = "target"
    # Fixed (x, y, yaw_deg) on the table, used when `region` is not given.
    xy_yaw: list[float] = field(default_factory=lambda: [0.85, -0.1, 0.0])
    # When set, (x, y, yaw) is drawn uniformly from it with the scenario seed.
    region: PlacementRegion | None = None
    # Uniform scale of a procedural object (1 = its preset size).
    scale: float = 1.0
    # Weld the object to the table instead of letting it move freely.
    welded: bool = False
    # For kind == "mesh": the file to load.
    mesh: MeshFile | None = None


@dataclasses.dataclass
class ClutterConfig:
    """Random clutter shapes, count drawn from [count_min, count_max]."""

    count_min: int = 0
    count_max: int = 0
    region: PlacementRegion = field(
        default_factory=lambda: PlacementRegion(low=[0.55, -0.40, -180], high=[0.95, 0.18, 180])
    )


@dataclasses.dataclass
class Pr2Config:
    """Posture of the parts of the PR2 that do not move, and the arm's start."""

    # Path of the facts table; empty = models/pr2/pr2_facts.yaml.
    facts_file: str = ""
    # Base pose in the world: (x [m], y [m], yaw [deg]).
    base_xy_yaw: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Spine height [m], in [0, 0.33]; welded.
    torso_lift: float = 0.15
    # Head pan (positive = look left) and tilt (positive = look down) [rad]; welded.
    head_pan: float = -0.1
    head_tilt: float = 0.9
    # Initial right-arm joint angles [rad], chain order (RIGHT_ARM_JOINTS):
    # the gripper level, tool frame at about (0.52, -0.45, 0.92) in the world.
    right_arm_q0: list[float] = field(
        default_factory=lambda: [-1.2581, -0.0470, -1.6870, -1.9928, 2.9993, -0.7406, -1.3848]
    )
    # Welded left-arm posture [rad], chain order: tucked up and out of view.
    left_arm_q: list[float] = field(
        default_factory=lambda: [1.9, 1.2, 1.6, -2.0, 0.0, -0.5, 0.0]
    )
    # Finger opening of both grippers [rad], welded (0 = closed, 0.548 = open).
    finger_angle: float = 0.25
    # Counterbalance model of the right arm (world/counterbalance.py):
    # "gravity_off": the arm and what it holds feel no gravity (as in every
    #   PR2 simulator) and a torque term carries the almonds (the default);
    # "compensation": everything feels gravity and a torque term cancels the
    #   gravity of arm, held object and almonds;
    # "none": gravity acts and nothing cancels it.
    counterbalance: str = "gravity_off"


@dataclasses.dataclass
class CameraConfig:
    """The head RGB-D camera (an ideal pinhole)."""

    # Name of the optical frame in the facts table that the camera sits at:
    # the head's colour Prosilica camera (45 deg). The Kinect
    # (head_mount_kinect_rgb_optical_frame, 57 deg) sees mugs at 320x240 too
    # small for ImageNet features: over 12 pour.yaml seeds, "coffee mug" was
    # in EfficientNet-Lite0's top 5 for 3 crops, against top-1 for all 12
    # with this camera (see models/pr2/README.md).
    frame: str = "high_def_optical_frame"
    width: int = 320
    height: int = 240
    # Horizontal field of view [deg].
    horizontal_fov_deg: float = 45.0
    clip_near: float = 0.05
    clip_far: float = 5.0
    # Rendering rate [Hz] of the published images.
    fps: float = 10.0


@dataclasses.dataclass
class TableConfig:
    """A box table in front of the robot; its top is where objects rest."""

    # Centre of the table top (x, y) and the height of the top [m].
    center_xy: list[float] = field(default_factory=lambda: [0.75, -0.05])
    top_height: float = 0.66
    # Size of the top (x, y) [m] and its thickness.
    size_xy: list[float] = field(default_factory=lambda: [0.6, 1.1])
    thickness: float = 0.04
    rgba: list[float] = field(default_factory=lambda: [0.82, 0.78, 0.70, 1.0])
    # Top texture: "" (plain rgba) or a pattern (stripes, checker, dots,
    # speckle, noise) in rgba and texture_rgb, drawn with the scenario seed.
    texture: str = ""
    texture_rgb: list[float] = field(default_factory=lambda: [0.55, 0.45, 0.35])


@dataclasses.dataclass
class LightingConfig:
    """Renderer lights: a directional key light fixed in the world and a
    directional light along the camera's view."""

    key_direction: list[float] = field(default_factory=lambda: [0.2, -1.0, -0.6])
    key_intensity: float = 0.8
    camera_intensity: float = 0.4


@dataclasses.dataclass
class HeldObjectConfig:
    """What the right gripper holds: the pouring bottle (with almonds inside)
    or the sweeping tool. It is welded to the gripper and shares the arm's
    counterbalance (no gravity), so it does not make the arm sag."""

    # bottle | sweeper | none
    kind: str = "bottle"
    # Almonds: small spheres that start inside the bottle (kind bottle only).
    num_almonds: int = 8
    almond_radius: float = 0.006
    almond_mass: float = 0.0012


@dataclasses.dataclass
class Scenario:
    """Everything needed to build one world."""

    # The only source of randomness: placement regions, clutter, textures.
    random_seed: int = 0
    # Task name (pour or sweep); used by later issues' experts and costs.
    task: str = "pour"
    # Discrete plant step [s].
    plant_time_step: float = 0.005
    # Default simulation length [s] for `objattn simulate`.
    simulation_duration: float = 2.0
    pr2: Pr2Config = field(default_factory=Pr2Config)
    camera: CameraConfig = field(default_factory=CameraConfig)
    table: TableConfig = field(default_factory=TableConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    held: HeldObjectConfig = field(default_factory=HeldObjectConfig)
    objects: list[ObjectPlacement] = field(default_factory=list)
    clutter: ClutterConfig = field(default_factory=ClutterConfig)
    # Directory of the YAML file (set by the loader; resolves relative paths).
    source_dir: str = ""


class ScenarioError(ValueError):
    """A scenario file or text that cannot be used, with the reason."""


def load_scenario(
    *, filename: str | Path | None = None, text: str | None = None, name: str | None = None
) -> Scenario:
    """Loads a Scenario from a YAML file or text and validates it.

    `name` selects a top-level key (a file may hold several scenarios).
    Unknown keys, wrong types and missing mesh files raise ScenarioError naming
    the key or path and the file.
    """
    from pydrake.common.yaml import yaml_load_typed

    if (filename is None) == (text is None):
        raise ScenarioError("give exactly one of filename= or text=")
    where = str(filename) if filename is not None else "<scenario text>"
    if filename is not None:
        if Path(filename).is_dir():
            raise ScenarioError(f"scenario file {filename}: is a directory, not a YAML file")
        if not Path(filename).is_file():
            raise ScenarioError(f"scenario file not found: {filename}")
        try:
            raw_text = Path(filename).read_text(encoding="utf-8")
        except UnicodeDecodeError as e:
            raise ScenarioError(f"{where}: not a text (UTF-8) file: byte {e.start} is "
                                f"{e.object[e.start:e.start + 1]!r}") from None
    else:
        raw_text = text
    raw = parse_yaml(raw_text, where=where)
    if name is not None:
        if not isinstance(raw, dict) or name not in raw:
            raise ScenarioError(f"{where}: no scenario named {name!r} at the top level")
        raw = raw[name]
    raw = raw if raw is not None else {}
    check_against_schema(raw, Scenario, key="", where=where)
    try:
        # Drake's typed loader reads what our parser read (YAML 1.2 floats,
        # duplicate keys refused), not the text again.
        scenario = yaml_load_typed(schema=Scenario, data=yaml.safe_dump(raw))
    except (RuntimeError, TypeError, ValueError, KeyError) as e:
        raise ScenarioError(f"{where}: {e}") from None
    scenario.source_dir = str(Path(filename).resolve().parent) if filename is not None else ""
    validate_scenario(scenario, where=where)
    return scenario


class _ScenarioYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with two changes: numbers written as YAML 1.2
    and most people write them (1e6, 1e-3, 5E+2: YAML 1.1 wants a dot) are
    floats, and a key given twice in one mapping is an error."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    continue
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r} (first on line {seen[key] + 1}; "
                        "the second would silently replace it)", key_node.start_mark)
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


_ScenarioYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def parse_yaml(text: str, *, where: str):
    """YAML text -> plain data (see _ScenarioYamlLoader); ScenarioError naming
    `where` and the line on a syntax error or a duplicate key."""
    try:
        return yaml.load(text, Loader=_ScenarioYamlLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        if "duplicate key" in str(problem):
            raise ScenarioError(f"{where}: {line}{problem}") from None
        detail = " ".join(str(e).split())
        raise ScenarioError(f"{where}: {line}not valid YAML: {detail}") from None


def check_against_schema(value, schema, *, key: str, where: str) -> None:
    """Walks raw YAML data against a dataclass schema so that an unknown key
    or a wrong type is reported with its full key path (Drake's loader names
    neither for some errors)."""

    def fail(msg: str):
        raise ScenarioError(f"{where}: {key or '<top level>'}: {msg}")

    def child(name) -> str:
        return f"{key}.{name}" if key else str(name)

    origin = typing.get_origin(schema)
    if dataclasses.is_dataclass(schema):
        if not isinstance(value, dict):
            fail(f"expected a mapping ({schema.__name__}), got {value!r}")
        hints = typing.get_type_hints(schema)
        for name, item in value.items():
            if name not in hints or name == "source_dir":
                known = ", ".join(k for k in hints if k != "source_dir")
                raise ScenarioError(f"{where}: {child(name)}: unknown key (known: {known})")
            check_against_schema(item, hints[name], key=child(name), where=where)
    elif origin in (typing.Union, types.UnionType):
        options = [t for t in typing.get_args(schema) if t is not type(None)]
        if value is None and len(options) < len(typing.get_args(schema)):
            return
        check_against_schema(value, options[0], key=key, where=where)
    elif origin is list:
        if not isinstance(value, list):
            fail(f"expected a list, got {value!r}")
        (item_type,) = typing.get_args(schema)
        for i, item in enumerate(value):
            check_against_schema(item, item_type, key=f"{key}[{i}]", where=where)
    elif schema is bool:
        if not isinstance(value, bool):
            fail(f"expected true/false, got {value!r}")
    elif schema is int:
        if isinstance(value, bool) or not isinstance(value, int):
            fail(f"expected an integer, got {value!r}")
    elif schema is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(f"expected a number, got {value!r}")
        if not math.isfinite(value):
            fail(f"{value!r} is not a finite number")
    elif schema is str:
        if not isinstance(value, str):
            fail(f"expected a string, got {value!r}")


def validate_scenario(scenario: Scenario, *, where: str = "<scenario>") -> None:
    """Range and consistency checks the YAML loader cannot express."""

    def fail(key: str, msg: str):
        raise ScenarioError(f"{where}: {key}: {msg}")

    if not 0.0 <= scenario.pr2.torso_lift <= 0.33:
        fail("pr2.torso_lift", f"{scenario.pr2.torso_lift!r} must be in [0, 0.33] m")
    if len(scenario.pr2.right_arm_q0) != 7:
        fail("pr2.right_arm_q0", f"needs 7 angles, got {len(scenario.pr2.right_arm_q0)}")
    if len(scenario.pr2.left_arm_q) != 7:
        fail("pr2.left_arm_q", f"needs 7 angles, got {len(scenario.pr2.left_arm_q)}")
    if scenario.pr2.counterbalance not in ("gravity_off", "compensation", "none"):
        fail("pr2.counterbalance",
             f"{scenario.pr2.counterbalance!r} is not gravity_off|compensation|none")
    if scenario.camera.width <= 0 or scenario.camera.height <= 0:
        fail("camera", f"size {scenario.camera.width}x{scenario.camera.height} must be positive")
    if scenario.plant_time_step <= 0:
        fail("plant_time_step", f"{scenario.plant_time_step!r} must be > 0")
    if scenario.held.kind not in ("bottle", "sweeper", "none"):
        fail("held.kind", f"{scenario.held.kind!r} is not bottle|sweeper|none")
    if scenario.held.num_almonds < 0:
        fail("held.num_almonds", f"{scenario.held.num_almonds!r} must be >= 0")
    if scenario.held.almond_radius <= 0 or scenario.held.almond_mass <= 0:
        fail("held", "almond_radius and almond_mass must be > 0")
    if not 0 <= scenario.clutter.count_min <= scenario.clutter.count_max:
        fail("clutter", f"need 0 <= count_min <= count_max, got "
                        f"{scenario.clutter.count_min}, {scenario.clutter.count_max}")
    names = set()
    for i, obj in enumerate(scenario.objects):
        key = f"objects[{i}]"
        if not obj.name:
            fail(f"{key}.name", "is empty")
        if obj.name in names:
            fail(f"{key}.name", f"{obj.name!r} is used twice")
        names.add(obj.name)
        if obj.kind not in OBJECT_KINDS:
            fail(f"{key}.kind", f"{obj.kind!r} is not one of {sorted(OBJECT_KINDS)}")
        if len(obj.xy_yaw) != 3:
            fail(f"{key}.xy_yaw", f"needs (x, y, yaw_deg), got {obj.xy_yaw!r}")
        if obj.region is not None:
            _check_region(obj.region, f"{key}.region", fail)
        if not 0.05 <= obj.scale <= 20.0:
            fail(f"{key}.scale", f"{obj.scale!r} must be in [0.05, 20]")
        if obj.kind == "mesh":
            if obj.mesh is None or not obj.mesh.path:
                fail(f"{key}.mesh.path", "kind 'mesh' needs a mesh path")
            try:
                path = resolve_path(scenario, obj.mesh.path)
            except ValueError as e:
                fail(f"{key}.mesh.path", str(e))
            if not path.is_file():
                hint = (" (run scripts/fetch_foreign_objects.sh)"
                        if obj.mesh.path.startswith("cache:foreign/") else "")
                fail(f"{key}.mesh.path", f"mesh file not found: {path}{hint}")
            if obj.mesh.collision not in ("decomposition", "hull"):
                fail(f"{key}.mesh.collision", f"{obj.mesh.collision!r} is not decomposition|hull")
            parts, threshold = obj.mesh.decomposition()
            if not 1 <= parts <= 64:
                fail(f"{key}.mesh.max_convex_parts", f"{parts!r} must be in [1, 64]")
            if not 0.01 <= threshold <= 1.0:
                fail(f"{key}.mesh.decomposition_threshold",
                     f"{threshold!r} must be in [0.01, 1]")
            pouring = scenario.task == "pour" and scenario.held.kind == "bottle"
            if obj.role == "target" and pouring and not obj.mesh.container:
                fail(f"{key}.mesh.container", "a mesh pour target must hold things: set "
                                              "mesh.container: true (or give it another role)")
    _check_region(scenario.clutter.region, "clutter.region", fail)
    textures = ("", "stripes", "checker", "dots", "speckle", "noise")
    if scenario.table.texture not in textures:
        fail("table.texture", f"{scenario.table.texture!r} is not one of {textures}")
    if len(scenario.lighting.key_direction) != 3 or not any(scenario.lighting.key_direction):
        fail("lighting.key_direction", f"{scenario.lighting.key_direction!r} must be a nonzero 3-vector")
    check_ranges(scenario, fail)


#: Upper bounds on sizes, each with the reason given in its error message.
MAX_ALMONDS = 100  # about 130 almonds of 6 mm fill the bottle's body below its shoulder
MAX_OBJECTS = 20
MAX_CLUTTER = 20
MAX_IMAGE = (1280, 960)
MAX_DURATION = 600.0
TASKS = ("pour", "sweep")
ROLES = ("target", "distractor", "clutter")
#: Kinds whose `variant` names a preset (checked); the others ignore it.
_VARIANT_KINDS = ("mug", "cup", "fruit")


def _variants_of(kind: str) -> tuple:
    from drake_objattn.world import shapes

    return tuple({"mug": shapes.MUG_PRESETS, "cup": shapes.CUP_PRESETS,
                  "fruit": shapes.FRUIT_KINDS}[kind])


def check_ranges(scenario: Scenario, fail) -> None:
    """Enumerations, lengths, ranges and size bounds of every field (the
    schema walk has already refused non-finite numbers)."""

    def within(key, value, low, high, unit="", why="", low_open=False):
        below = value <= low if low_open else value < low
        if below or value > high:
            interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
            fail(key, f"{value!r} must be in {interval}{' ' + unit if unit else ''}"
                      + (f" ({why})" if why else ""))

    def vector(key, value, length, low=None, high=None):
        if len(value) != length:
            fail(key, f"{value!r} needs {length} numbers, got {len(value)}")
        for i, v in enumerate(value):
            if low is not None:
                within(f"{key}[{i}]", v, low, high)

    if scenario.task not in TASKS:
        fail("task", f"{scenario.task!r} is not one of {', '.join(TASKS)}")
    if not 0 <= scenario.random_seed < 2**31:
        fail("random_seed", f"{scenario.random_seed!r} must be in [0, 2**31)")
    within("plant_time_step", scenario.plant_time_step, 1e-5, 0.05, "s",
           "at most the 0.05 s control period; below 1e-5 s a rollout takes hours")
    within("simulation_duration", scenario.simulation_duration, 0.0, MAX_DURATION, "s")
    pr2 = scenario.pr2
    vector("pr2.base_xy_yaw", pr2.base_xy_yaw, 3)
    within("pr2.finger_angle", pr2.finger_angle, 0.0, 0.548, "rad", "0 = closed, 0.548 = open")
    cam = scenario.camera
    max_w, max_h = MAX_IMAGE
    if not (16 <= cam.width <= max_w and 16 <= cam.height <= max_h):
        fail("camera", f"size {cam.width}x{cam.height} must be within 16x16 .. {max_w}x{max_h} "
                       "(every frame is rendered and goes through the region proposer; the "
                       "shipped models were trained at 320x240)")
    within("camera.horizontal_fov_deg", cam.horizontal_fov_deg, 1.0, 170.0, "deg",
           "a pinhole camera")
    within("camera.clip_near", cam.clip_near, 0.0, 10.0, "m", low_open=True)
    within("camera.clip_far", cam.clip_far, 0.0, 100.0, "m", low_open=True)
    if cam.clip_near >= cam.clip_far:
        fail("camera.clip_near", f"{cam.clip_near!r} must be below clip_far {cam.clip_far!r}")
    within("camera.fps", cam.fps, 0.0, 60.0, "Hz", "the policy acts at 20 Hz", low_open=True)
    table = scenario.table
    vector("table.center_xy", table.center_xy, 2)
    vector("table.size_xy", table.size_xy, 2)
    for i, v in enumerate(table.size_xy):
        within(f"table.size_xy[{i}]", v, 0.1, 5.0, "m")
    within("table.top_height", table.top_height, 0.1, 2.0, "m")
    within("table.thickness", table.thickness, 0.0, 1.0, "m", low_open=True)
    vector("table.rgba", table.rgba, 4, 0.0, 1.0)
    vector("table.texture_rgb", table.texture_rgb, 3, 0.0, 1.0)
    light = scenario.lighting
    within("lighting.key_intensity", light.key_intensity, 0.0, 10.0)
    within("lighting.camera_intensity", light.camera_intensity, 0.0, 10.0)
    if light.key_intensity + light.camera_intensity <= 0:
        fail("lighting", "key_intensity and camera_intensity are both 0: the images would be black")
    held = scenario.held
    within("held.num_almonds", held.num_almonds, 0, MAX_ALMONDS, "",
           "each almond is a simulated body; about 130 of 6 mm fill the bottle's body")
    within("held.almond_radius", held.almond_radius, 0.0, 0.015, "m",
           "the bottle's mouth has a radius of 18 mm", low_open=True)
    within("held.almond_mass", held.almond_mass, 0.0, 0.1, "kg", low_open=True)
    if len(scenario.objects) > MAX_OBJECTS:
        fail("objects", f"{len(scenario.objects)} objects: at most {MAX_OBJECTS} fit on the table")
    if scenario.clutter.count_max > MAX_CLUTTER:
        fail("clutter.count_max", f"{scenario.clutter.count_max!r} must be <= {MAX_CLUTTER} "
                                  "(shapes are placed without overlap on the table)")
    top = _table_top(scenario)
    for i, obj in enumerate(scenario.objects):
        key = f"objects[{i}]"
        if obj.role not in ROLES:
            fail(f"{key}.role", f"{obj.role!r} is not one of {', '.join(ROLES)}")
        if obj.mesh is not None and obj.kind != "mesh":
            fail(f"{key}.mesh", f"a mesh block on kind {obj.kind!r} would be ignored; "
                                "it belongs to kind: mesh")
        if obj.kind in _VARIANT_KINDS:
            allowed = _variants_of(obj.kind)
            for j, variant in ([(None, obj.variant)] if not obj.variant_choices else
                               list(enumerate(obj.variant_choices))):
                sub = f"{key}.variant" if j is None else f"{key}.variant_choices[{j}]"
                if variant not in allowed:
                    fail(sub, f"{variant!r} is not a {obj.kind} variant ({', '.join(allowed)})")
        elif obj.variant_choices:
            fail(f"{key}.variant_choices", f"kind {obj.kind!r} has no variants")
        if obj.kind == "clutter" and obj.variant:
            from drake_objattn.world import shapes

            kinds = shapes.CLUTTER_KINDS + shapes.NAMED_CLUTTER_KINDS
            if obj.variant not in kinds:
                fail(f"{key}.variant", f"{obj.variant!r} is not a clutter kind "
                                       f"({', '.join(kinds)}; empty = random)")
        if obj.region is None:
            points = [obj.xy_yaw[:2]]
            where_key = f"{key}.xy_yaw"
        else:
            points = [obj.region.low[:2], obj.region.high[:2]]
            where_key = f"{key}.region"
        for x, y in points:
            if not (top[0] <= x <= top[1] and top[2] <= y <= top[3]):
                fail(where_key, f"({x:g}, {y:g}) is off the table top (x in [{top[0]:g}, "
                                f"{top[1]:g}], y in [{top[2]:g}, {top[3]:g}] m)")
        if obj.kind == "mesh" and obj.mesh is not None:
            within(f"{key}.mesh.scale", obj.mesh.scale, 0.0, 100.0, "",
                   "1 for a file in metres, 0.001 for one in millimetres", low_open=True)
            within(f"{key}.mesh.mass", obj.mesh.mass, 0.0, 20.0, "kg", low_open=True)
            vector(f"{key}.mesh.rgba", obj.mesh.rgba, 4, 0.0, 1.0)
            path = resolve_path(scenario, obj.mesh.path)
            if path.suffix.lower() == ".obj" and b"\0" in path.read_bytes()[:65536]:
                fail(f"{key}.mesh.path", f"{path} is a binary file, not an OBJ (a text format)")
    region = scenario.clutter.region
    for x, y in (region.low[:2], region.high[:2]):
        if not (top[0] <= x <= top[1] and top[2] <= y <= top[3]):
            fail("clutter.region", f"({x:g}, {y:g}) is off the table top")


def _table_top(scenario: Scenario) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the table top [m]."""
    (cx, cy), (sx, sy) = scenario.table.center_xy, scenario.table.size_xy
    return cx - sx / 2, cx + sx / 2, cy - sy / 2, cy + sy / 2


def _check_region(region: PlacementRegion, key: str, fail) -> None:
    if len(region.low) != 3 or len(region.high) != 3:
        fail(key, f"low/high need (x, y, yaw_deg), got {region.low!r}, {region.high!r}")
    if any(lo > hi for lo, hi in zip(region.low, region.high)):
        fail(key, f"low {region.low!r} exceeds high {region.high!r}")


def resolve_path(scenario: Scenario, path: str) -> Path:
    """A path from the scenario: "cache:..." in the project's cache
    (cache_paths.resolve_cache_path), else relative to its YAML file's directory."""
    from drake_objattn.cache_paths import resolve_cache_path

    cached = resolve_cache_path(path)
    if cached is not None:
        return cached
    p = Path(path).expanduser()
    if not p.is_absolute() and scenario.source_dir:
        p = Path(scenario.source_dir) / p
    return p


def sample_xy_yaw(placement: ObjectPlacement, rng: np.random.Generator) -> tuple[float, float, float]:
    """(x, y, yaw_rad) for a placement: drawn from its region or its fixed value."""
    if placement.region is None:
        x, y, yaw_deg = placement.xy_yaw
    else:
        x, y, yaw_deg = rng.uniform(placement.region.low, placement.region.high)
    return float(x), float(y), float(np.deg2rad(yaw_deg))
