"""Learned, task-independent region proposals: the paper's *meta-attention*.

Devin et al. (2018) attend to objects in two stages: a task-independent
*meta-attention* proposes object hypotheses o_i in every frame, and a
task-specific attention then picks the relevant ones.  This module is the
meta-attention: a Faster R-CNN style region proposal network (RPN) on the
FROZEN EfficientNet-Lite0 stride-16 feature map (112 channels; a 240x320
image gives a 15x20 map).

* :class:`ProposalConfig` -- anchors, post-processing and training settings.
* :class:`ProposalHead` -- 3x3 conv + ReLU, 1x1 objectness (A per cell) and
  1x1 box deltas (4A per cell).
* :class:`RegionProposalNet` -- config + head; :meth:`RegionProposalNet.propose`
  turns one feature map into scored boxes.
* :func:`train_proposal_head` -- train the head on precomputed features
  (anchor labelling by IoU, balanced sampling, BCE + smooth-L1, Adam),
  deterministic for a given seed and resumable from a checkpoint.
* :func:`save_proposal_net` / :func:`load_proposal_net` -- a validated,
  atomically written ``torch.save`` file.
* :func:`stride16_features` -- run the backbone only up to the stride-16
  stage (cheaper than :func:`~drake_objattn.perception.backbone.feature_stages`).
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Union

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm.auto import tqdm

from drake_objattn.atomic_io import atomic_write
from drake_objattn.perception.boxes import (
    box_iou,
    clip_boxes,
    decode_deltas,
    encode_deltas,
    make_anchors,
    nms,
    validate_boxes,
)
from drake_objattn.torch_io import save_payload, torch_load

__all__ = [
    "FORMAT",
    "CHECKPOINT_FORMAT",
    "ProposalConfig",
    "ProposalHead",
    "RegionProposalNet",
    "stride16_features",
    "label_anchors",
    "train_proposal_head",
    "load_training_checkpoint",
    "save_proposal_net",
    "load_proposal_net",
]

#: Format tag of files written by :func:`save_proposal_net`.
FORMAT = "drake_objattn.proposals/1"
#: Format tag of the per-epoch training checkpoints of :func:`train_proposal_head`.
CHECKPOINT_FORMAT = "drake_objattn.proposals.checkpoint/1"

PathLike = Union[str, "os.PathLike[str]"]

# Smooth-L1 transition point for the box regression (torchvision's RPN value).
_SMOOTH_L1_BETA = 1.0 / 9.0


# --------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class ProposalConfig:
    """Settings of the meta-attention RPN (pixels refer to the input image).

    Anchors: ``anchor_sizes`` (sqrt of the area, px) x ``ratios``
    (height / width) at every cell of the stride-``stride`` map.
    Inference: keep the ``pre_nms_top`` best boxes whose clipped sides lie in
    ``[min_size, max_size]``, NMS at ``nms_iou``, return at most ``top_n``.
    Training: an anchor is positive if its best IoU with a ground-truth box is
    ``>= positive_iou`` (or it is some GT's best anchor), negative if
    ``< negative_iou``, ignored otherwise; each image contributes
    ``batch_per_image`` sampled anchors, at most ``positive_fraction`` of
    them positive.
    """

    stride: int = 16
    in_channels: int = 112
    hidden: int = 128
    anchor_sizes: tuple[float, ...] = (16.0, 24.0, 32.0, 48.0, 64.0, 96.0, 128.0, 160.0)
    ratios: tuple[float, ...] = (0.5, 1.0, 2.0)
    pre_nms_top: int = 300
    nms_iou: float = 0.6
    top_n: int = 30
    min_size: float = 10.0
    max_size: float = 180.0
    # Objectness below this is no object: an empty table gives N = 0.
    min_score: float = 0.0
    positive_iou: float = 0.6
    negative_iou: float = 0.3
    # Part negatives: an anchor lying at least this fraction inside a GT box
    # while its IoU with it stays below positive_iou is a negative, not
    # ignored: a box on part of an object (the top half of a tall mug) is
    # trained down. 0 = off (the shipped proposer).
    part_negative_inside: float = 0.0
    batch_per_image: int = 128
    positive_fraction: float = 0.5

    def __post_init__(self):
        object.__setattr__(self, "anchor_sizes", tuple(float(s) for s in self.anchor_sizes))
        object.__setattr__(self, "ratios", tuple(float(r) for r in self.ratios))
        for name in ("stride", "in_channels", "hidden", "pre_nms_top", "top_n", "batch_per_image"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"ProposalConfig.{name} must be a positive int, got {value!r}")
        if not self.anchor_sizes or any(not s > 0 for s in self.anchor_sizes):
            raise ValueError(
                f"ProposalConfig.anchor_sizes must be non-empty and positive, got {self.anchor_sizes!r}"
            )
        if not self.ratios or any(not r > 0 for r in self.ratios):
            raise ValueError(f"ProposalConfig.ratios must be non-empty and positive, got {self.ratios!r}")
        if not 0.0 <= self.nms_iou <= 1.0:
            raise ValueError(f"ProposalConfig.nms_iou must be in [0, 1], got {self.nms_iou!r}")
        if not 0.0 <= self.min_size <= self.max_size:
            raise ValueError(
                "ProposalConfig needs 0 <= min_size <= max_size, got "
                f"min_size={self.min_size!r}, max_size={self.max_size!r}"
            )
        if not 0.0 <= self.negative_iou <= self.positive_iou <= 1.0:
            raise ValueError(
                "ProposalConfig needs 0 <= negative_iou <= positive_iou <= 1, got "
                f"negative_iou={self.negative_iou!r}, positive_iou={self.positive_iou!r}"
            )
        if not 0.0 <= self.part_negative_inside <= 1.0:
            raise ValueError("ProposalConfig.part_negative_inside must be in [0, 1], got "
                             f"{self.part_negative_inside!r}")
        if not 0.0 < self.positive_fraction <= 1.0:
            raise ValueError(
                f"ProposalConfig.positive_fraction must be in (0, 1], got {self.positive_fraction!r}"
            )

    @property
    def num_anchors(self) -> int:
        """Anchors per feature cell, ``A = len(anchor_sizes) * len(ratios)``."""
        return len(self.anchor_sizes) * len(self.ratios)

    def to_dict(self) -> dict[str, Any]:
        """Plain ``dict`` of ints/floats/lists (safe for ``torch.load(weights_only=True)``)."""
        out = dataclasses.asdict(self)
        out["anchor_sizes"] = list(self.anchor_sizes)
        out["ratios"] = list(self.ratios)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ProposalConfig:
        """Inverse of :meth:`to_dict`; unknown keys, or missing keys that have no
        default in this version (files older than a new field keep working),
        raise ``ValueError``."""
        fields = dataclasses.fields(cls)
        names = {f.name for f in fields}
        optional = {f.name for f in fields if f.name in ("min_score", "part_negative_inside")}
        unknown = sorted(set(data) - names)
        missing = sorted(names - set(data) - optional)
        if unknown or missing:
            raise ValueError(
                f"ProposalConfig dict has unknown keys {unknown!r} and missing keys {missing!r}"
            )
        return cls(**dict(data))


def _feature_hw_for(image_size: tuple[int, int], stride: int) -> tuple[int, int]:
    width, height = image_size
    return math.ceil(height / stride), math.ceil(width / stride)


def _check_image_size(image_size: Any) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in image_size)
    except (TypeError, ValueError):
        raise ValueError(f"image_size must be (width, height), got {image_size!r}") from None
    if width <= 0 or height <= 0:
        raise ValueError(f"image_size must be positive (width, height), got {image_size!r}")
    return width, height


def _check_features(features: Any, config: ProposalConfig, image_size: tuple[int, int],
                    *, name: str) -> None:
    if not isinstance(features, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(features).__name__}")
    if features.ndim != 4 or features.shape[1] != config.in_channels:
        raise ValueError(
            f"{name} must have shape (N, {config.in_channels}, h, w), got {tuple(features.shape)}"
        )
    if not features.is_floating_point():
        raise ValueError(f"{name} must be a float tensor, got dtype {features.dtype}")
    want = _feature_hw_for(image_size, config.stride)
    got = tuple(features.shape[2:])
    if got != want:
        raise ValueError(
            f"{name} map is {got[0]}x{got[1]} but a {image_size[0]}x{image_size[1]} (width x height) "
            f"image at stride {config.stride} gives ceil(H/s) x ceil(W/s) = {want[0]}x{want[1]}"
        )


# --------------------------------------------------------------------------
# Network
# --------------------------------------------------------------------------

class ProposalHead(nn.Module):
    """RPN head: shared 3x3 conv + ReLU, then per-cell objectness logits
    ``(N, A, h, w)`` and box deltas ``(N, 4A, h, w)`` (channel ``4a + k`` is
    coordinate ``k`` of ``(dx, dy, dw, dh)`` for anchor ``a``)."""

    def __init__(self, in_channels: int, hidden: int, num_anchors: int, *,
                 generator: torch.Generator | None = None):
        super().__init__()
        self.conv = nn.Conv2d(in_channels, hidden, kernel_size=3, padding=1)
        self.objectness = nn.Conv2d(hidden, num_anchors, kernel_size=1)
        self.deltas = nn.Conv2d(hidden, 4 * num_anchors, kernel_size=1)
        self.reset_parameters(generator=generator)

    def reset_parameters(self, *, generator: torch.Generator | None = None) -> None:
        """Faster R-CNN init: weights ~ N(0, 0.01^2), biases 0 (drawn from ``generator``)."""
        for layer in (self.conv, self.objectness, self.deltas):
            nn.init.normal_(layer.weight, mean=0.0, std=0.01, generator=generator)
            nn.init.zeros_(layer.bias)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = F.relu(self.conv(x))
        return self.objectness(h), self.deltas(h)

    def predict_one(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Inference fast path for one map ``(1, C, h, w)``: flattened logits
        ``(h*w*A,)`` and deltas ``(h*w*A, 4)`` (same values as
        :func:`_flatten_outputs` of :meth:`forward`).  The two 1x1 convs run as
        one matrix product, which saves two small conv calls on CPU."""
        hid = F.relu(self.conv(x))[0].flatten(1)  # (hidden, h*w)
        a = self.objectness.out_channels
        weight = torch.cat([self.objectness.weight, self.deltas.weight]).flatten(1)
        bias = torch.cat([self.objectness.bias, self.deltas.bias])
        out = torch.addmm(bias[:, None], weight, hid)  # (5A, h*w)
        logits = out[:a].t().reshape(-1)
        deltas = out[a:].view(a, 4, -1).permute(2, 0, 1).reshape(-1, 4)
        return logits, deltas


def _flatten_outputs(logits: torch.Tensor, deltas: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(N, A, h, w)``, ``(N, 4A, h, w)`` -> ``(N, h*w*A)``, ``(N, h*w*A, 4)`` in
    :func:`~drake_objattn.perception.boxes.make_anchors` order."""
    n, a, h, w = logits.shape
    flat_logits = logits.permute(0, 2, 3, 1).reshape(n, h * w * a)
    flat_deltas = deltas.view(n, a, 4, h, w).permute(0, 3, 4, 1, 2).reshape(n, h * w * a, 4)
    return flat_logits, flat_deltas


class RegionProposalNet(nn.Module):
    """The meta-attention: task-independent object proposals from stride-16 features."""

    def __init__(self, config: ProposalConfig | None = None, *,
                 generator: torch.Generator | None = None):
        super().__init__()
        self.config = config if config is not None else ProposalConfig()
        if not isinstance(self.config, ProposalConfig):
            raise TypeError(f"config must be a ProposalConfig, got {type(self.config).__name__}")
        c = self.config
        self.head = ProposalHead(c.in_channels, c.hidden, c.num_anchors, generator=generator)
        #: Free-form metadata (``extra`` of :func:`save_proposal_net`).
        self.extra: dict[str, Any] = {}
        self._anchor_cache: dict[tuple[int, int], torch.Tensor] = {}
        self.eval()

    def anchors(self, feature_hw: tuple[int, int]) -> torch.Tensor:
        """Cached ``(h*w*A, 4)`` anchors for a ``feature_hw`` map."""
        key = (int(feature_hw[0]), int(feature_hw[1]))
        if key not in self._anchor_cache:
            c = self.config
            self._anchor_cache[key] = make_anchors(key, c.stride, c.anchor_sizes, c.ratios)
        return self._anchor_cache[key]

    def forward(self, features_16: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Flattened objectness logits ``(N, K)`` and deltas ``(N, K, 4)``, ``K = h*w*A``."""
        return _flatten_outputs(*self.head(features_16))

    @torch.inference_mode()
    def propose(self, features_16: torch.Tensor, image_size: tuple[int, int]
                ) -> tuple[np.ndarray, np.ndarray]:
        """Object hypotheses for one frame.

        Args:
            features_16: ``(1, C, h, w)`` stride-16 backbone features.
            image_size: ``(width, height)`` of the input image in pixels.

        Returns:
            ``(boxes, scores)``: ``float32`` arrays ``(N, 4)`` pixel xyxy
            (clipped to the image, sides within ``[min_size, max_size]``) and
            ``(N,)`` sigmoid objectness sorted decreasingly, ``N <= top_n``.
            ``N = 0`` gives shapes ``(0, 4)`` and ``(0,)``.
        """
        c = self.config
        width, height = _check_image_size(image_size)
        _check_features(features_16, c, (width, height), name="features_16")
        if features_16.shape[0] != 1:
            raise ValueError(f"propose takes one frame (1, C, h, w), got {tuple(features_16.shape)}")
        logits, deltas = self.head.predict_one(features_16.to(torch.float32))
        scores = torch.sigmoid(logits)
        boxes = clip_boxes(decode_deltas(self.anchors(features_16.shape[2:]), deltas),
                           width, height)
        bw = boxes[:, 2] - boxes[:, 0]
        bh = boxes[:, 3] - boxes[:, 1]
        ok = (bw >= c.min_size) & (bh >= c.min_size) & (bw <= c.max_size) & (bh <= c.max_size)
        ok &= scores >= c.min_score
        # Filtered boxes get score -1 (below any sigmoid) instead of a boolean
        # gather over all h*w*A anchors; they are dropped after the top-k.
        scores = torch.where(ok, scores, torch.full_like(scores, -1.0))
        top = torch.topk(scores, min(c.pre_nms_top, scores.numel()), sorted=True).indices
        n_valid = min(int(ok.sum()), top.numel())
        top = top[:n_valid]
        boxes, scores = boxes[top], scores[top]
        keep = nms(boxes, scores, c.nms_iou, max_output=c.top_n)
        return (boxes[keep].numpy().astype(np.float32, copy=False).reshape(-1, 4),
                scores[keep].numpy().astype(np.float32, copy=False).reshape(-1))


# --------------------------------------------------------------------------
# Backbone early exit
# --------------------------------------------------------------------------

def _block_stride(block: nn.Module) -> int:
    s = block._block_args.stride
    return int(s if isinstance(s, int) else s[0])


def stride16_features(model: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """EfficientNet-Lite0 stride-16 map (112 ch), skipping everything after it.

    Runs the stem and the MBConv blocks up to the last block at stride 16 --
    the same tensor as ``feature_stages(model, x)[16]`` without the
    stride-32 blocks and the 1280-ch head (about 10-15% of the forward time at
    240x320; the high-resolution early blocks dominate).  Drop-connect rates follow ``model.extract_features`` (a no-op in
    eval mode, which is how the frozen backbone is used).  Gradients are not
    disabled here; wrap in ``torch.inference_mode()``.
    """
    if not isinstance(x, torch.Tensor) or x.ndim != 4 or x.shape[1] != 3:
        raise ValueError(
            "stride16_features expects an (N, 3, H, W) tensor, got "
            f"{tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__}"
        )
    if not x.is_floating_point():
        raise TypeError(f"stride16_features expects a float tensor, got dtype {x.dtype}")
    h = model._swish(model._bn0(model._conv_stem(x)))
    stride = 2
    blocks = model._blocks
    n_blocks = len(blocks)
    drop_rate = model._global_params.drop_connect_rate
    for idx, block in enumerate(blocks):
        stride *= _block_stride(block)
        rate = drop_rate * float(idx) / n_blocks if drop_rate else drop_rate
        h = block(h, drop_connect_rate=rate)
        next_stride = _block_stride(blocks[idx + 1]) if idx + 1 < n_blocks else 2
        if stride == 16 and next_stride > 1:
            return h
    raise ValueError("model has no stride-16 stage (not an EfficientNet?)")


# --------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------

def label_anchors(anchors: torch.Tensor, gt: torch.Tensor, config: ProposalConfig
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """Anchor labels ``(K,)`` int8 (1 positive, 0 negative, -1 ignored) and the
    index ``(K,)`` of each anchor's best-matching GT box (0 if there is none).

    Positive: best IoU ``>= positive_iou``, or the anchor is (one of) the
    highest-IoU anchors of some GT box.  Negative: best IoU ``< negative_iou``,
    or (with ``part_negative_inside`` > 0) a part of a GT box: at least that
    fraction of the anchor inside it.
    """
    k = anchors.shape[0]
    if gt.shape[0] == 0:
        return torch.zeros(k, dtype=torch.int8), torch.zeros(k, dtype=torch.int64)
    iou = box_iou(anchors, gt)  # (K, G)
    best_iou, best_gt = iou.max(dim=1)
    labels = torch.full((k,), -1, dtype=torch.int8)
    labels[best_iou < config.negative_iou] = 0
    if config.part_negative_inside > 0:
        lt = torch.maximum(anchors[:, None, :2], gt[None, :, :2])
        rb = torch.minimum(anchors[:, None, 2:], gt[None, :, 2:])
        inter = (rb - lt).clamp(min=0).prod(dim=2)
        area = (anchors[:, 2:] - anchors[:, :2]).prod(dim=1).clamp(min=1e-9)
        labels[(inter / area[:, None] >= config.part_negative_inside).any(dim=1)] = 0
    labels[best_iou >= config.positive_iou] = 1
    gt_best = iou.max(dim=0).values  # (G,)
    is_best = (iou == gt_best[None, :]) & (gt_best[None, :] > 0)
    anchor_idx, gt_idx = torch.nonzero(is_best, as_tuple=True)
    labels[anchor_idx] = 1
    best_gt[anchor_idx] = gt_idx  # a GT's best anchor regresses to that GT
    return labels, best_gt


@dataclasses.dataclass
class _ImageTargets:
    positives: torch.Tensor       # (P,) anchor indices
    positive_deltas: torch.Tensor  # (P, 4) regression targets
    negatives: torch.Tensor       # (Q,) anchor indices


def _prepare_targets(anchors: torch.Tensor, gt_boxes: Sequence[Any], image_size: tuple[int, int],
                     config: ProposalConfig) -> list[_ImageTargets]:
    width, height = image_size
    out = []
    for i, boxes in enumerate(gt_boxes):
        arr = np.asarray(boxes, dtype=np.float64)
        if arr.size == 0:
            arr = arr.reshape(0, 4)
        validate_boxes(arr, width, height, name=f"gt_boxes[{i}]")
        gt = clip_boxes(torch.as_tensor(arr, dtype=torch.float32), width, height)
        labels, match = label_anchors(anchors, gt, config)
        pos = torch.nonzero(labels == 1).flatten()
        neg = torch.nonzero(labels == 0).flatten()
        deltas = (encode_deltas(anchors[pos], gt[match[pos]]) if len(pos)
                  else torch.zeros(0, 4))
        out.append(_ImageTargets(pos, deltas, neg))
    return out


def _sample(targets: _ImageTargets, config: ProposalConfig, generator: torch.Generator
            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Balanced anchor sample of one image: (positive idx, their deltas, negative idx)."""
    max_pos = int(config.batch_per_image * config.positive_fraction)
    n_pos = min(len(targets.positives), max_pos)
    perm = torch.randperm(len(targets.positives), generator=generator)[:n_pos]
    n_neg = min(len(targets.negatives), config.batch_per_image - n_pos)
    neg = targets.negatives[torch.randperm(len(targets.negatives), generator=generator)[:n_neg]]
    return targets.positives[perm], targets.positive_deltas[perm], neg


def _batch_loss(net: RegionProposalNet, features: torch.Tensor, targets: Sequence[_ImageTargets],
                config: ProposalConfig, generator: torch.Generator
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """(classification, regression) losses of one mini-batch (torchvision RPN style:
    BCE mean over sampled anchors; smooth-L1 sum over positives / sampled anchors)."""
    logits, deltas = net(features)
    k = logits.shape[1]
    cls_idx, cls_lbl, reg_idx, reg_tgt = [], [], [], []
    for b, t in enumerate(targets):
        pos, pos_deltas, neg = _sample(t, config, generator)
        cls_idx += [pos + b * k, neg + b * k]
        cls_lbl += [torch.ones(len(pos)), torch.zeros(len(neg))]
        reg_idx.append(pos + b * k)
        reg_tgt.append(pos_deltas)
    cls_idx_t = torch.cat(cls_idx)
    n_sampled = max(int(cls_idx_t.numel()), 1)
    cls = F.binary_cross_entropy_with_logits(logits.reshape(-1)[cls_idx_t], torch.cat(cls_lbl),
                                             reduction="sum") / n_sampled
    reg_idx_t = torch.cat(reg_idx)
    if reg_idx_t.numel():
        pred = deltas.reshape(-1, 4)[reg_idx_t]
        reg = F.smooth_l1_loss(pred, torch.cat(reg_tgt), beta=_SMOOTH_L1_BETA,
                               reduction="sum") / n_sampled
    else:
        reg = deltas.sum() * 0.0
    return cls, reg


def _data_fingerprint(features: torch.Tensor, gt_boxes: Sequence[Any]) -> dict[str, Any]:
    """Cheap summary used to refuse resuming a checkpoint on different data."""
    return {
        "num_images": int(features.shape[0]),
        "feature_shape": list(features.shape[1:]),
        "num_gt_boxes": int(sum(np.asarray(b).reshape(-1, 4).shape[0] if np.size(b) else 0
                                for b in gt_boxes)),
    }


def _write_checkpoint(path: PathLike, state: dict[str, Any]) -> None:
    buf = io.BytesIO()
    torch.save(state, buf)
    atomic_write(path, buf.getvalue())


def load_training_checkpoint(path: PathLike) -> dict[str, Any]:
    """Read a per-epoch checkpoint of :func:`train_proposal_head` (validated).

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: unreadable / truncated file or wrong format tag / keys.
    """
    obj = torch_load(path, what="proposal training checkpoint")
    if not isinstance(obj, dict) or obj.get("format") != CHECKPOINT_FORMAT:
        tag = obj.get("format") if isinstance(obj, dict) else type(obj).__name__
        raise ValueError(
            f"{os.fspath(path)!r} is not a proposal training checkpoint: format {tag!r}, "
            f"expected {CHECKPOINT_FORMAT!r}"
        )
    need = {"config", "head", "optimizer", "epoch", "history", "generator_state", "seed", "data"}
    missing = sorted(need - set(obj))
    if missing:
        raise ValueError(f"proposal training checkpoint {os.fspath(path)!r} lacks keys {missing!r}")
    return obj


def train_proposal_head(
    features: torch.Tensor,
    gt_boxes: Sequence[Any],
    image_size: tuple[int, int],
    config: ProposalConfig | None = None,
    *,
    seed: int,
    epochs: int,
    lr: float = 1e-3,
    batch_size: int = 16,
    progress: bool = True,
    checkpoint_path: PathLike | None = None,
    resume_state: Mapping[str, Any] | PathLike | None = None,
) -> tuple[RegionProposalNet, list[dict[str, float]]]:
    """Train the meta-attention RPN head on precomputed (frozen-backbone) features.

    Args:
        features: ``(M, C, h, w)`` stride-16 maps of M training images.
        gt_boxes: M arrays ``(k_i, 4)`` of object boxes in pixels (xyxy;
            ``k_i = 0`` makes an all-background image).
        image_size: ``(width, height)`` shared by all images.
        config: anchors / sampling settings (default :class:`ProposalConfig`).
        seed: seeds the one ``torch.Generator`` used for weight init,
            shuffling and anchor sampling: same seed + same data => the same
            weights.
        epochs: total number of epochs (a resumed run continues up to it).
        lr, batch_size: Adam learning rate and images per step.
        progress: show a tqdm bar (stderr).
        checkpoint_path: if given, after every epoch the head, optimizer,
            generator state, epoch and history are written there atomically.
        resume_state: a checkpoint (path or :func:`load_training_checkpoint`
            dict) to continue from; resuming gives bit-identical weights to an
            uninterrupted run with the same arguments.

    Returns:
        ``(net, history)``: the trained :class:`RegionProposalNet` (eval
        mode) and one ``{"epoch", "loss", "cls", "reg"}`` dict per epoch
        (mean over the epoch's steps; includes resumed epochs).
    """
    config = config if config is not None else ProposalConfig()
    image_size = _check_image_size(image_size)
    _check_features(features, config, image_size, name="features")
    m = features.shape[0]
    if len(gt_boxes) != m:
        raise ValueError(f"gt_boxes has {len(gt_boxes)} entries for {m} feature maps")
    if m == 0:
        raise ValueError("train_proposal_head needs at least one feature map")
    for name, value in (("epochs", epochs), ("batch_size", batch_size)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (0 if name == "epochs" else 1):
            raise ValueError(f"{name} must be a {'non-negative' if name == 'epochs' else 'positive'} int, got {value!r}")
    if not lr > 0:
        raise ValueError(f"lr must be positive, got {lr!r}")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an int, got {seed!r}")

    features = features.detach().to(torch.float32)
    generator = torch.Generator().manual_seed(seed)
    net = RegionProposalNet(config, generator=generator)
    targets = _prepare_targets(net.anchors(features.shape[2:]), gt_boxes, image_size, config)
    optimizer = torch.optim.Adam(net.head.parameters(), lr=lr)
    history: list[dict[str, float]] = []
    start_epoch = 0
    fingerprint = _data_fingerprint(features, gt_boxes)

    if resume_state is not None:
        state = (load_training_checkpoint(resume_state)
                 if isinstance(resume_state, (str, os.PathLike)) else resume_state)
        if state.get("config") != config.to_dict():
            raise ValueError(f"resume_state config {state.get('config')!r} differs from {config.to_dict()!r}")
        if state.get("seed") != seed or state.get("data") != fingerprint:
            raise ValueError(
                f"resume_state was made with seed {state.get('seed')!r} on data {state.get('data')!r}, "
                f"not seed {seed!r} on {fingerprint!r}"
            )
        net.head.load_state_dict(state["head"])
        optimizer.load_state_dict(state["optimizer"])
        generator.set_state(state["generator_state"])
        history = [dict(h) for h in state["history"]]
        start_epoch = int(state["epoch"])

    steps_per_epoch = math.ceil(m / batch_size)
    bar = tqdm(total=max(epochs - start_epoch, 0) * steps_per_epoch, disable=not progress,
               desc="meta-attention RPN", unit="step", leave=False)
    net.train()
    try:
        for epoch in range(start_epoch, epochs):
            order = torch.randperm(m, generator=generator)
            sums = {"loss": 0.0, "cls": 0.0, "reg": 0.0}
            for step in range(steps_per_epoch):
                idx = order[step * batch_size:(step + 1) * batch_size]
                cls, reg = _batch_loss(net, features[idx], [targets[i] for i in idx.tolist()],
                                       config, generator)
                loss = cls + reg
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                sums["loss"] += float(loss.detach())
                sums["cls"] += float(cls.detach())
                sums["reg"] += float(reg.detach())
                bar.update(1)
                bar.set_postfix(epoch=epoch + 1, loss=f"{float(loss.detach()):.4f}")
            record = {"epoch": epoch + 1, **{k: v / steps_per_epoch for k, v in sums.items()}}
            history.append(record)
            if checkpoint_path is not None:
                _write_checkpoint(checkpoint_path, {
                    "format": CHECKPOINT_FORMAT,
                    "config": config.to_dict(),
                    "head": net.head.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "epoch": epoch + 1,
                    "history": history,
                    "generator_state": generator.get_state(),
                    "seed": seed,
                    "data": fingerprint,
                })
    finally:
        bar.close()
        net.eval()
    return net, history


# --------------------------------------------------------------------------
# Persistence
# --------------------------------------------------------------------------

def save_proposal_net(net: RegionProposalNet, path: PathLike, *, extra: dict[str, Any]) -> Path:
    """Write ``{"format", "config", "state_dict", "extra"}`` atomically with ``torch.save``.

    ``extra`` (e.g. training data description, history) must hold only plain
    values (see :func:`~drake_objattn.torch_io.check_plain`) so the file loads with
    ``weights_only=True``.  Returns the path written.
    """
    if not isinstance(net, RegionProposalNet):
        raise TypeError(f"net must be a RegionProposalNet, got {type(net).__name__}")
    if not isinstance(extra, dict):
        raise TypeError(f"extra must be a dict, got {type(extra).__name__}")
    return save_payload({
        "format": FORMAT,
        "config": net.config.to_dict(),
        "state_dict": {k: v.detach().clone() for k, v in net.head.state_dict().items()},
        "extra": extra,
    }, path)


def load_proposal_net(path: PathLike) -> RegionProposalNet:
    """Read a :func:`save_proposal_net` file; the net is in eval mode and
    ``net.extra`` holds the saved ``extra`` dict.

    Raises:
        FileNotFoundError: no file at ``path`` (message names it).
        ValueError: corrupt / truncated file, wrong format tag, bad config,
            or state-dict keys / shapes that do not fit the config (message
            names the path and the problem).
    """
    path_s = os.fspath(path)
    obj = torch_load(path_s, what="proposal net")
    if not isinstance(obj, dict):
        raise ValueError(f"proposal net file {path_s!r} holds a {type(obj).__name__}, not a dict")
    if obj.get("format") != FORMAT:
        raise ValueError(
            f"proposal net file {path_s!r} has format {obj.get('format')!r}, expected {FORMAT!r}"
        )
    keys = {"format", "config", "state_dict", "extra"}
    if set(obj) != keys:
        raise ValueError(
            f"proposal net file {path_s!r} has keys {sorted(obj)!r}, expected {sorted(keys)!r}"
        )
    try:
        config = ProposalConfig.from_dict(obj["config"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"proposal net file {path_s!r} has a bad config: {exc}") from exc
    net = RegionProposalNet(config)
    state = obj["state_dict"]
    if not isinstance(state, dict):
        raise ValueError(f"proposal net file {path_s!r}: state_dict is a {type(state).__name__}")
    expected = net.head.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise ValueError(
            f"proposal net file {path_s!r} has wrong state_dict keys: missing {missing!r}, "
            f"unexpected {unexpected!r}"
        )
    for k, v in expected.items():
        got = state[k]
        if not isinstance(got, torch.Tensor) or tuple(got.shape) != tuple(v.shape):
            shape = tuple(got.shape) if isinstance(got, torch.Tensor) else type(got).__name__
            raise ValueError(
                f"proposal net file {path_s!r}: state_dict[{k!r}] has shape {shape}, "
                f"expected {tuple(v.shape)}"
            )
        if not bool(torch.isfinite(got).all()):
            raise ValueError(f"proposal net file {path_s!r}: state_dict[{k!r}] has NaN/inf values")
    net.head.load_state_dict(state, strict=True)
    if not isinstance(obj["extra"], dict):
        raise ValueError(f"proposal net file {path_s!r}: extra is a {type(obj['extra']).__name__}")
    net.extra = obj["extra"]
    net.eval()
    return net
