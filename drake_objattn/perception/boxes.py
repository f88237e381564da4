"""Axis-aligned box utilities for the meta-attention (torch + OpenCV, no torchvision).

All boxes are pixel ``xyxy``: ``(x0, y0, x1, y1)`` with ``x1 > x0``,
``y1 > y0``; a box's width is ``x1 - x0`` (no "+1" convention).  An image of
``width x height`` pixels spans ``[0, width] x [0, height]``.

* :func:`box_area`, :func:`box_iou` -- areas and pairwise IoU (torch), and
  :func:`box_iou_np` (numpy).
* :func:`nms` -- greedy non-maximum suppression: ``cv2.dnn.NMSBoxes``.
* :func:`encode_deltas` / :func:`decode_deltas` -- the Faster R-CNN
  ``(dx, dy, dw, dh)`` box parametrisation relative to anchors.
* :func:`make_anchors` -- the anchor grid of a region proposal network.
* :func:`clip_boxes`, :func:`validate_boxes` -- keep boxes inside the image /
  reject malformed ones with an error that quotes the first bad box.
* :func:`label_box` -- the box of one object's visible pixels in a label image.

Why NMS is OpenCV's and IoU is ours. ``cv2.dnn.NMSBoxes`` takes float
``xywh`` boxes (``Rect2d``: no rounding, no "+1": IoU = inter / (a + b -
inter), as here) and suppresses at IoU ``> threshold``, like the hand-written
torch NMS it replaced. Measured before the switch (OpenCV 5.1): identical
keep lists, order included, on 2000 random cases (5-300 float or integer
boxes, score ties, exact duplicates, thresholds 0 / 0.3 / 0.5 / 0.7 / 0.95),
on boxes whose IoU equals the threshold exactly, and on all 96 NMS calls of
the shipped region proposer over 48 rendered frames of the eight scenarios
(6981 kept boxes; the run-time 0.95 / top 300 and the proposer's own
0.6 / top 30), so the proposals and the attention figures do not change;
it is also ~8x faster (2 ms vs 16 ms for 215 boxes). Two OpenCV semantics
are worked around in :func:`nms`: scores ``<= score_threshold`` (at least 0)
are dropped, and ``top_k`` caps the candidates before NMS, not the output.
OpenCV has no pairwise IoU matrix, so :func:`box_iou` / :func:`box_iou_np`
stay, and nms_with_voting (perception/proposal_filters.py) keeps its own
greedy loop: it needs the IoU matrix for the voting anyway and suppresses at
``>= iou``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
import torch

__all__ = [
    "DELTA_CLAMP",
    "box_area",
    "box_iou",
    "nms",
    "encode_deltas",
    "decode_deltas",
    "make_anchors",
    "clip_boxes",
    "validate_boxes",
]

#: Upper clamp on predicted ``dw``/``dh`` before ``exp`` (as in Detectron /
#: torchvision): a box can grow at most 1000/16 = 62.5x its anchor.
DELTA_CLAMP = math.log(1000.0 / 16.0)


def _check_xyxy(boxes: torch.Tensor, name: str) -> None:
    if not isinstance(boxes, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(boxes).__name__}")
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise ValueError(f"{name} must have shape (N, 4), got {tuple(boxes.shape)}")


def box_area(boxes: torch.Tensor) -> torch.Tensor:
    """Areas ``(N,)`` of ``(N, 4)`` xyxy boxes; degenerate boxes give 0."""
    _check_xyxy(boxes, "boxes")
    w = (boxes[:, 2] - boxes[:, 0]).clamp(min=0)
    h = (boxes[:, 3] - boxes[:, 1]).clamp(min=0)
    return w * h


def box_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise intersection-over-union ``(N, M)`` of ``a (N, 4)`` and ``b (M, 4)``.

    Pairs whose union is empty (two degenerate boxes) get IoU 0.
    """
    _check_xyxy(a, "a")
    _check_xyxy(b, "b")
    # Per-coordinate (contiguous 1-D) broadcasts: much faster on CPU than a
    # broadcast over the strided last axis of (N, 1, 2) / (1, M, 2) views.
    ax0, ay0, ax1, ay1 = (a[:, k].contiguous()[:, None] for k in range(4))
    bx0, by0, bx1, by1 = (b[:, k].contiguous()[None, :] for k in range(4))
    iw = (torch.minimum(ax1, bx1) - torch.maximum(ax0, bx0)).clamp_(min=0)
    ih = (torch.minimum(ay1, by1) - torch.maximum(ay0, by0)).clamp_(min=0)
    inter = iw.mul_(ih)
    union = (box_area(a)[:, None] + box_area(b)[None, :]) - inter
    # union == 0 implies inter == 0, so clamping gives IoU 0 there (and avoids
    # torch.where with a scalar, which is a slow path on CPU).
    return inter.div_(union.clamp_(min=torch.finfo(union.dtype).tiny))


