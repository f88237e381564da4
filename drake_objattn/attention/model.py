"""The paper's *task-specific attention* (Devin et al. 2018, Sec. "Task-Specific
Attention") and the movement-prediction network it is trained through.

The meta-attention proposes object hypotheses o_i per frame, each with a unit
semantic vector f(o_i) (D = 112) and a box g(o_i).  The task-specific
attention is a matrix W (M rows, one per object the task needs, NOT
normalised: the length of w_j sets how peaked the attention is):

    p(o_i | w_j) = softmax_i(w_j . f(o_i))            over the frame's REAL boxes
    nu_j         = sum_i g(o_i) p(o_i | w_j)           (soft box, training)
    nu_j         = g(o_argmax_i p(o_i | w_j))          (hard box, run time / policy)

[nu_1 .. nu_M, robot state] feeds a 2 x 80 ReLU MLP predicting the robot's next
movement (e.g. the next end-effector displacement).  Loss = MSE + lambda *
mean entropy of p.

Deliberate departures from the original code (cdevin/objectattention):

* **Padding gets exactly zero probability.**  Frames have a varying number of
  proposals and are padded to ``Nmax``; the original softmax ran over the
  padding too, so padded (zero) boxes received attention mass and pulled the
  soft box towards the image corner.  Here the softmax runs over the real
  proposals only (``mask``).
* **Plain dot-product logits.**  The original used ``|w . f|``; that makes a
  feature anti-aligned with w (w . f = -5) exactly as attractive as an aligned
  one (+5), so w cannot learn to *repel* a distractor, and init-from-feature is
  ambiguous with its negation.  The paper's formula is the plain dot product,
  which we use; ``AttentionConfig.abs_logits=True`` restores the original.
* **Frames with no proposal** (N = 0 is a normal frame) have a well-defined,
  NaN-free output: every p(o_i | w_j) is 0 (there is nothing to distribute
  over, so the probabilities are *not* uniform and do not sum to one), the soft
  and hard boxes nu_j are all zeros, and their entropy is 0.  The MLP then
  sees nu = 0 and falls back on the robot state; gradients stay finite.

Normalisation of the robot state and of the target (mean/std of the training
data) lives in buffers of the model, so it is saved with the weights and
applied identically at run time: :meth:`TaskAttentionModel.forward` takes the
raw state and returns the prediction in raw target units.

The model's shapes and training settings: attention/config.py
(:class:`~drake_objattn.attention.config.AttentionConfig`). Torch and numpy
only (no Drake imports).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from drake_objattn.attention.config import AttentionConfig
from drake_objattn.torch_io import save_payload, torch_load

PathLike = str | os.PathLike

FORMAT = "drake_objattn.attention/1"

def _float_tensor(value) -> torch.Tensor:
    """A float32 CPU tensor copy of a tensor, numpy array (read-only is fine) or list."""
    if isinstance(value, torch.Tensor):
        return value.detach().to("cpu", torch.float32).clone()
    return torch.from_numpy(np.array(value, dtype=np.float32))


def box_features(boxes_norm: torch.Tensor, use_box_centre: bool) -> torch.Tensor:
    """g(o): ``(..., 4)`` normalised xyxy -> ``(..., 4)`` or ``(..., 6)`` with the centre."""
    if not use_box_centre:
        return boxes_norm
    centre = 0.5 * (boxes_norm[..., :2] + boxes_norm[..., 2:4])
    return torch.cat([boxes_norm, centre], dim=-1)


class TaskAttentionModel(nn.Module):
    """W (M, D) + movement-prediction MLP + state/target normalisation buffers.

    Shapes: B frames, Nmax padded proposals per frame, ``mask`` (B, Nmax) bool
    marks the real ones.  Padded entries of ``features``/``boxes_norm`` may hold
    anything finite: they never influence any output.
    """

    def __init__(self, config: AttentionConfig | None = None, *,
                 generator: torch.Generator | None = None):
        super().__init__()
        self.config = config if config is not None else AttentionConfig()
        cfg = self.config
        w = torch.randn(cfg.num_vectors, cfg.feature_dim, generator=generator)
        w = w / w.norm(dim=1, keepdim=True).clamp_min(1e-12) * cfg.random_init_norm
        self.W = nn.Parameter(w)
        layers: list[nn.Module] = []
        width = cfg.mlp_input_dim
        for h in cfg.hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, cfg.target_dim))
        self.mlp = nn.Sequential(*layers)
        for layer in self.mlp:
            if isinstance(layer, nn.Linear):  # nn.Linear's default init, but from `generator`
                nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
                bound = 1.0 / math.sqrt(layer.in_features) if layer.in_features else 0.0
                nn.init.uniform_(layer.bias, -bound, bound, generator=generator)
        self.register_buffer("state_mean", torch.zeros(cfg.state_dim))
        self.register_buffer("state_std", torch.ones(cfg.state_dim))
        self.register_buffer("target_mean", torch.zeros(cfg.target_dim))
        self.register_buffer("target_std", torch.ones(cfg.target_dim))
        self.extra: dict[str, Any] = {}

    # ------------------------------------------------------------------
    # Attention
    # ------------------------------------------------------------------

    def logits(self, features: torch.Tensor) -> torch.Tensor:
        """``(B, Nmax, D)`` -> ``(B, M, Nmax)`` of w_j . f(o_i) (or |.|)."""
        out = torch.einsum("md,bnd->bmn", self.W, features)
        return out.abs() if self.config.abs_logits else out

    def probabilities(self, features: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """p(o_i | w_j): ``(B, M, Nmax)``, a softmax over the real proposals.

        Padded entries are exactly 0.  A frame without any real proposal gets
        all zeros (no NaN, not uniform); gradients through it are finite.
        """
        mask = mask.to(torch.bool)
        m3 = mask.unsqueeze(1)  # (B, 1, Nmax)
        logits = torch.where(m3, self.logits(features), torch.zeros((), dtype=features.dtype))
        neg_inf = torch.full((), -math.inf, dtype=logits.dtype)
        peak = torch.where(m3, logits, neg_inf).amax(dim=-1, keepdim=True)
        peak = torch.where(torch.isfinite(peak), peak, torch.zeros_like(peak)).detach()
        shifted = torch.where(m3, logits - peak, torch.zeros_like(logits))
        e = torch.where(m3, torch.exp(shifted), torch.zeros_like(logits))
        # With >= 1 real proposal the sum is >= 1 (the peak term is exp(0));
        # with none it is 0 and clamping gives p = 0 instead of 0/0.
        return e / e.sum(dim=-1, keepdim=True).clamp_min(1.0)

    def soft_boxes(self, features: torch.Tensor, boxes_norm: torch.Tensor, mask: torch.Tensor,
                   probs: torch.Tensor | None = None) -> torch.Tensor:
        """nu_soft: ``(B, M, box_dim)`` = sum_i g(o_i) p(o_i | w_j) (zeros for
        a frame without proposals). box_dim is 4, or 6 with ``use_box_centre``."""
        if probs is None:
            probs = self.probabilities(features, mask)
        g = box_features(boxes_norm, self.config.use_box_centre)
        g = torch.where(mask.to(torch.bool).unsqueeze(-1), g, torch.zeros((), dtype=g.dtype))
        return torch.einsum("bmn,bnk->bmk", probs, g)

    @staticmethod
    def entropy(p: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """``(B, M)`` entropy -sum_i p log p over the real proposals (0 for a
        frame without any); NaN-free gradients even where p underflows to 0."""
        real = mask.to(torch.bool).unsqueeze(1) & (p > 0)
        p_safe = torch.where(real, p, torch.ones_like(p))
        return -torch.where(real, p * torch.log(p_safe), torch.zeros_like(p)).sum(dim=-1)

    @staticmethod
    def mean_entropy(p: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Scalar: mean of :meth:`entropy` over the frames with >= 1 proposal and
        over the M vectors (0 if no frame has a proposal)."""
        ent = TaskAttentionModel.entropy(p, mask)  # (B, M)
        has = mask.to(torch.bool).any(dim=1)
        count = has.sum() * ent.shape[1]
        return (ent * has.unsqueeze(1)).sum() / count.clamp_min(1)

    # ------------------------------------------------------------------
    # Prediction
    # ------------------------------------------------------------------

    def normalize_state(self, state: torch.Tensor) -> torch.Tensor:
        return (state - self.state_mean) / self.state_std

    def normalize_target(self, target: torch.Tensor) -> torch.Tensor:
        return (target - self.target_mean) / self.target_std

    def denormalize_target(self, target_norm: torch.Tensor) -> torch.Tensor:
        return target_norm * self.target_std + self.target_mean

    def predict_from_boxes(self, nu: torch.Tensor, state: torch.Tensor, *,
                           normalized: bool = False) -> torch.Tensor:
        """MLP on ``nu (B, M, box_dim)`` and the raw ``state (B, S)``; returns
        ``(B, target_dim)`` in raw target units (normalised if ``normalized``)."""
        x = torch.cat([nu.reshape(nu.shape[0], -1), self.normalize_state(state)], dim=1)
        out = self.mlp(x)
        return out if normalized else self.denormalize_target(out)

    def forward_parts(self, features, boxes_norm, mask, state):
        """``(prediction in normalised target units (B, target_dim), p (B, M, Nmax))``."""
        probs = self.probabilities(features, mask)
        nu = self.soft_boxes(features, boxes_norm, mask, probs)
        return self.predict_from_boxes(nu, state, normalized=True), probs

    def forward(self, features: torch.Tensor, boxes_norm: torch.Tensor, mask: torch.Tensor,
                state: torch.Tensor) -> torch.Tensor:
        """Soft-attention prediction ``(B, target_dim)`` in raw target units.

        features (B, Nmax, D) unit rows; boxes_norm (B, Nmax, 4) in [0, 1];
        mask (B, Nmax) bool; state (B, S) raw robot state."""
        pred, _ = self.forward_parts(features, boxes_norm, mask, state)
        return self.denormalize_target(pred)

    def loss(self, features, boxes_norm, mask, state, target):
        """``(loss, mse, mean entropy)``: MSE in normalised target units +
        entropy_weight * mean entropy (over frames with proposals)."""
        pred, probs = self.forward_parts(features, boxes_norm, mask, state)
        mse = torch.mean((pred - self.normalize_target(target)) ** 2)
        ent = self.mean_entropy(probs, mask)
        return mse + self.config.entropy_weight * ent, mse, ent

    # ------------------------------------------------------------------
    # Run time (single frame, numpy friendly)
    # ------------------------------------------------------------------

    @torch.no_grad()
    def hard_attention(self, features, boxes_norm, scores=None):
        """The run-time (policy) attention of one frame.

        Args:
            features: ``(N, D)`` unit rows (numpy or tensor; N may be 0).
            boxes_norm: ``(N, 4)`` boxes normalised to [0, 1].
            scores: ``(N,)`` the proposals' objectness in (0, 1], or None.
                With ``config.objectness_prior`` beta > 0 the probabilities
                become p(o_i | w_j) s_i^beta, renormalised over i.

        Returns numpy ``(nu (M, box_dim) float32, prob (M,) float32, index (M,)
        int64, probs (M, N) float32)``: nu_j is g of the argmax proposal, prob
        its probability.  N = 0 gives nu = 0, prob = 0, index = -1 and
        probs of shape (M, 0).
        """
        cfg = self.config
        f = _float_tensor(features).reshape(-1, cfg.feature_dim)
        b = _float_tensor(boxes_norm).reshape(-1, 4)
        n, m = f.shape[0], cfg.num_vectors
        if b.shape[0] != n:
            raise ValueError(f"boxes_norm has {b.shape[0]} rows for {n} features")
        if n == 0:
            return (np.zeros((m, cfg.box_dim), np.float32), np.zeros(m, np.float32),
                    np.full(m, -1, np.int64), np.zeros((m, 0), np.float32))
        f = f.to(self.W.dtype)
        probs = self.probabilities(f[None], torch.ones(1, n, dtype=torch.bool))[0]  # (M, N)
        if scores is not None and cfg.objectness_prior > 0:
            s = _float_tensor(scores).reshape(-1)
            if s.shape[0] != n:
                raise ValueError(f"scores has {s.shape[0]} entries for {n} features")
            log_post = (torch.log(probs.clamp_min(1e-30))
                        + cfg.objectness_prior * torch.log(s.to(probs.dtype).clamp(1e-6, 1.0)))
            probs = torch.softmax(log_post, dim=1)
        index = probs.argmax(dim=1)
        g = box_features(b.to(self.W.dtype), cfg.use_box_centre)
        return (g[index].numpy().astype(np.float32),
                probs.gather(1, index[:, None])[:, 0].numpy().astype(np.float32),
                index.numpy().astype(np.int64), probs.numpy().astype(np.float32))

    @torch.no_grad()
    def predict_hard(self, features, boxes_norm, state) -> np.ndarray:
        """Run-time prediction of one frame with the hard (argmax) boxes:
        ``(target_dim,)`` float32 in raw target units."""
        nu = self.hard_attention(features, boxes_norm)[0]
        s = _float_tensor(state).reshape(1, self.config.state_dim)
        out = self.predict_from_boxes(torch.as_tensor(nu)[None].to(self.W.dtype), s.to(self.W.dtype))
        return out[0].numpy().astype(np.float32)

    # ------------------------------------------------------------------
    # Initialisation / normalisation
    # ------------------------------------------------------------------

    @torch.no_grad()
    def init_vector_from_feature(self, j: int, f) -> None:
        """w_j = init_scale * f / |f| (the paper: initialise from one example
        crop of the desired object, then finetune)."""
        if not 0 <= int(j) < self.config.num_vectors:
            raise IndexError(f"vector index {j} out of range [0, {self.config.num_vectors})")
        f = _float_tensor(f).reshape(-1)
        if f.shape[0] != self.config.feature_dim:
            raise ValueError(f"feature has {f.shape[0]} entries, expected {self.config.feature_dim}")
        norm = float(f.norm())
        if not (math.isfinite(norm) and norm > 0):
            raise ValueError(f"cannot initialise w_{j} from a feature of length {norm}")
        self.W[int(j)] = (self.config.init_scale * f / norm).to(self.W.dtype)

    @torch.no_grad()
    def set_normalization(self, state_mean, state_std, target_mean, target_std) -> None:
        """Set the stored mean/std (stds below ``config.min_std`` become 1)."""
        cfg = self.config
        for name, value, size in (("state_mean", state_mean, cfg.state_dim),
                                  ("state_std", state_std, cfg.state_dim),
                                  ("target_mean", target_mean, cfg.target_dim),
                                  ("target_std", target_std, cfg.target_dim)):
            t = _float_tensor(value).reshape(-1)
            if t.shape[0] != size or not bool(torch.isfinite(t).all()):
                raise ValueError(f"{name} must be {size} finite numbers, got shape {tuple(t.shape)}")
            if name.endswith("std"):
                t = torch.where(t < cfg.min_std, torch.ones_like(t), t)
            getattr(self, name).copy_(t)


