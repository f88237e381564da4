"""Randomised tabletop scenes (world/random_scenes.py) rendered through the
Drake diagram, with ground-truth boxes: the region proposer's training and
evaluation sets, one scene shard (perception/scene_shards.py) per world.

Each frame moves a random subset of a world's pool onto the table (the rest
far below it), optionally stands a carton in front of one object, and
renders RGB + labels (+ depth); a ground-truth box is the bounding box of an
object's visible label pixels."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from drake_objattn.perception.boxes import label_box
from drake_objattn.perception.scene_shards import shard_path, write_shard
from drake_objattn.world.random_scenes import (
    HIDDEN_Z,
    MIN_VISIBLE_PIXELS,
    VISIBLE_TABLE_REGION,
    RenderedFrame,
    SceneSetConfig,
    world_scenario,
)

__all__ = ["RandomSceneRenderer", "render_scene_set", "render_shard"]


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


def render_scene_set(directory: Path, config, *, with_depth: bool = False,
                     progress: bool = True) -> list[Path]:
    """Renders (or reuses) one shard per world of `config` (a SceneSetConfig)."""
    from tqdm import tqdm

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for world in tqdm(range(config.num_worlds), desc=f"render {directory.name}",
                      unit="world", disable=not progress):
        paths.append(render_shard(directory, config, world, with_depth=with_depth))
    return paths


def render_shard(directory: Path, config, world: int, *, with_depth: bool = False) -> Path:
    """The shard of world `world` of `config`, rendered unless it exists."""
    path = shard_path(Path(directory), world)
    if not path.is_file():
        renderer = RandomSceneRenderer(config, world)
        frames = [renderer.render(with_depth=with_depth) for _ in range(config.frames_per_world)]
        write_shard(path, frames, camera_pose=renderer.camera_pose,
                    intrinsics=renderer.intrinsics, config=dataclasses.asdict(config))
    return path
