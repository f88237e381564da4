"""Object hypotheses o_i: the meta-attention's output for one frame.

Each hypothesis has a position g(o_i) (its box, pixel xyxy) and, once
featurised, a semantic vector f(o_i) (a unit row). Numpy only, so Drake
systems, torch code and the learning code can all carry it. N varies per frame
and N = 0 is a normal frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, copy=True)
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class ObjectHypotheses:
    """boxes (N, 4) float32 pixel xyxy; scores (N,) float32; features (N, D)
    float32 unit rows (D = 0 before featurisation); image_size (width, height).
    Arrays are read-only copies."""

    boxes: np.ndarray
    scores: np.ndarray
    features: np.ndarray
    image_size: tuple[int, int]

    def __post_init__(self):
        boxes = np.asarray(self.boxes, dtype=np.float32).reshape(-1, 4) if np.size(self.boxes) else np.zeros((0, 4), np.float32)
        scores = np.asarray(self.scores, dtype=np.float32).reshape(-1)
        features = np.asarray(self.features, dtype=np.float32)
        if features.ndim != 2:
            raise ValueError(f"features must be (N, D), got shape {features.shape}")
        n = len(boxes)
        if scores.shape != (n,):
            raise ValueError(f"scores shape {scores.shape} does not match {n} boxes")
        if features.shape[0] != n:
            raise ValueError(f"features shape {features.shape} does not match {n} boxes")
        width, height = (int(v) for v in self.image_size)
        if width <= 0 or height <= 0:
            raise ValueError(f"image_size={self.image_size!r} must be positive (width, height)")
        if not (np.all(np.isfinite(boxes)) and np.all(np.isfinite(scores))
                and np.all(np.isfinite(features))):
            raise ValueError("boxes, scores and features must be finite")
        object.__setattr__(self, "boxes", _readonly(boxes))
        object.__setattr__(self, "scores", _readonly(scores))
        object.__setattr__(self, "features", _readonly(features))
        object.__setattr__(self, "image_size", (width, height))

    def __deepcopy__(self, memo):
        # immutable (frozen, read-only arrays): copies share it. Drake copies
        # a diagram's abstract state at every unrestricted update (20 a
        # simulated second in the closed loop), each a deep copy of this.
        return self

    @staticmethod
    def empty(image_size: tuple[int, int], feature_dim: int = 0) -> ObjectHypotheses:
        return ObjectHypotheses(np.zeros((0, 4)), np.zeros(0), np.zeros((0, feature_dim)),
                                image_size)

    def __len__(self) -> int:
        return len(self.boxes)

    @property
    def feature_dim(self) -> int:
        return int(self.features.shape[1])

    def with_features(self, features: np.ndarray) -> ObjectHypotheses:
        """The same boxes with features f(o_i) attached."""
        return ObjectHypotheses(self.boxes, self.scores, features, self.image_size)

    def normalized_boxes(self) -> np.ndarray:
        """Boxes scaled to [0, 1]: x by the image width, y by its height."""
        width, height = self.image_size
        return self.boxes / np.array([width, height, width, height], dtype=np.float32)
