"""Range and consistency checks of a loaded Scenario, each failure one line
naming the key, the value and what is allowed (the YAML schema walk in
drake_objattn/scenario.py has already refused unknown keys, wrong types and
non-finite numbers)."""

from drake_objattn.scenario_schema import (
    OBJECT_KINDS,
    PlacementRegion,
    Scenario,
    ScenarioError,
    resolve_path,
)
from drake_objattn.timing import EPISODE_S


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
    if scenario.dustpan_move is not None:
        check_dustpan_move(scenario, fail)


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


#: The longest dustpan move [m] and move duration [s] a scenario may ask for.
MAX_DUSTPAN_MOVE = 0.30
MAX_DUSTPAN_MOVE_S = 5.0


def check_dustpan_move(scenario: Scenario, fail) -> None:
    """dustpan_move: a sweep scenario with one dustpan, each (low, high) pair
    ordered and in range."""
    move = scenario.dustpan_move
    pans = [o.name for o in scenario.objects if o.kind == "dustpan" and o.role == "target"]
    if scenario.task != "sweep" or len(pans) != 1:
        fail("dustpan_move", f"needs task: sweep with exactly one target dustpan, got task "
                             f"{scenario.task!r} with {len(pans)} target dustpan(s)")
    pairs = (("distance", move.distance, 0.0, MAX_DUSTPAN_MOVE, "m", True),
             ("time", move.time, 0.0, EPISODE_S, "s", False),
             ("direction_deg", move.direction_deg, -360.0, 360.0, "deg", False))
    for name, pair, low, high, unit, low_open in pairs:
        key = f"dustpan_move.{name}"
        if len(pair) != 2:
            fail(key, f"{pair!r} needs (low, high), got {len(pair)} number(s)")
        for i, v in enumerate(pair):
            if (v <= low if low_open else v < low) or v > high:
                fail(f"{key}[{i}]", f"{v!r} must be in {'(' if low_open else '['}{low:g}, "
                                    f"{high:g}] {unit}")
        if pair[0] > pair[1]:
            fail(key, f"low {pair[0]!r} exceeds high {pair[1]!r}")
    if not 0.0 < move.duration <= MAX_DUSTPAN_MOVE_S:
        fail("dustpan_move.duration", f"{move.duration!r} must be in (0, {MAX_DUSTPAN_MOVE_S:g}] s")


def _table_top(scenario: Scenario) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the table top [m]."""
    (cx, cy), (sx, sy) = scenario.table.center_xy, scenario.table.size_xy
    return cx - sx / 2, cx + sx / 2, cy - sy / 2, cy + sy / 2


def _check_region(region: PlacementRegion, key: str, fail) -> None:
    if len(region.low) != 3 or len(region.high) != 3:
        fail(key, f"low/high need (x, y, yaw_deg), got {region.low!r}, {region.high!r}")
    if any(lo > hi for lo, hi in zip(region.low, region.high)):
        fail(key, f"low {region.low!r} exceeds high {region.high!r}")
