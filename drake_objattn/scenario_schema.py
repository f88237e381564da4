"""The scenario's typed schema: the dataclasses a scenario YAML file fills in
(drake_objattn/scenario.py loads and checks it), the error a bad one raises,
and the two helpers that read a loaded scenario (paths, placements).

A scenario is everything needed to build one world: the PR2's posture, the
table, the head camera, the held bottle with its almonds, and the objects on
the table. One ``random_seed`` feeds all randomness (random placement regions,
clutter shapes and colours, textures), so the same file gives the same world.
"""

import dataclasses
from dataclasses import field
from pathlib import Path

import numpy as np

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
class DustpanMove:
    """The dustpan moved during the episode, as a person holding it would
    (the paper's moving target): once, by a distance drawn from `distance`,
    in a world-frame heading drawn from `direction_deg`, starting at a time
    drawn from `time`, over `duration` along a minimum-jerk path, its yaw
    held (world/dustpan_move.py, systems/dustpan_mover.py). The draw comes
    from (random_seed, the dustpan's start pose), so each layout of one
    scenario gets its own move and the same layout the same move."""

    # (low, high) of the move's length [m].
    distance: list[float] = field(default_factory=lambda: [0.05, 0.10])
    # (low, high) of the move's start [s] from the episode's start.
    time: list[float] = field(default_factory=lambda: [0.0, 2.5])
    # (low, high) of the move's heading in the table plane [deg], world
    # frame (0 = +x, away from the robot; 90 = +y, to its left).
    direction_deg: list[float] = field(default_factory=lambda: [-180.0, 180.0])
    # How long the move takes [s]; the hand then holds the pan still for
    # HOLD_AFTER_S (world/dustpan_move.py) and lets go.
    duration: float = 0.5


@dataclasses.dataclass
class Scenario:
    """Everything needed to build one world."""

    # The only source of randomness: placement regions, clutter, textures.
    random_seed: int = 0
    # Task name (pour or sweep); chooses the task's expert and costs.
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
    # When set (task sweep), the dustpan is moved once during the episode.
    dustpan_move: DustpanMove | None = None
    # Directory of the YAML file (set by the loader; resolves relative paths).
    source_dir: str = ""


class ScenarioError(ValueError):
    """A scenario file or text that cannot be used, with the reason."""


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