# --------------------------------------------------------------------------
# Persistence
# --------------------------------------------------------------------------

def save_attention(model: TaskAttentionModel, path: PathLike, *,
                   extra: dict[str, Any] | None = None) -> Path:
    """Write ``{"format", "config", "state_dict", "extra"}`` atomically with
    ``torch.save`` (W, MLP and the normalisation buffers).  Returns the path."""
    if not isinstance(model, TaskAttentionModel):
        raise TypeError(f"model must be a TaskAttentionModel, got {type(model).__name__}")
    extra = {} if extra is None else extra
    if not isinstance(extra, dict):
        raise TypeError(f"extra must be a dict, got {type(extra).__name__}")
    return save_payload({
        "format": FORMAT,
        "config": model.config.to_dict(),
        "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
        "extra": extra,
    }, path)


def load_state_checked(model: nn.Module, state: Any, where: str) -> None:
    """``load_state_dict`` after checking keys, shapes and dtypes (ValueError)."""
    if not isinstance(state, Mapping):
        raise ValueError(f"{where}: state_dict is a {type(state).__name__}, not a dict")
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise ValueError(f"{where} has wrong state_dict keys: missing {missing!r}, "
                         f"unexpected {unexpected!r}")
    for key, ref in expected.items():
        value = state[key]
        if not isinstance(value, torch.Tensor):
            raise ValueError(f"{where}: state_dict[{key!r}] is a {type(value).__name__}")
        if tuple(value.shape) != tuple(ref.shape):
            raise ValueError(f"{where}: state_dict[{key!r}] has shape {tuple(value.shape)}, "
                             f"the config needs {tuple(ref.shape)}")
        if value.dtype != ref.dtype:
            raise ValueError(f"{where}: state_dict[{key!r}] has dtype {value.dtype}, "
                             f"expected {ref.dtype}")
        if not bool(torch.isfinite(value).all()):
            raise ValueError(f"{where}: state_dict[{key!r}] holds non-finite values")
    model.load_state_dict(dict(state))