def nms(
    boxes: torch.Tensor,
    scores: torch.Tensor,
    iou_threshold: float,
    *,
    max_output: int | None = None,
) -> torch.Tensor:
    """Greedy non-maximum suppression (OpenCV's ``cv2.dnn.NMSBoxes``).

    Visits boxes by decreasing score (ties: lower index first) and keeps a box
    unless its IoU with an already kept box is ``> iou_threshold``.

    Args:
        boxes: ``(N, 4)`` xyxy.
        scores: ``(N,)``; any real values (the ranking is all that is used).
        iou_threshold: suppression threshold in ``[0, 1]``.
        max_output: keep at most this many boxes (the first of the full
            result).

    Returns:
        ``int64`` indices into ``boxes`` of the kept boxes, sorted by
        decreasing score.
    """
    _check_xyxy(boxes, "boxes")
    if scores.ndim != 1 or scores.shape[0] != boxes.shape[0]:
        raise ValueError(
            f"scores must have shape ({boxes.shape[0]},) to match boxes, got {tuple(scores.shape)}"
        )
    if not 0.0 <= float(iou_threshold) <= 1.0:
        raise ValueError(f"iou_threshold must be in [0, 1], got {iou_threshold!r}")
    if max_output is not None and (isinstance(max_output, bool) or int(max_output) < 0):
        raise ValueError(f"max_output must be a non-negative int or None, got {max_output!r}")
    n = boxes.shape[0]
    limit = n if max_output is None else min(n, int(max_output))
    if n == 0 or limit == 0:
        return torch.zeros(0, dtype=torch.int64, device=boxes.device)
    # OpenCV sorts by score itself, but drops scores <= its score_threshold
    # (which must be >= 0), and its top_k caps the candidates, not the output.
    # So the boxes go in already sorted (stable: ties by index), with scores
    # n, n-1, ..., 1 (exact in float32 up to 2**24 boxes), no top_k, and the
    # result is truncated here.
    order = torch.sort(scores.detach().cpu(), descending=True, stable=True).indices
    b = boxes.detach().cpu()[order].to(torch.float64).numpy()
    xywh = np.column_stack([b[:, 0], b[:, 1], b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]])
    ranks = np.arange(n, 0, -1, dtype=np.float32)
    keep = np.asarray(cv2.dnn.NMSBoxes(xywh, ranks, 0.0, float(iou_threshold)), np.int64)
    return order[torch.from_numpy(keep.reshape(-1))][:limit].to(boxes.device)


