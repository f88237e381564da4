"""Rendered scene sets on disk: one compressed .npz shard per world.

A shard holds the frames of one world of pretraining/scene_renderer.py
(RandomSceneRenderer, render_shard): rgb (F, H, W, 3)
uint8, the ground-truth boxes of all frames concatenated with per-frame
offsets, their families and variants, optionally depth, and the camera's
pose and intrinsics. Shards are written atomically and skipped when present,
so an interrupted render resumes where it stopped.
"""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from drake_objattn.atomic_io import atomic_write

SHARD_FORMAT = "drake_objattn.scene_shard/1"


@dataclasses.dataclass(frozen=True)
class SceneShard:
    rgb: np.ndarray  # (F, H, W, 3) uint8
    boxes: list  # F arrays (K_f, 4) float32
    families: list  # F tuples of str
    variants: list  # F tuples of str
    depth: np.ndarray | None  # (F, H, W) float32 or None
    camera_pose: np.ndarray  # X_WC (4, 4)
    intrinsics: np.ndarray  # K (3, 3)

    def __len__(self) -> int:
        return len(self.rgb)


def shard_path(directory: Path, world_index: int) -> Path:
    return Path(directory) / f"world_{world_index:04d}.npz"


def write_shard(path: Path, frames, *, camera_pose, intrinsics, config: dict) -> Path:
    offsets = np.cumsum([0] + [len(f.boxes) for f in frames])
    arrays = {
        "format": np.array(SHARD_FORMAT),
        "config": np.array(json.dumps(config)),
        "rgb": np.stack([f.rgb for f in frames]),
        "boxes": np.concatenate([f.boxes for f in frames]).astype(np.float32).reshape(-1, 4),
        "offsets": offsets.astype(np.int64),
        "families": np.array([fam for f in frames for fam in f.families], dtype=str),
        "variants": np.array([v for f in frames for v in f.variants], dtype=str),
        "camera_pose": np.asarray(camera_pose, dtype=np.float64),
        "intrinsics": np.asarray(intrinsics, dtype=np.float64),
    }
    if frames[0].depth is not None:
        arrays["depth"] = np.stack([f.depth for f in frames]).astype(np.float16)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return atomic_write(path, buffer.getvalue())


def read_shard(path: Path) -> SceneShard:
    """Loads a shard; a missing, truncated or foreign file names itself."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scene shard not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["format"]) != SHARD_FORMAT:
                raise ValueError(f"format {str(data['format'])!r} is not {SHARD_FORMAT!r}")
            offsets = data["offsets"]
            boxes, families = data["boxes"], data["families"]
            variants = data["variants"]
            spans = list(zip(offsets[:-1], offsets[1:]))
            return SceneShard(
                rgb=data["rgb"],
                boxes=[boxes[a:b] for a, b in spans],
                families=[tuple(families[a:b]) for a, b in spans],
                variants=[tuple(variants[a:b]) for a, b in spans],
                depth=data["depth"].astype(np.float32) if "depth" in data else None,
                camera_pose=data["camera_pose"],
                intrinsics=data["intrinsics"],
            )
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"scene shard {path} is unreadable: {e}") from None
