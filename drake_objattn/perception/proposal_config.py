"""The configuration of the meta-attention's region proposal network
(perception/proposal_net.py): anchors, post-processing and training
settings (:class:`ProposalConfig`), and the checks of an image size and a
stride-16 feature map against it."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import torch

__all__ = ["ProposalConfig", "check_features", "check_image_size", "feature_hw_for"]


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


def feature_hw_for(image_size: tuple[int, int], stride: int) -> tuple[int, int]:
    width, height = image_size
    return math.ceil(height / stride), math.ceil(width / stride)


def check_image_size(image_size: Any) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in image_size)
    except (TypeError, ValueError):
        raise ValueError(f"image_size must be (width, height), got {image_size!r}") from None
    if width <= 0 or height <= 0:
        raise ValueError(f"image_size must be positive (width, height), got {image_size!r}")
    return width, height


def check_features(features: Any, config: ProposalConfig, image_size: tuple[int, int],
                    *, name: str) -> None:
    if not isinstance(features, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(features).__name__}")
    if features.ndim != 4 or features.shape[1] != config.in_channels:
        raise ValueError(
            f"{name} must have shape (N, {config.in_channels}, h, w), got {tuple(features.shape)}"
        )
    if not features.is_floating_point():
        raise ValueError(f"{name} must be a float tensor, got dtype {features.dtype}")
    want = feature_hw_for(image_size, config.stride)
    got = tuple(features.shape[2:])
    if got != want:
        raise ValueError(
            f"{name} map is {got[0]}x{got[1]} but a {image_size[0]}x{image_size[1]} (width x height) "
            f"image at stride {config.stride} gives ceil(H/s) x ceil(W/s) = {want[0]}x{want[1]}"
        )
