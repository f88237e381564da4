"""Learned, task-independent region proposals: the paper's *meta-attention*.

Devin et al. (2018) attend to objects in two stages: a task-independent
*meta-attention* proposes object hypotheses o_i in every frame, and a
task-specific attention then picks the relevant ones.  This module is the
meta-attention: a Faster R-CNN style region proposal network (RPN) on the
FROZEN EfficientNet-Lite0 stride-16 feature map (112 channels; a 240x320
image gives a 15x20 map).

* :class:`~drake_objattn.perception.proposal_config.ProposalConfig` --
  anchors, post-processing and training settings (perception/proposal_config.py).
* :class:`ProposalHead` -- 3x3 conv + ReLU, 1x1 objectness (A per cell) and
  1x1 box deltas (4A per cell).
* :class:`RegionProposalNet` -- config + head; :meth:`RegionProposalNet.propose`
  turns one feature map into scored boxes.
* :func:`~drake_objattn.perception.proposal_training.train_proposal_head`
  -- train the head on precomputed features (perception/proposal_training.py).
* :func:`save_proposal_net` / :func:`load_proposal_net` -- a validated,
  atomically written ``torch.save`` file.

Its input, the stride-16 map, comes from
:func:`~drake_objattn.perception.backbone_stages.stride16_features`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Union

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from drake_objattn.perception.boxes import clip_boxes, decode_deltas, make_anchors, nms
from drake_objattn.perception.proposal_config import (
    ProposalConfig,
    check_features,
    check_image_size,
)
from drake_objattn.torch_io import save_payload, torch_load

__all__ = [
    "FORMAT",
    "ProposalHead",
    "RegionProposalNet",
    "save_proposal_net",
    "load_proposal_net",
]

#: Format tag of files written by :func:`save_proposal_net`.
FORMAT = "drake_objattn.proposals/1"

PathLike = Union[str, "os.PathLike[str]"]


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
        width, height = check_image_size(image_size)
        check_features(features_16, c, (width, height), name="features_16")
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