def encode_deltas(anchors: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Regression targets ``(N, 4)`` = ``(dx, dy, dw, dh)`` taking ``anchors`` to ``gt``.

    ``dx = (gx - ax) / aw``, ``dy = (gy - ay) / ah``, ``dw = log(gw / aw)``,
    ``dh = log(gh / ah)`` with box centres ``(x, y)`` and sizes ``(w, h)``.
    Both inputs are ``(N, 4)`` xyxy with positive sizes.
    """
    _check_xyxy(anchors, "anchors")
    _check_xyxy(gt, "gt")
    if anchors.shape != gt.shape:
        raise ValueError(
            f"anchors {tuple(anchors.shape)} and gt {tuple(gt.shape)} must have the same shape"
        )
    aw = anchors[:, 2] - anchors[:, 0]
    ah = anchors[:, 3] - anchors[:, 1]
    ax = anchors[:, 0] + 0.5 * aw
    ay = anchors[:, 1] + 0.5 * ah
    gw = gt[:, 2] - gt[:, 0]
    gh = gt[:, 3] - gt[:, 1]
    gx = gt[:, 0] + 0.5 * gw
    gy = gt[:, 1] + 0.5 * gh
    return torch.stack(
        [(gx - ax) / aw, (gy - ay) / ah, torch.log(gw / aw), torch.log(gh / ah)], dim=1
    )


def decode_deltas(anchors: torch.Tensor, deltas: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`encode_deltas`: boxes ``(N, 4)`` xyxy.

    ``dw``/``dh`` are clamped to ``<=`` :data:`DELTA_CLAMP` so ``exp`` cannot
    overflow for untrained / wild predictions.
    """
    _check_xyxy(anchors, "anchors")
    _check_xyxy(deltas, "deltas")
    if anchors.shape != deltas.shape:
        raise ValueError(
            f"anchors {tuple(anchors.shape)} and deltas {tuple(deltas.shape)} must have the "
            "same shape"
        )
    aw = anchors[:, 2] - anchors[:, 0]
    ah = anchors[:, 3] - anchors[:, 1]
    ax = anchors[:, 0] + 0.5 * aw
    ay = anchors[:, 1] + 0.5 * ah
    cx = ax + deltas[:, 0] * aw
    cy = ay + deltas[:, 1] * ah
    w = aw * torch.exp(deltas[:, 2].clamp(max=DELTA_CLAMP))
    h = ah * torch.exp(deltas[:, 3].clamp(max=DELTA_CLAMP))
    return torch.stack([cx - 0.5 * w, cy - 0.5 * h, cx + 0.5 * w, cy + 0.5 * h], dim=1)


def make_anchors(
    feature_hw: tuple[int, int],
    stride: int,
    sizes: Sequence[float],
    ratios: Sequence[float],
) -> torch.Tensor:
    """Anchor boxes ``(H * W * A, 4)`` float32 pixel xyxy, ``A = len(sizes) * len(ratios)``.

    Anchors are centred on feature cells, ``((x + 0.5) * stride,
    (y + 0.5) * stride)``.  An anchor of size ``s`` and ratio ``r``
    (height / width) is ``s / sqrt(r)`` wide and ``s * sqrt(r)`` tall, so its
    area is ``s**2``.  Row ``(y * W + x) * A + a`` is anchor ``a`` of cell
    ``(y, x)``, with ``a = size_index * len(ratios) + ratio_index``.
    """
    h, w = (int(v) for v in feature_hw)
    if h <= 0 or w <= 0:
        raise ValueError(f"feature_hw must be positive (H, W), got {feature_hw!r}")
    if stride <= 0:
        raise ValueError(f"stride must be positive, got {stride!r}")
    if not sizes or any(s <= 0 for s in sizes):
        raise ValueError(f"sizes must be a non-empty sequence of positive values, got {sizes!r}")
    if not ratios or any(r <= 0 for r in ratios):
        raise ValueError(f"ratios must be a non-empty sequence of positive values, got {ratios!r}")
    size_t = torch.tensor(list(sizes), dtype=torch.float64)
    ratio_t = torch.tensor(list(ratios), dtype=torch.float64)
    aw = (size_t[:, None] / torch.sqrt(ratio_t)[None, :]).reshape(-1)
    ah = (size_t[:, None] * torch.sqrt(ratio_t)[None, :]).reshape(-1)
    base = torch.stack([-0.5 * aw, -0.5 * ah, 0.5 * aw, 0.5 * ah], dim=1)  # (A, 4)
    cy = (torch.arange(h, dtype=torch.float64) + 0.5) * stride
    cx = (torch.arange(w, dtype=torch.float64) + 0.5) * stride
    yy, xx = torch.meshgrid(cy, cx, indexing="ij")
    centres = torch.stack([xx, yy, xx, yy], dim=-1).reshape(-1, 1, 4)  # (H*W, 1, 4)
    return (centres + base[None]).reshape(-1, 4).to(torch.float32)


def clip_boxes(boxes: torch.Tensor, width: float, height: float) -> torch.Tensor:
    """Boxes clamped to the image ``[0, width] x [0, height]`` (new tensor)."""
    _check_xyxy(boxes, "boxes")
    if width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive, got width={width!r}, height={height!r}")
    x = boxes[:, 0::2].clamp(0, float(width))
    y = boxes[:, 1::2].clamp(0, float(height))
    return torch.stack([x[:, 0], y[:, 0], x[:, 1], y[:, 1]], dim=1)


def validate_boxes(
    boxes: np.ndarray | torch.Tensor,
    width: float,
    height: float,
    *,
    tolerance: float = 1.0,
    name: str = "boxes",
    clip: bool = False,
) -> np.ndarray:
    """Checks that ``boxes`` is a valid ``(N, 4)`` set of in-image pixel xyxy
    boxes and returns them as a float64 array (N = 0 is fine).

    Checks, in order: shape ``(N, 4)``, all values finite, ``x1 > x0`` and
    ``y1 > y0``, and ``-tolerance <= x0, y0`` and ``x1 <= width + tolerance``,
    ``y1 <= height + tolerance``. A ``ValueError`` names the problem and
    quotes the first offending box and its index. With ``clip`` the
    returned copy is clipped to the image (float32 rounding of boxes that
    touch the border may exceed it by up to ``tolerance``).
    """
    if width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive, got width={width!r}, height={height!r}")
    if isinstance(boxes, torch.Tensor):
        arr = boxes.detach().cpu().numpy()
    else:
        try:
            arr = np.asarray(boxes)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be an (N, 4) array of numbers: {exc}") from None
    if arr.size == 0 and (arr.ndim == 1 or (arr.ndim == 2 and arr.shape[1] == 4)):
        return np.zeros((0, 4), np.float64)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name} must have shape (N, 4) pixel xyxy, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise ValueError(f"{name} must be real numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)

    def first_bad(mask: np.ndarray, what: str) -> str:
        i = int(np.flatnonzero(mask)[0])
        return f"{name}[{i}] = {arr[i].tolist()!r} {what} ({int(mask.sum())} of {len(arr)} boxes bad)"

    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        raise ValueError(f"{name} contains non-finite values: {first_bad(bad, 'is not finite')}")
    bad = (arr[:, 2] <= arr[:, 0]) | (arr[:, 3] <= arr[:, 1])
    if bad.any():
        raise ValueError(f"{name} contains a degenerate box: "
                         f"{first_bad(bad, 'is degenerate (needs x1 > x0 and y1 > y0)')}")
    bad = (
        (arr[:, 0] < -tolerance)
        | (arr[:, 1] < -tolerance)
        | (arr[:, 2] > width + tolerance)
        | (arr[:, 3] > height + tolerance)
    )
    if bad.any():
        where = f"{width:g}x{height:g} (width x height) image"
        raise ValueError(f"{name} contains a box outside the {where}: "
                         f"{first_bad(bad, f'is out of bounds of the {where}')}")
    if clip:
        arr = arr.copy()
        arr[:, [0, 2]] = np.clip(arr[:, [0, 2]], 0.0, width)
        arr[:, [1, 3]] = np.clip(arr[:, [1, 3]], 0.0, height)
    return arr


def box_iou_np(a, b) -> np.ndarray:
    """Pairwise IoU ``(N, M)`` of numpy ``(N, 4)`` and ``(M, 4)`` xyxy boxes
    (the numpy twin of :func:`box_iou` for evaluation and post-processing)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    # Per coordinate, not as (N, M, 2) arrays reduced by np.prod: the same
    # float64 operations in the same order (so the same bits), in a third of
    # the time for the proposer's 300 candidates.
    iw = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    ih = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    inter = np.clip(iw, 0, None, out=iw) * np.clip(ih, 0, None, out=ih)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / (area_a[:, None] + area_b[None, :] - inter)


def label_box(label: np.ndarray, value: int, *, min_pixels: int) -> np.ndarray | None:
    """Pixel xyxy box (float32) of the pixels of `label` equal to `value`
    (the visible part of one object in a label image), or None when fewer
    than `min_pixels` are visible."""
    ys, xs = np.nonzero(label == value)
    if xs.size < min_pixels:
        return None
    return np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], np.float32)


#: An object counts as seen in a label image from this many visible pixels on.
MIN_GT_PIXELS = 20


def gt_boxes_from_label(label: np.ndarray, objects: dict) -> dict:
    """name -> (4,) pixel xyxy box of the visible pixels of each object
    (`objects`: name -> anything with a `.body` whose index() is its label),
    NaN when fewer than MIN_GT_PIXELS are visible."""
    out = {}
    for name, obj in objects.items():
        box = label_box(label, int(obj.body.index()), min_pixels=MIN_GT_PIXELS)
        out[name] = box if box is not None else np.full(4, np.nan, np.float32)
    return out
