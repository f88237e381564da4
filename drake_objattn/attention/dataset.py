"""The demonstration frames the task-specific attention W is learned from
(attention/training.py): :class:`AttentionDataset`, frames padded to
``Nmax`` proposals -- features f(o) (T, Nmax, D), boxes g(o) normalised
(T, Nmax, 4), mask (T, Nmax), robot state (T, S) and target movement
(T, target_dim) -- built from ``(ObjectHypotheses, state, target)`` triples
by :meth:`AttentionDataset.from_frames`."""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import torch

__all__ = ["FIELDS", "AttentionDataset"]

FIELDS = ("features", "boxes_norm", "mask", "state", "target")
_UNIT_TOL = 1e-3


@dataclasses.dataclass(frozen=True, eq=False)
class AttentionDataset:
    """Padded demonstration frames (numpy, read-only copies).

    Attributes:
        features: (T, Nmax, D) float32; real rows are unit vectors f(o_i),
            padded rows are 0.
        boxes_norm: (T, Nmax, 4) float32 xyxy normalised to [0, 1]
            (x by the image width, y by its height); padded rows 0.
        mask: (T, Nmax) bool, True for the real proposals (a frame may have
            none).
        state: (T, S) float32 robot state (S may be 0).
        target: (T, target_dim) float32 movement to predict.
    """

    features: np.ndarray
    boxes_norm: np.ndarray
    mask: np.ndarray
    state: np.ndarray
    target: np.ndarray

    def __post_init__(self):
        arrays = {}
        for name in FIELDS:
            value = getattr(self, name)
            if value is None:
                raise ValueError(f"AttentionDataset.{name} is missing")
            try:
                arrays[name] = np.asarray(value, dtype=bool if name == "mask" else np.float32)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"AttentionDataset.{name} is not a numeric array: {exc}") from None
        f, b, m, s, t = (arrays[k] for k in FIELDS)
        if f.ndim != 3:
            raise ValueError(f"AttentionDataset.features must be (T, Nmax, D), got shape {f.shape}")
        n_frames, n_max, dim = f.shape
        if n_frames == 0:
            raise ValueError("AttentionDataset has zero frames; need at least one")
        if dim == 0:
            raise ValueError(f"AttentionDataset.features has feature dimension 0 (shape {f.shape})")
        expect = {"boxes_norm": (n_frames, n_max, 4), "mask": (n_frames, n_max)}
        for name, shape in expect.items():
            if arrays[name].shape != shape:
                raise ValueError(f"AttentionDataset.{name} must have shape {shape} to match "
                                 f"features {f.shape}, got {arrays[name].shape}")
        for name in ("state", "target"):
            a = arrays[name]
            if a.ndim != 2 or a.shape[0] != n_frames:
                raise ValueError(f"AttentionDataset.{name} must be ({n_frames}, k) to match "
                                 f"features {f.shape}, got shape {a.shape}")
        if t.shape[1] == 0:
            raise ValueError(f"AttentionDataset.target has no entries per frame (shape {t.shape})")
        for name in ("features", "boxes_norm", "state", "target"):
            if not np.all(np.isfinite(arrays[name])):
                bad = np.argwhere(~np.isfinite(arrays[name]))[0]
                raise ValueError(f"AttentionDataset.{name} has a non-finite value at index "
                                 f"{tuple(int(i) for i in bad)}")
        # Padding never influences the model, but keep it canonical (zeros).
        f = np.where(m[..., None], f, 0.0).astype(np.float32)
        b = np.where(m[..., None], b, 0.0).astype(np.float32)
        norms = np.linalg.norm(f, axis=-1)[m]
        if norms.size and np.max(np.abs(norms - 1.0)) > _UNIT_TOL:
            frame, box = np.argwhere(m & (np.abs(np.linalg.norm(f, axis=-1) - 1.0) > _UNIT_TOL))[0]
            raise ValueError(f"AttentionDataset.features[{frame}, {box}] has length "
                             f"{np.linalg.norm(f[frame, box]):.4f}; object features must be unit rows")
        arrays.update(features=f, boxes_norm=b)
        for name in FIELDS:
            a = np.array(arrays[name], copy=True)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    # -- construction ----------------------------------------------------

    @classmethod
    def from_arrays(cls, data: Mapping[str, Any]) -> AttentionDataset:
        """From a mapping (e.g. an ``np.load`` npz) holding the five fields."""
        missing = [name for name in FIELDS if name not in data]
        if missing:
            raise ValueError(f"AttentionDataset arrays lack field(s) {missing!r}; "
                             f"need {list(FIELDS)!r}, got {sorted(data)!r}")
        return cls(**{name: data[name] for name in FIELDS})

    @classmethod
    def from_frames(cls, frames: Iterable[Sequence[Any]], *,
                    feature_dim: int | None = None) -> AttentionDataset:
        """From ``(ObjectHypotheses, state vector, target vector)`` triples.

        Boxes are normalised with :meth:`ObjectHypotheses.normalized_boxes`.
        ``feature_dim`` is inferred from the first frame with proposals (give
        it if every frame may be empty; default then 112).
        """
        from drake_objattn.perception.hypotheses import ObjectHypotheses

        frames = list(frames)
        if not frames:
            raise ValueError("AttentionDataset.from_frames got zero frames; need at least one")
        rows = []
        for i, frame in enumerate(frames):
            if not isinstance(frame, (tuple, list)) or len(frame) != 3:
                got = f"{len(frame)} items" if isinstance(frame, (tuple, list)) else type(frame).__name__
                raise ValueError(f"frame {i} must be (hypotheses, state, target), got {got}")
            hyp, state, target = frame
            if not isinstance(hyp, ObjectHypotheses):
                raise ValueError(f"frame {i}: hypotheses must be ObjectHypotheses, "
                                 f"got {type(hyp).__name__}")
            for name, value in (("state", state), ("target", target)):
                if value is None:
                    raise ValueError(f"frame {i}: {name} is missing")
            state = np.asarray(state, dtype=np.float32)
            target = np.asarray(target, dtype=np.float32)
            for name, value in (("state", state), ("target", target)):
                if value.ndim > 1:
                    raise ValueError(f"frame {i}: {name} must be a vector, got shape {value.shape}")
            rows.append((hyp, state.reshape(-1), target.reshape(-1)))
        dims = {h.feature_dim for h, _, _ in rows if len(h)}
        if feature_dim is None:
            feature_dim = next((h.feature_dim for h, _, _ in rows if len(h)), 112)
        bad = sorted(dims - {feature_dim})
        if bad:
            i = next(k for k, (h, _, _) in enumerate(rows) if len(h) and h.feature_dim != feature_dim)
            raise ValueError(f"frame {i}: features have shape {rows[i][0].features.shape}, "
                             f"expected (N, {feature_dim}) like the other frames")
        for name, col in (("state", 1), ("target", 2)):
            size = rows[0][col].shape[0]
            for i, row in enumerate(rows):
                if row[col].shape[0] != size:
                    raise ValueError(f"frame {i}: {name} has shape {row[col].shape}, frame 0 "
                                     f"has ({size},)")
        n_frames = len(rows)
        n_max = max(1, max(len(h) for h, _, _ in rows))
        features = np.zeros((n_frames, n_max, feature_dim), np.float32)
        boxes = np.zeros((n_frames, n_max, 4), np.float32)
        mask = np.zeros((n_frames, n_max), bool)
        for i, (hyp, _, _) in enumerate(rows):
            n = len(hyp)
            if n:
                features[i, :n] = hyp.features
                boxes[i, :n] = hyp.normalized_boxes()
                mask[i, :n] = True
        state = np.stack([r[1] for r in rows]).reshape(n_frames, -1)
        target = np.stack([r[2] for r in rows]).reshape(n_frames, -1)
        return cls(features, boxes, mask, state, target)

    @staticmethod
    def concatenate(datasets: Sequence[AttentionDataset]) -> AttentionDataset:
        """Frames of several datasets (padding widened to the largest Nmax)."""
        datasets = list(datasets)
        if not datasets:
            raise ValueError("AttentionDataset.concatenate got no datasets")
        n_max = max(d.max_boxes for d in datasets)

        def pad(a, value=0):
            widths = [(0, 0), (0, n_max - a.shape[1])] + [(0, 0)] * (a.ndim - 2)
            return np.pad(a, widths, constant_values=value)

        return AttentionDataset(
            np.concatenate([pad(d.features) for d in datasets]),
            np.concatenate([pad(d.boxes_norm) for d in datasets]),
            np.concatenate([pad(d.mask, False) for d in datasets]),
            np.concatenate([d.state for d in datasets]),
            np.concatenate([d.target for d in datasets]))

    def subset(self, indices) -> AttentionDataset:
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        return AttentionDataset(self.features[idx], self.boxes_norm[idx], self.mask[idx],
                                self.state[idx], self.target[idx])

    # -- properties ------------------------------------------------------

    def __len__(self) -> int:
        return int(self.features.shape[0])

    @property
    def max_boxes(self) -> int:
        return int(self.features.shape[1])

    @property
    def feature_dim(self) -> int:
        return int(self.features.shape[2])

    @property
    def state_dim(self) -> int:
        return int(self.state.shape[1])

    @property
    def target_dim(self) -> int:
        return int(self.target.shape[1])

    def normalization(self) -> dict[str, np.ndarray]:
        """Mean/std (population) of state and target over the frames."""
        return {"state_mean": self.state.mean(axis=0), "state_std": self.state.std(axis=0),
                "target_mean": self.target.mean(axis=0), "target_std": self.target.std(axis=0)}

    def fingerprint(self) -> dict[str, Any]:
        """Shapes + a sha256 of the contents (refuses resuming on other data)."""
        digest = hashlib.sha256()
        for name in FIELDS:
            digest.update(np.ascontiguousarray(getattr(self, name)).tobytes())
        return {"shape": [len(self), self.max_boxes, self.feature_dim, self.state_dim,
                          self.target_dim], "sha256": digest.hexdigest()}

    def tensors(self) -> tuple[torch.Tensor, ...]:
        """(features, boxes_norm, mask, state, target) as torch tensors."""
        return tuple(torch.from_numpy(np.array(getattr(self, name))) for name in FIELDS)
