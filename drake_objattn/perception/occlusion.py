"""Depth cues of the meta-attention: which box lies in front of which.

The PR2's head carries a Kinect; the head camera here renders depth with
colour (diagram.py). A mug standing behind a cereal box shows only its upper
part, and three things then go wrong on colour alone (measured on
diagrams/pour_foreign_clutter.yaml, held-out positions 5 and 15):

* NMS lets a better-scoring box on the mug's upper quarter delete the
  whole-mug box, and box voting averages boxes of the two objects;
* the part rule (proposal_filters.suppress_parts) takes the mug for a part of the
  cereal box, whose grown box holds 88 % of it;
* the crop of f(o) around the mug is half cereal box, so W prefers the
  purple cup.

A box's near surface, `near_surface_depth`, is a low percentile of the depth
in its central part. Boxes whose near surfaces lie at least `depth_gap`
apart are not duplicates of each other, and one lying that far behind
another is not its part (`behind`); and the pixels of a crop nearer than its box's near
surface by `margin` are its occluders, greyed out before f(o) is computed
(`mask_occluders`). Numpy only.
"""

from __future__ import annotations

import numpy as np

#: The central fraction of a box (per side: 0.25 keeps the middle half)
#: whose depth describes the box's object ...
CENTRE_SHRINK = 0.25
#: ... and the percentile of it taken as the object's near surface.
NEAR_PERCENTILE = 25.0
#: Occluder pixels become this colour (the ImageNet mean, 0-255), which the
#: network reads as nothing in particular.
OCCLUDER_FILL = (124, 116, 104)


def check_depth(depth, size: tuple[int, int]) -> np.ndarray:
    """`depth` as an (H, W) float32 array of metres, checked against the
    image size (width, height); inf or nan where nothing was seen."""
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[..., 0]
    width, height = size
    if depth.shape != (height, width):
        raise ValueError(f"depth image has shape {depth.shape}, expected ({height}, {width})")
    return depth


def near_surface_depth(boxes, depth: np.ndarray) -> np.ndarray:
    """(N,) depth [m] of each pixel-xyxy box's near surface: the
    NEAR_PERCENTILE of the finite depth in its central part (inf when it
    has none)."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    height, width = depth.shape
    out = np.full(len(b), np.inf)
    for i, (x0, y0, x1, y1) in enumerate(b):
        dx, dy = CENTRE_SHRINK * (x1 - x0), CENTRE_SHRINK * (y1 - y0)
        c0, c1 = int(np.floor(x0 + dx)), int(np.ceil(x1 - dx))
        r0, r1 = int(np.floor(y0 + dy)), int(np.ceil(y1 - dy))
        c0, r0 = min(max(c0, 0), width - 1), min(max(r0, 0), height - 1)
        patch = depth[r0:max(min(r1, height), r0 + 1), c0:max(min(c1, width), c0 + 1)]
        finite = patch[np.isfinite(patch)]
        if finite.size:
            out[i] = np.percentile(finite, NEAR_PERCENTILE)
    return out


def behind(near: np.ndarray, depth_gap: float) -> np.ndarray:
    """(N, N) bools: [i, k] is True when box k's near surface lies at least
    `depth_gap` [m] behind box i's (k is another object, seen behind i).
    All False when depth_gap <= 0 (depth unused)."""
    near = np.asarray(near, dtype=np.float64).reshape(-1)
    if depth_gap <= 0:
        return np.zeros((len(near), len(near)), bool)
    with np.errstate(invalid="ignore"):
        gap = near[None, :] - near[:, None]
    return np.nan_to_num(gap, nan=0.0, posinf=0.0, neginf=0.0) >= depth_gap


def crop_region(box, context: float, size: tuple[int, int]) -> tuple[int, int, int, int]:
    """Integer pixel bounds (x0, y0, x1, y1), inside the image, of the square
    of `context` x the box's longer side around its centre: what a context
    crop of f(o) sees (featurizer.context_crops)."""
    x0, y0, x1, y1 = (float(v) for v in np.asarray(box, dtype=np.float64).reshape(4))
    half = 0.5 * context * max(x1 - x0, y1 - y0)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    width, height = size
    return (max(int(np.floor(cx - half)), 0), max(int(np.floor(cy - half)), 0),
            min(int(np.ceil(cx + half)), width), min(int(np.ceil(cy + half)), height))


def mask_occluders(rgb: np.ndarray, depth: np.ndarray, near: float, margin: float,
                   region: tuple[int, int, int, int]) -> np.ndarray | None:
    """A copy of `rgb` whose pixels inside `region` (x0, y0, x1, y1) nearer
    than `near` - `margin` [m] are OCCLUDER_FILL, or None when there are none
    (the frame is used as it is)."""
    if not np.isfinite(near):
        return None
    x0, y0, x1, y1 = region
    occluders = depth[y0:y1, x0:x1] < near - margin
    if not occluders.any():
        return None
    out = np.array(rgb, copy=True)
    out[y0:y1, x0:x1][occluders] = OCCLUDER_FILL
    return out
