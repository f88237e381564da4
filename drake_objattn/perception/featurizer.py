"""Semantic vectors f(o) of object proposals (torch only, no Drake imports).

Devin et al. 2018 take ImageNet-pretrained conv features (AlexNet conv5),
spatially mean-pool them over each proposal box and L2-normalise.  We use
EfficientNet-Lite0 (:mod:`drake_objattn.perception.backbone`) and offer two ways
to get the pooled vector:

* ``mode="shared"`` -- one backbone pass over the whole frame (or reuse of the
  region proposer's pass via ``feature_maps=``), then an exact area-weighted
  mean over the feature cells each box covers (:func:`roi_mean_pool`).
* ``mode="crop"`` -- each box is grown to at least ``min_crop_side`` px
  (clipped to the image), cropped, run through the conv stack at its own
  size, and the chosen stage's output is averaged over the whole crop.

With several stages, each stage's pooled vector is L2-normalised, the
vectors are concatenated and the result L2-normalised again.

Stage study (default ``stages=(16,)``, ``mode="shared"``)
--------------------------------------------------------
Measured with ``python benchmarks/feature_stages.py --json`` (seed 0, 1
thread): 48 single-object
Drake renders, 320x240 (7 mug variants x 3 poses, 3 cups x 3, orange x 6,
lemon x 6, lime x 3, apple x 3; random x, y, yaw on the table), features of
the tight label box (box side 18-59 px, median 44).  Nearest-centroid
(cosine) accuracies, balanced over classes: mug/cup LOVO = leave one *variant*
out (the held-out mug/cup colour is unseen), LOO = leave one sample out;
margin = mean within-class minus mean between-class cosine.  ``crop@112`` =
crop mode with crops resized to 112x112 (study only: too slow for 30 boxes)::

    stages      mode      mug/cup  mug/cup  or/lem  fruit4  mug/cup  or/lem
                          LOVO     LOO      LOO     LOO     margin   margin
    8           shared    0.167    0.587    1.000   1.000   -0.006   +0.081
    16          crop      0.452    0.659    0.917   0.833   -0.006   +0.116
    16          shared    0.532    0.825    1.000   1.000   +0.003   +0.057
    16          crop@112  0.667    0.714    1.000   1.000   -0.006   +0.060
    32          crop      0.167    0.635    0.917   0.875   -0.018   +0.174
    32          shared    0.452    0.794    1.000   1.000   -0.006   +0.139
    32          crop@112  0.746    0.825    1.000   1.000   +0.003   +0.137
    head        crop      0.214    0.611    0.750   0.792   -0.012   +0.195
    head        shared    0.286    0.825    1.000   1.000   +0.000   +0.160
    head        crop@112  0.722    0.849    1.000   1.000   -0.003   +0.180
    16+32       crop      0.294    0.579    0.917   0.875   -0.012   +0.145
    16+32       shared    0.476    0.849    1.000   1.000   -0.002   +0.098
    32+head     shared    0.421    0.849    1.000   1.000   -0.003   +0.150
    16+32+head  shared    0.476    0.794    1.000   1.000   -0.001   +0.119

Findings: (1) orange vs lemon (and the 4 fruits) is perfectly separable in
shared mode at every stage; deeper stages give a larger cosine margin
(16: 0.06, 32: 0.14, head: 0.16).  (2) Mug vs cup as *categories* is not
separable by any stage at this resolution: the cosine margin is ~0
(|margin| <= 0.02) everywhere and leave-one-variant-out accuracy is at or
below chance at native size -- colour dominates, a green mug lands next to
the green cup.  Only upscaled crops (112 px) reach 0.67-0.75 LOVO, at
~25x the cost.  The sample-level LOO (~0.8) comes from recognising the same
variant in another pose, i.e. instance, not category, similarity.
(3) Crop mode at native size is worse than shared mode (small crops have no
context and mostly padding).

Cost (``benchmarks/perception.py``, 320x240, fp32, 1 thread, quietest run):
stem..stride 16 ~30 ms, full net ~37 ms, resuming stride 16 -> 32 ~6.6 ms.
The stride-16 map is exactly what the region proposer consumes, so with the
default ``stages=(16,)`` shared mode reuses the proposer's pass and
featurising 30 boxes costs only the ROI pooling (~0.35 ms); ``(32,)`` or
``(16, 32)`` (better fruit margin, same category blindness) add ~7 ms per
frame by resuming from the stride-16 map (``feature_maps={16: ...}`` does
this automatically).  Default: ``(16,)``, shared.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import torch
from torch import nn

from drake_objattn.perception.backbone import (
    FEATURE_STAGE_INFO,
    HEAD_CHANNELS,
    NUM_CLASSES,
    _check_stage_keys,
    feature_stages,
    preprocess_rgb,
)
from drake_objattn.perception.boxes import validate_boxes

__all__ = [
    "MODES",
    "FeaturizerConfig",
    "FeatureExtractor",
    "roi_mean_pool",
    "grow_box",
    "context_crops",
    "validate_rgb",
]

MODES = ("crop", "shared", "context")
#: Context mode outputs: the pooled 1280-d head ("head") or the 1000 ImageNet logits.
CONTEXT_OUTPUTS = {"head": HEAD_CHANNELS, "logits": NUM_CLASSES}
_STAGE_ORDER = list(FEATURE_STAGE_INFO)
#: Boxes may exceed the image by this much (float32 rounding) before it is an error.
_BOUNDS_TOL = 1e-3


@dataclasses.dataclass(frozen=True)
class FeaturizerConfig:
    """How :class:`FeatureExtractor` computes f(o).

    Attributes:
        stages: keys of :data:`~drake_objattn.perception.backbone.FEATURE_STAGE_INFO`
            to pool (2, 4, 8, 16, 32, "head"); several -> per-stage L2 norm,
            concatenation, L2 norm.  Default (16,): see the module docstring.
        mode: "shared" (one pass per frame + ROI mean pool), "crop" (one
            pass per box crop) or "context" (square context crops through the
            whole network, batched; ``stages`` is ("head",) for the pooled
            1280-d head or ("logits",) for the 1000 ImageNet logits).
        min_crop_side: crop mode grows each box to at least this many pixels
            per side (centred, shifted/clipped to stay in the image).
        input_scale: shared mode resizes the frame by this factor before the
            backbone (boxes are pooled in the scaled map; 1.0 = no resize).
            Must be 1.0 when ``feature_maps`` are passed in.
        crop_size: crop mode only: resize every (grown) crop to
            ``crop_size x crop_size`` (aspect not preserved, like
            :func:`~drake_objattn.perception.backbone.classify`) before the
            backbone; None (default) runs each crop at its own size.
        channels_last: run the backbone on channels-last tensors.  The
            caller must also convert the model
            (``model.to(memory_format=torch.channels_last)``) for a speed-up.
        bf16: run the backbone under ``torch.autocast("cpu", torch.bfloat16)``.
        context: context mode only: the square crop's side over the box's
            longer side (the crop is centred on the box, zero outside the image).
    """

    stages: tuple = (16,)
    mode: str = "shared"
    min_crop_side: int = 28
    input_scale: float = 1.0
    crop_size: int | None = None
    channels_last: bool = False
    bf16: bool = False
    context: float = 1.3

    def __post_init__(self):
        if self.mode == "context":
            stages = tuple(self.stages) if not isinstance(self.stages, str) else (self.stages,)
            if len(stages) != 1 or stages[0] not in CONTEXT_OUTPUTS:
                raise ValueError(f"stages={self.stages!r}: context mode takes one of "
                                 f"{[(k,) for k in CONTEXT_OUTPUTS]}")
            object.__setattr__(self, "stages", stages)
            if self.crop_size is None:
                object.__setattr__(self, "crop_size", 128)
            if not (isinstance(self.context, (int, float)) and not isinstance(self.context, bool)
                    and math.isfinite(self.context) and 1.0 <= self.context <= 4.0):
                raise ValueError(f"context={self.context!r} must be a number in [1, 4]")
        else:
            object.__setattr__(self, "stages", _check_stage_keys(self.stages, "stages"))
        if len(set(self.stages)) != len(self.stages):
            raise ValueError(f"stages={self.stages!r} contains duplicates")
        if self.mode not in MODES:
            raise ValueError(f"mode={self.mode!r} must be one of {MODES}")
        if (isinstance(self.min_crop_side, bool) or not isinstance(self.min_crop_side, int)
                or self.min_crop_side < 1):
            raise ValueError(f"min_crop_side={self.min_crop_side!r} must be a positive int")
        scale = self.input_scale
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (
                math.isfinite(scale) and 0.1 <= scale <= 4.0):
            raise ValueError(f"input_scale={scale!r} must be a number in [0.1, 4]")
        object.__setattr__(self, "input_scale", float(scale))
        if self.crop_size is not None and (
                isinstance(self.crop_size, bool) or not isinstance(self.crop_size, int)
                or self.crop_size < 8):
            raise ValueError(f"crop_size={self.crop_size!r} must be None or an int >= 8")

    @property
    def feature_dim(self) -> int:
        if self.mode == "context":
            return CONTEXT_OUTPUTS[self.stages[0]]
        return int(sum(FEATURE_STAGE_INFO[k][0] for k in self.stages))


# ---------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------
# ROI mean pooling
# ---------------------------------------------------------------------------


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
    b = validate_boxes(boxes, w * stride, h * stride, tolerance=_BOUNDS_TOL, clip=True)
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


# ---------------------------------------------------------------------------
# Crops
# ---------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------
# Featurizer
# ---------------------------------------------------------------------------


def _l2_normalise(v: torch.Tensor) -> torch.Tensor:
    """Rows to unit L2 norm; an all-zero row becomes the uniform unit vector."""
    norm = v.norm(dim=1, keepdim=True)
    zero = norm <= 1e-12
    v = v / norm.clamp_min(1e-12)
    if bool(zero.any()):
        v = torch.where(zero, torch.full_like(v, 1.0 / math.sqrt(v.shape[1])), v)
    return v


class FeatureExtractor:
    """f(o) for object boxes of one frame, see the module docstring.

    Args:
        model: EfficientNet-Lite0 from
            :func:`~drake_objattn.perception.backbone.load_efficientnet_lite0`.
        config: :class:`FeaturizerConfig` (default: shared mode, stride 16).

    Does not change torch's global thread count; set it with
    ``load_efficientnet_lite0(num_threads=...)``.
    """

    def __init__(self, model: nn.Module, config: FeaturizerConfig | None = None):
        if not isinstance(model, nn.Module):
            raise TypeError(f"model must be a torch nn.Module, got {type(model).__name__}")
        config = FeaturizerConfig() if config is None else config
        if not isinstance(config, FeaturizerConfig):
            raise TypeError(f"config must be a FeaturizerConfig, got {type(config).__name__}")
        self.model = model
        self.config = config

    @property
    def feature_dim(self) -> int:
        return self.config.feature_dim

    # -- backbone ----------------------------------------------------------

    def _run(self, x: torch.Tensor, **kwargs) -> dict:
        cfg = self.config
        if cfg.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        if self.model.training:
            self.model.eval()
        with torch.inference_mode():
            if cfg.bf16:
                with torch.autocast("cpu", dtype=torch.bfloat16):
                    maps = feature_stages(self.model, x, **kwargs)
            else:
                maps = feature_stages(self.model, x, **kwargs)
        return {k: v.float() for k, v in maps.items()}

    def feature_maps(self, rgb: np.ndarray) -> dict:
        """Backbone maps of the whole frame for the configured stages
        (``{key: (1, C, h, w)}``), at ``config.input_scale``."""
        validate_rgb(rgb)
        img = rgb
        if self.config.input_scale != 1.0:
            img = _resize(rgb, self.config.input_scale)
        return self._run(preprocess_rgb(img), stages=self.config.stages)

    def _combine(self, pooled: dict) -> torch.Tensor:
        parts = [_l2_normalise(pooled[k]) for k in self.config.stages]
        v = parts[0] if len(parts) == 1 else _l2_normalise(torch.cat(parts, dim=1))
        return v

    # -- public ------------------------------------------------------------

    def features(self, rgb: np.ndarray, boxes, *, feature_maps: Mapping | None = None
                 ) -> np.ndarray:
        """(N, D) float32 unit rows f(o_i) for the (N, 4) pixel xyxy ``boxes``.

        Args:
            rgb: ``(H, W, 3)`` uint8 RGB frame.
            boxes: ``(N, 4)`` pixel xyxy inside ``[0, W] x [0, H]``; N may be 0.
            feature_maps: shared mode only: maps of this frame already
                computed by :func:`~drake_objattn.perception.backbone.feature_stages`
                (e.g. by the region proposer), ``{key: (1, C, h, w)}`` with
                ``h, w = ceil(H/s), ceil(W/s)``.  Missing deeper stages are
                computed by resuming the network from the deepest given int
                stride (so the frame never runs twice).

        Raises:
            TypeError / ValueError with the problem named: rgb not uint8,
            wrong shape or channel count, empty; boxes with the wrong shape,
            non-finite, degenerate or out of the image (index and box quoted);
            feature maps of the wrong shape.
        """
        height, width = validate_rgb(rgb)
        b = validate_boxes(boxes, width, height, tolerance=_BOUNDS_TOL, clip=True)
        cfg = self.config
        if feature_maps is not None and cfg.mode != "shared":
            raise ValueError("feature_maps can only be passed in shared mode "
                             f"(config.mode={cfg.mode!r})")
        if len(b) == 0:
            return np.zeros((0, self.feature_dim), np.float32)
        if cfg.mode == "shared":
            pooled = self._shared(rgb, b, feature_maps)
        elif cfg.mode == "context":
            pooled = self._context(rgb, b)
        else:
            pooled = self._crop(rgb, b)
        return np.ascontiguousarray(self._combine(pooled).numpy(), dtype=np.float32)

    def featurize(self, rgb: np.ndarray, hypotheses, *, feature_maps: Mapping | None = None):
        """:class:`~drake_objattn.perception.hypotheses.ObjectHypotheses` with f(o) attached."""
        feats = self.features(rgb, hypotheses.boxes, feature_maps=feature_maps)
        return hypotheses.with_features(feats)

    # -- modes -------------------------------------------------------------

    def _shared(self, rgb: np.ndarray, b: np.ndarray, feature_maps: Mapping | None) -> dict:
        cfg = self.config
        height, width = rgb.shape[:2]
        if feature_maps is None:
            maps = self.feature_maps(rgb)
            scale = cfg.input_scale
        else:
            if cfg.input_scale != 1.0:
                raise ValueError("feature_maps cannot be combined with input_scale="
                                 f"{cfg.input_scale} (their scale is unknown)")
            maps = self._complete_maps(feature_maps, height, width)
            scale = 1.0
        pooled = {}
        sb = b * scale
        for k in cfg.stages:
            fmap = maps[k]
            stride = FEATURE_STAGE_INFO[k][1]
            # Boxes in the scaled image (rounded size: clip to the map's extent).
            hm, wm = fmap.shape[-2:]
            kb = sb if scale == 1.0 else np.minimum(sb, [wm * stride, hm * stride] * 2)
            pooled[k] = roi_mean_pool(fmap[0], kb, stride)
        return pooled

    def _complete_maps(self, feature_maps: Mapping, height: int, width: int) -> dict:
        if not isinstance(feature_maps, Mapping):
            raise TypeError(f"feature_maps must be a dict {{stage: tensor}}, got "
                            f"{type(feature_maps).__name__}")
        maps = {}
        for k, v in feature_maps.items():
            if k not in FEATURE_STAGE_INFO:
                continue  # ignore foreign entries
            t = torch.from_numpy(v) if isinstance(v, np.ndarray) else v
            if not isinstance(t, torch.Tensor):
                raise TypeError(f"feature_maps[{k!r}] must be a tensor, got {type(v).__name__}")
            if t.ndim == 3:
                t = t[None]
            c, s = FEATURE_STAGE_INFO[k]
            want = (1, c, -(-height // s), -(-width // s))
            if tuple(t.shape) != want:
                raise ValueError(
                    f"feature_maps[{k!r}] has shape {tuple(t.shape)}, expected {want} for a "
                    f"{width}x{height} frame (channels {c}, stride {s})")
            maps[k] = t
        missing = [k for k in self.config.stages if k not in maps]
        if missing:
            given = [k for k in maps if isinstance(k, int)]
            start = max(given, key=_STAGE_ORDER.index) if given else None
            if start is None or _STAGE_ORDER.index(start) > min(
                    _STAGE_ORDER.index(k) for k in missing):
                raise ValueError(
                    f"feature_maps has stages {list(maps)} but stages {missing} are needed "
                    "and cannot be computed from them (need a shallower int stride map)")
            more = self._run(maps[start].float(), stages=missing, from_stage=start)
            maps.update(more)
        return maps

    def _crop(self, rgb: np.ndarray, b: np.ndarray) -> dict:
        cfg = self.config
        height, width = rgb.shape[:2]
        pooled: dict = {k: [] for k in cfg.stages}
        for box in b:
            x1, y1, x2, y2 = grow_box(box, cfg.min_crop_side, width, height)
            crop = rgb[y1:y2, x1:x2]
            if cfg.crop_size is not None:
                crop = _resize_to(crop, cfg.crop_size)
            maps = self._run(preprocess_rgb(crop), stages=cfg.stages)
            for k in cfg.stages:
                pooled[k].append(maps[k].mean(dim=(2, 3)))
        return {k: torch.cat(v, dim=0) for k, v in pooled.items()}


    def _context(self, rgb: np.ndarray, b: np.ndarray) -> dict:
        cfg = self.config
        x = preprocess_rgb(context_crops(rgb, b, cfg.crop_size, cfg.context))
        if cfg.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        if self.model.training:
            self.model.eval()
        with torch.inference_mode():
            autocast = (torch.autocast("cpu", dtype=torch.bfloat16) if cfg.bf16
                        else contextlib.nullcontext())
            with autocast:
                pooled = self.model.extract_features(x).float().mean(dim=(2, 3))
                if cfg.stages[0] == "logits":
                    pooled = self.model._fc(pooled)
        key = cfg.stages[0]
        return {key: pooled.float()}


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


def _resize_to(rgb: np.ndarray, size: int) -> np.ndarray:
    import cv2

    h, w = rgb.shape[:2]
    interp = cv2.INTER_AREA if (h >= size and w >= size) else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(rgb), (size, size), interpolation=interp)


def _resize(rgb: np.ndarray, scale: float) -> np.ndarray:
    import cv2

    h, w = rgb.shape[:2]
    size = (max(1, int(round(w * scale))), max(1, int(round(h * scale))))
    interp = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(rgb), size, interpolation=interp)
