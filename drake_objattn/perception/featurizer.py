"""Semantic vectors f(o) of object proposals (torch only, no Drake imports).

Devin et al. 2018 take ImageNet-pretrained conv features (AlexNet conv5),
spatially mean-pool them over each proposal box and L2-normalise.  We use
EfficientNet-Lite0 (:mod:`drake_objattn.perception.backbone`) and offer two ways
to get the pooled vector:

* ``mode="shared"`` -- one backbone pass over the whole frame (or reuse of the
  region proposer's pass via ``feature_maps=``), then an exact area-weighted
  mean over the feature cells each box covers
  (:func:`~drake_objattn.perception.box_pooling.roi_mean_pool`).
* ``mode="crop"`` -- each box is grown to at least ``min_crop_side`` px
  (clipped to the image), cropped, run through the conv stack at its own
  size, and the chosen stage's output is averaged over the whole crop.

With several stages, each stage's pooled vector is L2-normalised, the
vectors are concatenated and the result L2-normalised again. The settings:
perception/featurizer_config.py; the box pooling and crops:
perception/box_pooling.py.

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
import math
from collections.abc import Mapping

import numpy as np
import torch
from torch import nn

from drake_objattn.perception.backbone import preprocess_rgb
from drake_objattn.perception.backbone_stages import (
    FEATURE_STAGE_INFO,
    feature_stages,
)
from drake_objattn.perception.box_pooling import (
    BOUNDS_TOL,
    context_crops,
    grow_box,
    resize,
    resize_to,
    roi_mean_pool,
    validate_rgb,
)
from drake_objattn.perception.boxes import validate_boxes
from drake_objattn.perception.featurizer_config import FeaturizerConfig

__all__ = ["FeatureExtractor"]

_STAGE_ORDER = list(FEATURE_STAGE_INFO)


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
            img = resize(rgb, self.config.input_scale)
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
                computed by :func:`~drake_objattn.perception.backbone_stages.feature_stages`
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
        b = validate_boxes(boxes, width, height, tolerance=BOUNDS_TOL, clip=True)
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
                crop = resize_to(crop, cfg.crop_size)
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
