"""Training the region proposal head (perception/proposal_net.py) on
precomputed stride-16 features: anchors labelled by IoU with the ground-truth
boxes (:func:`label_anchors`), balanced sampling, BCE objectness + smooth-L1
box loss, Adam; deterministic for a given seed and resumable from its
per-epoch checkpoints (:func:`load_training_checkpoint`)."""

from __future__ import annotations

import dataclasses
import io
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from drake_objattn.atomic_io import atomic_write
from drake_objattn.perception.boxes import box_iou, clip_boxes, encode_deltas, validate_boxes
from drake_objattn.perception.proposal_config import (
    ProposalConfig,
    check_features,
    check_image_size,
)
from drake_objattn.perception.proposal_net import PathLike, RegionProposalNet
from drake_objattn.torch_io import torch_load

__all__ = ["CHECKPOINT_FORMAT", "label_anchors", "load_training_checkpoint", "train_proposal_head"]

#: Format tag of the per-epoch training checkpoints of :func:`train_proposal_head`.
CHECKPOINT_FORMAT = "drake_objattn.proposals.checkpoint/1"

# Smooth-L1 transition point for the box regression (torchvision's RPN value).
_SMOOTH_L1_BETA = 1.0 / 9.0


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
    image_size = check_image_size(image_size)
    check_features(features, config, image_size, name="features")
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
