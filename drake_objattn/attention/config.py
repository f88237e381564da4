"""The settings of the task-specific attention (attention/model.py): the
shape of W (M vectors over D-dimensional f(o)), of the movement-prediction
MLP and of g(o), the training settings (entropy weight lambda, Adam's
learning rate, batch, steps) and the run-time argmax's objectness prior."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

__all__ = ["STRUCTURAL_FIELDS", "AttentionConfig"]

# Fields that fix the shapes of the model; the rest are training settings.
STRUCTURAL_FIELDS = ("num_vectors", "feature_dim", "state_dim", "target_dim", "hidden",
                     "use_box_centre", "abs_logits")


@dataclasses.dataclass(frozen=True)
class AttentionConfig:
    """Shapes and training settings of
    :class:`~drake_objattn.attention.model.TaskAttentionModel`.

    Attributes:
        num_vectors: M, attention vectors (one per object the task needs).
        feature_dim: D, length of the object features f(o_i) (112).
        state_dim: S, robot-state entries concatenated with the soft boxes.
        target_dim: entries of the predicted movement (3: next end-effector
            displacement).
        hidden: hidden widths of the ReLU MLP (the paper: two layers of 80).
        use_box_centre: g(o) = (x0, y0, x1, y1, cx, cy) instead of
            (x0, y0, x1, y1) (all normalised to [0, 1]).
        abs_logits: use |w . f| as logits like the original code (see the
            module docstring for why the default is the plain dot product).
        entropy_weight: lambda of the entropy regulariser (0.005, the original
            code's effective weight).
        init_scale: length of w_j when initialised from an example feature
            (:meth:`TaskAttentionModel.init_vector_from_feature`).
        random_init_norm: length of the random w_j a fresh model starts with
            (small => near-uniform attention at the start, gradients reach
            every proposal).
        lr: Adam learning rate.
        batch_size: frames per step.
        steps: default number of optimisation steps of ``train_attention``.
        min_std: normalisation std floor; a (near-)constant state or target
            entry is divided by 1 instead.
        objectness_prior: beta of the run-time argmax: proposal i is chosen by
            log p(o_i | w_j) + beta log s_i, s_i the region proposer's
            objectness (meta-attention times task attention). 0 (the default,
            and every file saved before the field) is the paper's plain
            argmax of p(o_i | w_j). Training does not use it. Measured with
            beta 1 (tall_green, plain table, held-out position 5): the
            attention gave a box on the mug's upper half, objectness 0.06,
            p = 0.80 against the whole mug's 0.20 (objectness 1.0); the prior
            chooses the whole mug.
        depth_occlusion: the run-time perception of this file reads the
            head camera's depth (perception.loaded_models.DEPTH_OCCLUSION): NMS
            leaves boxes at depths 5 cm or more apart alone, the part rule a
            box lying behind its would-be whole, and f(o) is computed with
            each box's occluders greyed out.
            False (the default, and every file saved before the field) is
            colour alone. Training does not use it: f(o) of the
            demonstrations is unchanged wherever nothing stands in front of
            an object.
    """

    num_vectors: int = 1
    feature_dim: int = 112
    state_dim: int = 0
    target_dim: int = 3
    hidden: tuple[int, ...] = (80, 80)
    use_box_centre: bool = False
    abs_logits: bool = False
    entropy_weight: float = 0.005
    init_scale: float = 10.0
    random_init_norm: float = 1.0
    lr: float = 1e-3
    batch_size: int = 32
    steps: int = 3000
    min_std: float = 1e-6
    objectness_prior: float = 0.0
    depth_occlusion: bool = False

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(self.hidden))
        for name in ("num_vectors", "feature_dim", "target_dim", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"AttentionConfig.{name} must be a positive int, got {value!r}")
        for name in ("state_dim", "steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"AttentionConfig.{name} must be a non-negative int, got {value!r}")
        if any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in self.hidden):
            raise ValueError(f"AttentionConfig.hidden must be positive ints, got {self.hidden!r}")
        for name in ("use_box_centre", "abs_logits", "depth_occlusion"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"AttentionConfig.{name} must be a bool, got {getattr(self, name)!r}")
        for name in ("entropy_weight", "random_init_norm", "objectness_prior"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"AttentionConfig.{name} must be a finite float >= 0, got {value!r}")
        for name in ("init_scale", "lr", "min_std"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"AttentionConfig.{name} must be a finite float > 0, got {value!r}")

    @property
    def box_dim(self) -> int:
        """Entries of g(o): 4, or 6 with the box centre."""
        return 6 if self.use_box_centre else 4

    @property
    def mlp_input_dim(self) -> int:
        return self.num_vectors * self.box_dim + self.state_dim

    def structure(self) -> dict[str, Any]:
        """The shape-determining fields (finetuning needs them to match)."""
        return {name: getattr(self, name) for name in STRUCTURAL_FIELDS}

    def to_dict(self) -> dict[str, Any]:
        """Plain ``dict`` (safe for ``torch.load(weights_only=True)``)."""
        out = dataclasses.asdict(self)
        out["hidden"] = list(self.hidden)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AttentionConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``, missing
        keys take their defaults."""
        if not isinstance(data, Mapping):
            raise ValueError(f"AttentionConfig dict expected, got {type(data).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"AttentionConfig dict has unknown keys {unknown!r}")
        return cls(**dict(data))
