"""A demonstration in memory: `DemoEpisode` (one episode of T control steps,
checked when built) and `DemoSet` (the episodes of one file with its
metadata), with the constants of the demo file format and the JSON encoding of
their attributes. demo_writer.py puts them on disk (the layout is described
there), demo_reader.py reads them back.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from drake_objattn.perception.hypotheses import ObjectHypotheses

DEMOS_FORMAT = "drake_objattn.demos/1"
CONTROL_RATE_HZ = 20.0
NUM_JOINTS = 7
RGB_CODECS = ("png", "jpeg")
#: Attributes of a demo group that the format itself uses (not episode attrs).
RESERVED_ATTRS = ("num_samples", "attrs_json")


def _float_array(name: str, value, shape: tuple, dtype=np.float64) -> np.ndarray:
    array = np.asarray(value, dtype=dtype)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class DemoEpisode:
    """One demonstration of T control steps (20 Hz).

    hypotheses: T ObjectHypotheses (N varies per step, may be 0; one image
    size and, for steps with N > 0, one feature dim D per episode; an N = 0
    step reads back with features (0, D) whatever its D was).
    q, v (T, 7); ee_pos, ee_vel (T, 3); actions (T, 7) torques;
    next_ee_displacement (T, 3) -- all float64.
    gt_boxes: task object name -> (T, 4) float32 ground-truth box from the
    label image, NaN rows when not visible (evaluation only).
    rgb: optional (T, H, W, 3) uint8 RGB frames.
    attrs: JSON-serialisable metadata (object names/variants/positions, seed,
    success, ...).
    """

    hypotheses: list
    q: np.ndarray
    v: np.ndarray
    ee_pos: np.ndarray
    ee_vel: np.ndarray
    actions: np.ndarray
    next_ee_displacement: np.ndarray
    gt_boxes: dict = dataclasses.field(default_factory=dict)
    rgb: np.ndarray | None = None
    attrs: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        hypotheses = list(self.hypotheses)
        t = len(hypotheses)
        if t == 0:
            raise ValueError("a demonstration needs at least one step")
        for i, h in enumerate(hypotheses):
            if not isinstance(h, ObjectHypotheses):
                raise TypeError(f"hypotheses[{i}] is {type(h).__name__}, not ObjectHypotheses")
        sizes = {h.image_size for h in hypotheses}
        if len(sizes) != 1:
            raise ValueError(f"hypotheses of one episode have several image sizes: {sorted(sizes)}")
        dims = {h.feature_dim for h in hypotheses if len(h)}
        if len(dims) > 1:
            raise ValueError(f"hypotheses of one episode have several feature dims: {sorted(dims)}")
        object.__setattr__(self, "hypotheses", hypotheses)
        for name, width in (("q", NUM_JOINTS), ("v", NUM_JOINTS), ("ee_pos", 3),
                            ("ee_vel", 3), ("actions", NUM_JOINTS),
                            ("next_ee_displacement", 3)):
            object.__setattr__(self, name, _float_array(name, getattr(self, name), (t, width)))
        gt = {}
        for name, boxes in dict(self.gt_boxes).items():
            if not isinstance(name, str) or not name or "/" in name or name == ".":
                raise ValueError(f"gt_boxes name {name!r} must be a non-empty string without '/'")
            gt[name] = _float_array(f"gt_boxes[{name!r}]", boxes, (t, 4), np.float32)
        object.__setattr__(self, "gt_boxes", gt)
        if self.rgb is not None:
            rgb = np.asarray(self.rgb)
            if rgb.dtype != np.uint8 or rgb.ndim != 4 or rgb.shape[0] != t or rgb.shape[3] != 3:
                raise ValueError(f"rgb must be (T={t}, H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
            object.__setattr__(self, "rgb", rgb)
        attrs = dict(self.attrs)
        for key in attrs:
            if not isinstance(key, str) or not key or "/" in key:
                raise ValueError(f"attrs key {key!r} must be a non-empty string without '/'")
            if key in RESERVED_ATTRS:
                raise ValueError(f"attrs key {key!r} is reserved by the demo file format")
        to_json(attrs, "episode attrs")  # fail early, not mid-write
        object.__setattr__(self, "attrs", attrs)

    def __len__(self) -> int:
        return len(self.hypotheses)

    @property
    def num_steps(self) -> int:
        return len(self.hypotheses)

    @property
    def image_size(self) -> tuple[int, int]:
        return self.hypotheses[0].image_size

    @property
    def feature_dim(self) -> int:
        """D of the steps with hypotheses (the largest D when every step has N = 0)."""
        dims = [h.feature_dim for h in self.hypotheses if len(h)]
        return dims[0] if dims else max(h.feature_dim for h in self.hypotheses)


@dataclasses.dataclass(frozen=True, eq=False)
class DemoSet:
    """The episodes of one demo file and its metadata."""

    episodes: list
    scenario_text: str
    seed: int
    code_version: str
    env_meta: dict
    image_size: tuple[int, int]
    env_args: dict
    path: Path

    def __len__(self) -> int:
        return len(self.episodes)

    def __iter__(self) -> Iterator[DemoEpisode]:
        return iter(self.episodes)

    def __getitem__(self, index: int) -> DemoEpisode:
        return self.episodes[index]


# JSON helpers -----------------------------------------------------------------

def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def to_json(value, what: str) -> str:
    try:
        return json.dumps(value, default=_json_default)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} must be JSON serialisable: {e}") from None


def native_attr(value):
    """A value h5py stores as a plain attribute, or None (then it goes as JSON)."""
    if isinstance(value, (str, bool, np.bool_)):
        return value
    if isinstance(value, (int, np.integer)):
        return value if -(2**63) <= int(value) < 2**63 else None
    if isinstance(value, (float, np.floating)):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        try:
            array = np.asarray(value)
        except ValueError:
            return None
        if array.size and array.dtype.kind in "biuf":
            return array
    return None
