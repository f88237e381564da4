"""A non-learned region proposer: objects are what stands above the table.

The baseline for the learned meta-attention. From the depth image and the
camera's calibration (intrinsics K and pose X_WC, which a robot knows), every
pixel gets a height in the world; the table is the most common height; pixels
more than `min_height` above it form blobs (OpenCV connected components), and
each blob's bounding box is a proposal, scored by its area.
"""

from __future__ import annotations

import cv2
import numpy as np


def pixel_heights(depth: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray) -> np.ndarray:
    """World z [m] of each pixel (nan where the depth is invalid)."""
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"depth must be a non-empty (H, W) image, got shape {depth.shape}")
    height, width = depth.shape
    u, v = np.meshgrid(np.arange(width) + 0.0, np.arange(height) + 0.0)
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    valid = np.isfinite(depth) & (depth > 0)
    z = np.where(valid, depth, 0.0)
    points = np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], axis=-1)
    R, p = camera_pose[:3, :3], camera_pose[:3, 3]
    world_z = points @ R[2] + p[2]
    return np.where(valid, world_z, np.nan)


def propose_from_depth(
    depth: np.ndarray,
    intrinsics: np.ndarray,
    camera_pose: np.ndarray,
    *,
    min_height: float = 0.006,
    min_area: int = 40,
    top_n: int = 30,
) -> tuple[np.ndarray, np.ndarray]:
    """(boxes (N, 4) float32 xyxy, scores (N,)) of blobs above the table."""
    z = pixel_heights(depth, intrinsics, camera_pose)
    finite = z[np.isfinite(z)]
    if finite.size == 0:
        return np.zeros((0, 4), np.float32), np.zeros(0, np.float32)
    bins = np.round(finite, 2)
    values, counts = np.unique(bins, return_counts=True)
    table_z = float(values[np.argmax(counts)])
    mask = (np.nan_to_num(z, nan=-np.inf) > table_z + min_height).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    boxes, scores = [], []
    for i in range(1, count):
        x, y, w, h, area = stats[i]
        if area >= min_area:
            boxes.append([x, y, x + w, y + h])
            scores.append(float(area))
    order = np.argsort(scores)[::-1][:top_n]
    boxes = np.asarray(boxes, np.float32).reshape(-1, 4)[order]
    scores = np.asarray(scores, np.float32)[order]
    return boxes, scores / max(1.0, float(scores.max(initial=1.0)))
