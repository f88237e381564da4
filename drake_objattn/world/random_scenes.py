"""Randomised tabletop scenes rendered by Drake, with ground-truth boxes.

The region proposer's training set (task-independent: clutter only) and its
evaluation set (task objects among clutter) both come from here. A *world* is
one built diagram: a random table colour/texture, lighting, a jittered head
camera, and a pool of objects. Each *frame* moves a random subset of the pool
onto the table (the rest far below it) and renders RGB + labels; a ground-truth
box is the bounding box of an object's visible label pixels.

Everything is drawn from one Generator per world, seeded from (seed, world
index), so any frame can be re-rendered on its own and shards can be resumed.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from drake_objattn.scenario import (
    HeldObjectConfig,
    LightingConfig,
    ObjectPlacement,
    Pr2Config,
    Scenario,
    TableConfig,
)

#: Bump when the scene generator changes, so cached shards are not reused.
SCENES_VERSION = 2
#: Families that must never appear in the proposer's training scenes.
TASK_FAMILIES = ("mug", "cup", "bottle", "fruit", "dustpan")
#: Where frame objects go (x, y) in the world: the table area the head camera sees.
VISIBLE_TABLE_REGION = ((0.52, -0.42), (0.98, 0.20))
HIDDEN_Z = -5.0
MIN_VISIBLE_PIXELS = 40


@dataclasses.dataclass(frozen=True)
class SceneSetConfig:
    """How many worlds and frames, and what the pools contain."""

    seed: int = 0
    num_worlds: int = 40
    frames_per_world: int = 25
    objects_min: int = 1
    objects_max: int = 12
    clutter_pool: int = 14
    # Fraction of the clutter pool enlarged 1.6-2.6x.
    large_fraction: float = 0.2
    # False: the proposer's training set (clutter only). True: evaluation
    # scenes that also hold task objects (mugs, cups, fruit, bottle, dustpan).
    task_objects: bool = False
    # Task objects per frame when task_objects is set.
    task_min: int = 1
    task_max: int = 4
    # Label-printed cartons (clutter kind product_box) in each world's pool,
    # and the chance per frame that one stands in front of a placed object
    # (between it and the camera) and hides part of it: `eval-proposals
    # --occluders`. 0 (the default) leaves the scenes as they were.
    occluder_pool: int = 0
    occluder_prob: float = 0.5


def scene_set_key(config: SceneSetConfig) -> str:
    """A short name for a scene set: its seed plus a hash of its config and
    the generator version (the shard cache directory)."""
    import hashlib
    import json

    blob = json.dumps({"version": SCENES_VERSION, **dataclasses.asdict(config)}, sort_keys=True)
    return f"seed{config.seed}_{hashlib.sha1(blob.encode()).hexdigest()[:8]}"


@dataclasses.dataclass(frozen=True)
class RenderedFrame:
    rgb: np.ndarray  # (H, W, 3) uint8
    boxes: np.ndarray  # (K, 4) float32 pixel xyxy of visible objects
    families: tuple[str, ...]  # per box
    variants: tuple[str, ...]  # per box (preset name, or "" for clutter)
    pixels: np.ndarray  # (K,) visible pixel counts
    depth: np.ndarray | None = None  # (H, W) float32 metres (inf where nothing), if asked


def _task_pool() -> list[ObjectPlacement]:
    """Every task object the evaluation uses: unseen mugs (all presets but the
    training brown one are unseen by the attention later), cups, each fruit,
    the standing bottle and the dustpan."""
    from drake_objattn.world import shapes

    pool = [ObjectPlacement(name=f"mug_{v}", kind="mug", variant=v) for v in shapes.MUG_PRESETS]
    pool += [ObjectPlacement(name=f"cup_{v}", kind="cup", variant=v) for v in shapes.CUP_PRESETS]
    pool += [ObjectPlacement(name=f"fruit_{k}", kind="fruit", variant=k) for k in shapes.FRUIT_KINDS]
    pool += [ObjectPlacement(name="bottle", kind="bottle"),
             ObjectPlacement(name="dustpan", kind="dustpan")]
    return pool


def world_scenario(config: SceneSetConfig, world_index: int, rng: np.random.Generator) -> Scenario:
    """The Scenario of one world: randomised table, lights, camera, pools."""
    table = TableConfig(
        rgba=[*rng.uniform(0.25, 0.95, size=3).round(3).tolist(), 1.0],
        texture=str(rng.choice(["", "", "noise", "speckle", "stripes", "checker"])),
        texture_rgb=rng.uniform(0.2, 0.9, size=3).round(3).tolist(),
    )
    direction = [float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-1.0, -0.3))]
    lighting = LightingConfig(key_direction=direction, key_intensity=float(rng.uniform(0.5, 1.0)),
                              camera_intensity=float(rng.uniform(0.2, 0.6)))
    defaults = Pr2Config()
    pr2 = Pr2Config(head_pan=defaults.head_pan + float(rng.uniform(-0.08, 0.08)),
                    head_tilt=defaults.head_tilt + float(rng.uniform(-0.06, 0.06)),
                    torso_lift=defaults.torso_lift + float(rng.uniform(-0.03, 0.03)))
    # A few clutter objects are enlarged (up to ~30 cm) so that the prior
    # also knows large objects; they are still not of any task family.
    scales = [float(rng.uniform(1.6, 2.6)) if rng.random() < config.large_fraction else 1.0
              for _ in range(config.clutter_pool)]
    objects = [ObjectPlacement(name=f"clutter{i}", kind="clutter", role="clutter",
                               xy_yaw=[0.0, 0.0, 0.0], scale=scales[i])
               for i in range(config.clutter_pool)]
    if config.task_objects:
        objects += _task_pool()
    objects += [ObjectPlacement(name=f"occluder{i}", kind="clutter", variant="product_box",
                                role="clutter", xy_yaw=[0.0, 0.0, 0.0])
                for i in range(config.occluder_pool)]
    # Build every pool object far apart under the table (they are moved per frame).
    for i, obj in enumerate(objects):
        obj.xy_yaw = [10.0 + 0.5 * i, 10.0, 0.0]
    return Scenario(random_seed=int(rng.integers(2**31)), task="proposals", table=table,
                    lighting=lighting, pr2=pr2, held=HeldObjectConfig(kind="none"),
                    objects=objects)


class RandomSceneRenderer:
    """Renders frames of one world. Not thread-safe; one per worker."""

    def __init__(self, config: SceneSetConfig, world_index: int):
        from drake_objattn.diagram import MakeObjAttnDiagram

        self._config = config
        self._rng = np.random.default_rng([config.seed, world_index])
        self.scenario = world_scenario(config, world_index, self._rng)
        self.station = MakeObjAttnDiagram(self.scenario)
        self._context = self.station.diagram.CreateDefaultContext()
        self._plant_context = self.station.plant.GetMyContextFromRoot(self._context)
        objects = self.station.world.objects
        self._clutter = [o for o in objects.values()
                         if o.kind == "clutter" and not o.name.startswith("occluder")]
        self._occluders = [o for o in objects.values() if o.name.startswith("occluder")]
        self._task = [o for o in objects.values() if o.kind != "clutter"]
        self._by_label = {int(o.body.index()): o for o in objects.values()}
        self._families = {o.name: _family_of(o) for o in objects.values()}

    @property
    def camera_pose(self) -> np.ndarray:
        """X_WC (4, 4) of the head camera's optical frame."""
        return self.station.X_WC.GetAsMatrix4()

    @property
    def intrinsics(self) -> np.ndarray:
        """K (3, 3) of the head camera."""
        return self.station.camera_info.intrinsic_matrix()

    def render(self, *, with_depth: bool = False) -> RenderedFrame:
        """Places a random subset of the pools (and, with probability
        occluder_prob, a carton in front of one of them) and renders it."""
        rng, cfg = self._rng, self._config
        chosen = list(rng.choice(self._clutter, size=min(len(self._clutter), int(rng.integers(
            cfg.objects_min, cfg.objects_max + 1))), replace=False))
        if cfg.task_objects and self._task:
            n_task = int(rng.integers(cfg.task_min, cfg.task_max + 1))
            chosen += list(rng.choice(self._task, size=min(n_task, len(self._task)), replace=False))
        placed = self._place(chosen, rng)
        if self._occluders and placed and rng.uniform() < cfg.occluder_prob:
            placed = self._occlude(placed, chosen, rng)
        return self.render_layout(placed, with_depth=with_depth)

    def render_layout(self, placed: dict, *, with_depth: bool = False) -> RenderedFrame:
        """Renders the pool objects named in `placed` ({name: (x, y, yaw)})
        on the table and the rest below it."""
        from drake_objattn.simulate import render_now

        plant, top = self.station.plant, self.station.world.table_top_z
        for i, obj in enumerate(self.station.world.objects.values()):
            if obj.name in placed:
                x, y, yaw = placed[obj.name]
                X = RigidTransform(RollPitchYaw(0, 0, yaw), [x, y, top + 1e-4])
            else:
                X = RigidTransform([10.0 + 0.5 * i, 10.0, HIDDEN_Z])
            plant.SetFreeBodyPose(self._plant_context, obj.body, X)
        rgb, label = render_now(self.station, self._context)
        depth = None
        if with_depth:
            sensor = self.station.diagram.GetSubsystemByName("camera").sensor()
            image = sensor.depth_image_32F_output_port().Eval(
                sensor.GetMyContextFromRoot(self._context))
            depth = np.array(image.data[..., 0], dtype=np.float32, copy=True)
        return dataclasses.replace(self._frame(rgb, label), depth=depth)

    def _place(self, chosen, rng) -> dict:
        (x0, y0), (x1, y1) = VISIBLE_TABLE_REGION
        placed, circles = {}, []
        for obj in chosen:
            for _ in range(50):
                # Circles about the object origin (scene-set version 2; the
                # shipped proposer was trained on these scenes).
                x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
                r_obj = obj.origin_radius
                if all(np.hypot(x - cx, y - cy) > r_obj + r + 0.005 for cx, cy, r in circles):
                    placed[obj.name] = (float(x), float(y), float(rng.uniform(-np.pi, np.pi)))
                    circles.append((x, y, r_obj))
                    break
        return placed

    def _occlude(self, placed: dict, chosen, rng) -> dict:
        """One carton of the pool stood 1.5-5 cm in front of a placed object
        (a task object when there is one), facing the camera, shifted
        sideways by up to half its width. Objects the carton would cut
        into are sent below the table. Returns the new `placed`."""
        task = [o for o in chosen if o.kind != "clutter" and o.name in placed]
        victim = task[int(rng.integers(len(task)))] if task else \
            [o for o in chosen if o.name in placed][int(rng.integers(len(placed)))]
        carton = self._occluders[int(rng.integers(len(self._occluders)))]
        width, depth, _ = self._carton_size(carton)
        x, y, _ = placed[victim.name]
        camera = self.camera_pose[:2, 3]
        toward = (camera - (x, y)) / max(float(np.linalg.norm(camera - (x, y))), 1e-6)
        side = np.array([-toward[1], toward[0]])
        distance = victim.origin_radius + depth / 2 + float(rng.uniform(0.015, 0.05))
        centre = np.array([x, y]) + distance * toward + float(rng.uniform(-0.5, 0.5)) * width * side
        yaw = float(np.arctan2(toward[1], toward[0]) - np.pi / 2 + rng.uniform(-0.15, 0.15))
        axes = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
        out = {carton.name: (float(centre[0]), float(centre[1]), yaw)}
        by_name = {o.name: o for o in chosen}
        for name, (ox, oy, oyaw) in placed.items():
            u, v = np.abs(axes @ (np.array([ox, oy]) - centre))
            r = by_name[name].origin_radius
            if u < width / 2 + r and v < depth / 2 + r:
                if name == victim.name:
                    return placed  # the victim itself would be cut: no carton this frame
                continue  # cut by the carton: left below the table
            out[name] = (ox, oy, oyaw)
        return out

    def _carton_size(self, carton) -> tuple:
        """(width, depth, height) [m] of a carton's one collision box."""
        plant = self.station.plant
        inspector = self.station.scene_graph.model_inspector()
        (geometry,) = plant.GetCollisionGeometriesForBody(carton.body)
        return tuple(float(v) for v in inspector.GetShape(geometry).size())

    def _frame(self, rgb, label) -> RenderedFrame:
        from drake_objattn.perception.boxes import label_box

        boxes, families, variants, pixels = [], [], [], []
        values, counts = np.unique(label, return_counts=True)
        for value, count in zip(values, counts):
            obj = self._by_label.get(int(value))
            if obj is None or count < MIN_VISIBLE_PIXELS:
                continue
            boxes.append(label_box(label, int(value), min_pixels=MIN_VISIBLE_PIXELS))
            families.append(self._families[obj.name])
            variants.append(obj.variant)
            pixels.append(int(count))
        return RenderedFrame(rgb=rgb, boxes=np.asarray(boxes, np.float32).reshape(-1, 4),
                             families=tuple(families), variants=tuple(variants),
                             pixels=np.asarray(pixels, np.int64))


def _family_of(obj) -> str:
    return {"mug": "mug", "cup": "cup", "fruit": "fruit", "bottle": "bottle",
            "dustpan": "dustpan"}.get(obj.kind, "clutter")
