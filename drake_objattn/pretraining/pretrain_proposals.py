"""`objattn pretrain-proposals`: the task-independent meta-attention.

1. Render the training scenes (clutter only: no mug, cup, bottle, fruit or
   dustpan ever appears, so the prior stays task-independent) into resumable
   shards.
2. Run the frozen EfficientNet-Lite0 to its stride-16 map on every frame.
3. Train the RPN head (anchors, objectness, box regression) on those maps,
   checkpointing each epoch so a stopped run resumes.
4. Write the weights atomically with their config and provenance.

The shipped models/perception/region_proposer.pt was made by
``objattn pretrain-proposals`` with the defaults below.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from drake_objattn import resources
from drake_objattn.perception.scene_shards import read_shard

# The renderer (pydrake, torch) is imported where it is used: `objattn`'s
# parser reads this module's defaults, and every command would pay its imports.

#: The shipped weights (drake_objattn.resources); the default --out, so a
#: rerun in a source checkout reproduces models/perception/region_proposer.pt.
DEFAULT_WEIGHTS = resources.region_proposer_path()
#: Rendered training shards: a scratch folder relative to the working directory.
DEFAULT_DATA_DIR = Path("results") / "proposal_data"


@dataclasses.dataclass(frozen=True)
class PretrainConfig:
    seed: int = 0
    num_worlds: int = 100
    frames_per_world: int = 25
    epochs: int = 16
    batch_size: int = 16
    lr: float = 1e-3
    num_threads: int = 2
    # Anchor labels (ProposalConfig): the IoU below which an anchor is a
    # negative, and part negatives (0 = off); see proposal_training.label_anchors.
    negative_iou: float = 0.3
    part_negatives: float = 0.0
    # Printed cartons stood in front of objects in half the training frames
    # (random_scenes.SceneSetConfig.occluder_pool).
    occluders: bool = False

    def proposal_config(self):
        from drake_objattn.perception.proposal_config import ProposalConfig

        return ProposalConfig(negative_iou=self.negative_iou,
                              part_negative_inside=self.part_negatives)

    def checkpoint_name(self) -> str:
        """The resume file of this training run: one per set of training
        settings, so a run with other labels never resumes another's epochs."""
        import hashlib
        import json

        blob = json.dumps({k: v for k, v in dataclasses.asdict(self).items()
                           if k != "num_threads"}, sort_keys=True)
        return f"training_checkpoint_{hashlib.sha1(blob.encode()).hexdigest()[:8]}.pt"


def load_frames(shard_paths) -> tuple[list[np.ndarray], list[np.ndarray], list[tuple]]:
    """(rgb frames, gt boxes, families) of all shards, in order."""
    rgbs, boxes, families = [], [], []
    for path in shard_paths:
        shard = read_shard(path)
        rgbs.extend(shard.rgb)
        boxes.extend(shard.boxes)
        families.extend(shard.families)
    return rgbs, boxes, families


def check_task_independent(families) -> None:
    """The training set must hold clutter only."""
    from drake_objattn.world.random_scenes import TASK_FAMILIES

    for i, frame in enumerate(families):
        bad = set(frame) & set(TASK_FAMILIES)
        if bad:
            raise ValueError(f"training frame {i} contains task objects {sorted(bad)}; "
                             "the meta-attention must be trained on clutter only")


def backbone_features(model, rgbs, *, progress: bool = True):
    """(M, 112, h, w) stride-16 maps of the frozen backbone for every frame."""
    import torch
    from tqdm import tqdm

    from drake_objattn.perception.backbone import preprocess_rgb
    from drake_objattn.perception.backbone_stages import stride16_features

    maps = []
    with torch.inference_mode():
        for start in tqdm(range(0, len(rgbs), 16), desc="backbone", unit="x16",
                          disable=not progress):
            batch = preprocess_rgb(np.stack(rgbs[start:start + 16]))
            maps.append(stride16_features(model, batch))
    return torch.cat(maps)


def pretrain_proposals(
    config: PretrainConfig,
    *,
    out: Path = DEFAULT_WEIGHTS,
    data_dir: Path = DEFAULT_DATA_DIR,
    progress: bool = True,
) -> dict:
    """Renders, trains and saves; returns a summary (times, losses, sizes)."""
    import torch

    from drake_objattn.perception.backbone import load_efficientnet_lite0
    from drake_objattn.perception.proposal_net import save_proposal_net
    from drake_objattn.perception.proposal_training import train_proposal_head
    from drake_objattn.pretraining.scene_renderer import render_scene_set
    from drake_objattn.world.random_scenes import SceneSetConfig, scene_set_key

    torch.manual_seed(config.seed)
    t0 = time.perf_counter()
    proposal_config = config.proposal_config()  # bad labels fail before any rendering
    scenes = SceneSetConfig(seed=config.seed, num_worlds=config.num_worlds,
                            frames_per_world=config.frames_per_world, task_objects=False,
                            occluder_pool=3 if config.occluders else 0)
    shard_dir = Path(data_dir) / f"train_{scene_set_key(scenes)}"
    paths = render_scene_set(shard_dir, scenes, progress=progress)
    rgbs, boxes, families = load_frames(paths)
    check_task_independent(families)
    t_render = time.perf_counter() - t0

    model = load_efficientnet_lite0(num_threads=config.num_threads)
    features = backbone_features(model, rgbs, progress=progress)
    t_features = time.perf_counter() - t0 - t_render
    height, width = rgbs[0].shape[:2]
    net, history = train_proposal_head(
        features, boxes, (width, height), proposal_config, seed=config.seed,
        epochs=config.epochs, lr=config.lr, batch_size=config.batch_size, progress=progress,
        checkpoint_path=shard_dir / config.checkpoint_name(),
        resume_state=(shard_dir / config.checkpoint_name()
                      if (shard_dir / config.checkpoint_name()).is_file() else None))
    t_train = time.perf_counter() - t0 - t_render - t_features
    summary = {
        "pretrain_config": dataclasses.asdict(config),
        "frames": len(rgbs),
        "boxes": int(sum(len(b) for b in boxes)),
        "render_s": round(t_render, 1),
        "features_s": round(t_features, 1),
        "train_s": round(t_train, 1),
        "final_loss": history[-1] if history else None,
    }
    save_proposal_net(net, out, extra={"trained_by": "objattn pretrain-proposals", **summary})
    summary["weights"] = str(out)
    return summary
