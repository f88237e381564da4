"""Randomised tabletop scenes: what a scene set is (SceneSetConfig) and the
Scenario of each of its worlds. They are rendered, with ground-truth boxes,
by pretraining/scene_renderer.py (RenderedFrame is a frame it renders).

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