def load_attention(path: PathLike) -> TaskAttentionModel:
    """Read a :func:`save_attention` file; the model is in eval mode and
    ``model.extra`` holds the saved ``extra`` dict.

    Raises:
        FileNotFoundError: no file at ``path`` (message names it).
        ValueError: corrupt / truncated file, wrong format tag or keys, bad
            config, or state-dict keys / shapes that do not fit the config
            (message names the path and the problem).
    """
    path_s = os.fspath(path)
    obj = torch_load(path_s, what="attention model")
    if not isinstance(obj, dict):
        raise ValueError(f"attention model file {path_s!r} holds a {type(obj).__name__}, not a dict")
    if obj.get("format") != FORMAT:
        raise ValueError(f"attention model file {path_s!r} has format {obj.get('format')!r}, "
                         f"expected {FORMAT!r}")
    keys = {"format", "config", "state_dict", "extra"}
    if set(obj) != keys:
        raise ValueError(f"attention model file {path_s!r} has keys {sorted(obj)!r}, "
                         f"expected {sorted(keys)!r}")
    try:
        config = AttentionConfig.from_dict(obj["config"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"attention model file {path_s!r} has a bad config: {exc}") from exc
    if not isinstance(obj["extra"], dict):
        raise ValueError(f"attention model file {path_s!r}: extra is a {type(obj['extra']).__name__}")
    model = TaskAttentionModel(config)
    load_state_checked(model, obj["state_dict"], f"attention model file {path_s!r}")
    model.extra = obj["extra"]
    model.eval()
    return model


__all__ = [
    "FORMAT", "TaskAttentionModel", "box_features", "save_attention", "load_attention",
    "load_state_checked",
]
