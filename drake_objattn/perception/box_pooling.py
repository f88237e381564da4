"""The pixels and feature cells of a proposal box, for f(o)
(perception/featurizer.py):

* :func:`roi_mean_pool` -- the exact area-weighted mean of a feature map over
  the cells each box covers (shared mode);
* :func:`grow_box` -- a box grown to a minimum side inside the image (crop
  mode); :func:`context_crops` -- square crops around each box with context,
  resized (context mode);
* :func:`validate_rgb` -- the check of an input frame.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from drake_objattn.perception.boxes import validate_boxes

__all__ = ["BOUNDS_TOL", "context_crops", "grow_box", "resize", "resize_to", "roi_mean_pool",
           "validate_rgb"]

#: Boxes may exceed the image by this much (float32 rounding) before it is an error.
BOUNDS_TOL = 1e-3


def validate_rgb(rgb) -> tuple[int, int]:
    """Checks an (H, W, 3) uint8 RGB image; returns (H, W)."""
    if not isinstance(rgb, np.ndarray):
        raise TypeError(f"rgb must be a numpy uint8 (H, W, 3) array, got {type(rgb).__name__}")
    if rgb.dtype != np.uint8:
        raise TypeError(f"rgb must have dtype uint8, got {rgb.dtype} (shape {rgb.shape})")
    if rgb.ndim != 3:
        raise ValueError(f"rgb must have shape (H, W, 3), got shape {rgb.shape}")
    if rgb.shape[2] != 3:
        raise ValueError(
            f"rgb must have 3 channels (RGB), got {rgb.shape[2]} channels (shape {rgb.shape})")
    if rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError(f"rgb is an empty image (shape {rgb.shape})")
    return int(rgb.shape[0]), int(rgb.shape[1])


def _overlap_weights(lo: torch.Tensor, hi: torch.Tensor, n_cells: int, stride: float):
    """(N, n_cells) length of [lo, hi) covered by each cell [j*s, (j+1)*s), rows sum to 1."""
    edges = torch.arange(n_cells + 1, dtype=torch.float64) * stride
    w = (torch.minimum(hi[:, None], edges[None, 1:])
         - torch.maximum(lo[:, None], edges[None, :-1])).clamp_min(0.0)
    return w / w.sum(dim=1, keepdim=True)


def roi_mean_pool(feature_map, boxes, stride: float):
    """Exact area-weighted mean of a feature map over pixel boxes.

    Cell ``(i, j)`` of a stride-``s`` map is taken to cover the pixels
    ``[j*s, (j+1)*s) x [i*s, (i+1)*s)``; each box's vector is the mean of the
    map upsampled (nearest) to pixel resolution over the box, i.e. cells are
    weighted by their overlap area with the box.  Boxes smaller than a cell
    get the cell(s) they fall in.  Computed with separable overlap matrices
    ``Wy (N, h)``, ``Wx (N, w)`` and one einsum.

    Args:
        feature_map: ``(C, h, w)`` (or ``(1, C, h, w)``) torch tensor or
            numpy array.
        boxes: ``(N, 4)`` pixel xyxy, inside ``[0, w*s] x [0, h*s]``,
            ``x2 > x1``, ``y2 > y1``.
        stride: pixels per feature cell (> 0).

    Returns:
        ``(N, C)`` float32, a torch tensor if ``feature_map`` is one (same
        device), else a numpy array.
    """
    is_numpy = isinstance(feature_map, np.ndarray)
    if is_numpy:
        fmap = torch.from_numpy(np.ascontiguousarray(feature_map))
    elif isinstance(feature_map, torch.Tensor):
        fmap = feature_map
    else:
        raise TypeError(f"feature_map must be a torch tensor or numpy array, got "
                        f"{type(feature_map).__name__}")
    if fmap.ndim == 4 and fmap.shape[0] == 1:
        fmap = fmap[0]
    if fmap.ndim != 3 or 0 in fmap.shape:
        raise ValueError(f"feature_map must be a non-empty (C, h, w) map, got shape "
                         f"{tuple(feature_map.shape)}")
    if not (fmap.is_floating_point()):
        raise TypeError(f"feature_map must be floating point, got dtype {fmap.dtype}")
    if isinstance(stride, bool) or not isinstance(stride, (int, float)) or not (
            math.isfinite(stride) and stride > 0):
        raise ValueError(f"stride={stride!r} must be a positive number")
    c, h, w = (int(v) for v in fmap.shape)
    b = validate_boxes(boxes, w * stride, h * stride, tolerance=BOUNDS_TOL, clip=True)
    n = len(b)
    if n == 0:
        out = torch.zeros((0, c), dtype=torch.float32, device=fmap.device)
        return out.numpy() if is_numpy else out
    bt = torch.from_numpy(b)
    wy = _overlap_weights(bt[:, 1], bt[:, 3], h, float(stride))
    wx = _overlap_weights(bt[:, 0], bt[:, 2], w, float(stride))
    f = fmap.detach().to(torch.float32)
    out = torch.einsum("ny,cyx,nx->nc", wy.to(f), f, wx.to(f))
    return out.numpy() if is_numpy else out


def _grow_1d(lo: float, hi: float, min_side: int, limit: int) -> tuple[int, int]:
    a, b = int(math.floor(lo)), int(math.ceil(hi))
    a, b = max(a, 0), min(b, limit)
    side = min(min_side, limit)
    if b - a < side:
        centre = 0.5 * (lo + hi)
        a = int(round(centre - side / 2.0))
        a = min(max(a, 0), limit - side)
        b = a + side
    return a, b


def grow_box(box, min_side: int, width: int, height: int) -> tuple[int, int, int, int]:
    """Integer crop ``(x1, y1, x2, y2)`` covering ``box``, each side at least
    ``min(min_side, image side)`` pixels, centred on the box and shifted to
    stay inside the ``width x height`` image."""
    x1, y1, x2, y2 = (float(v) for v in box)
    cx1, cx2 = _grow_1d(x1, x2, min_side, width)
    cy1, cy2 = _grow_1d(y1, y2, min_side, height)
    return cx1, cy1, cx2, cy2


def context_crops(rgb: np.ndarray, boxes, size: int, context: float = 1.3) -> np.ndarray:
    """(N, size, size, 3) uint8: for each pixel xyxy box, the square of side
    ``context`` x its longer side around its centre, resized to ``size`` px
    (bilinear; zero outside the image). The context lets a network see the
    object whole and upright at about the scale ImageNet photographs show it."""
    import cv2

    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    out = np.zeros((len(boxes), size, size, 3), np.uint8)
    src = np.ascontiguousarray(rgb)
    for i, (x0, y0, x1, y1) in enumerate(boxes):
        s = size / (max(x1 - x0, y1 - y0) * context)
        M = np.array([[s, 0.0, size / 2 - s * (x0 + x1) / 2],
                      [0.0, s, size / 2 - s * (y0 + y1) / 2]])
        out[i] = cv2.warpAffine(src, M, (size, size), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out


def resize_to(rgb: np.ndarray, size: int) -> np.ndarray:
    import cv2

    h, w = rgb.shape[:2]
    interp = cv2.INTER_AREA if (h >= size and w >= size) else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(rgb), (size, size), interpolation=interp)


def resize(rgb: np.ndarray, scale: float) -> np.ndarray:
    import cv2

    h, w = rgb.shape[:2]
    size = (max(1, int(round(w * scale))), max(1, int(round(h * scale))))
    interp = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(rgb), size, interpolation=interp)
