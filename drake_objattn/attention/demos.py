"""Demonstrations on disk: one HDF5 file per dataset, in robomimic's layout.

One file holds K demonstrations recorded at the control rate (20 Hz)::

    /                              attrs: format, image_size, control_rate_hz
    data/                          attrs: total (K), env_args (JSON string)
      demo_0/                      attrs: num_samples (T), attrs_json, episode attrs
        actions                    (T, 7) float64 joint torques
        next_ee_displacement       (T, 3) float64
        obs/
          q, v                     (T, 7) float64
          ee_pos, ee_vel           (T, 3) float64
          boxes                    (T, Nmax, 4) float32 pixel xyxy, zero padded
          scores                   (T, Nmax) float32, zero padded
          features                 (T, Nmax, D) float32, zero padded
          num_boxes                (T,) int32, the real N of each step
          gt_boxes/<name>          (T, 4) float32, NaN rows when not visible
          rgb                      (T,) variable-length uint8: PNG/JPEG bytes
        rewards                    (T,) float64: 0, and 1 at the last step of a
                                   successful episode (attrs success true)
        dones                      (T,) int64: 1 at the last step, else 0
      demo_1/ ...
    mask/                          robomimic's filter keys: demo names as bytes
      train, valid                 valid: every tenth demo (demo_9, demo_19, ...)
                                   or, with fewer than ten, the last one (none
                                   for a single demo); train: the others

Rewards are sparse (robomimic's convention for its sparse-reward datasets):
the demonstrations are the expert's, judged once at their end by the
task's success check (tasks/collect_demos.py records attrs["success"]); an
episode without that attr has zero rewards. The frames, when recorded, are
encoded (obs/rgb): a reader that wants robomimic's (T, H, W, 3) image
arrays decodes them (cv2.imdecode); the raw arrays are not stored twice.

`env_args` is the JSON robomimic users look for: scenario text, seed, code
version and the caller's env_meta. The episode attrs are mirrored onto the
demo group for browsing (h5ls, robomimic scripts); `attrs_json` holds the
exact dict that `read_demos` returns (numpy values come back as lists).

Files are written atomically: episodes stream into a temp file in the same
directory, which is fsynced and renamed over `path` only once complete, so a
crash mid-collection leaves the previous file (if any) intact. A hard kill
may leave a `.<name>.*.tmp` file beside it, never a half-written `path`.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import h5py
import numpy as np

from drake_objattn.perception.hypotheses import ObjectHypotheses

DEMOS_FORMAT = "drake_objattn.demos/1"
CONTROL_RATE_HZ = 20.0
NUM_JOINTS = 7
RGB_CODECS = ("png", "jpeg")
_RESERVED_ATTRS = ("num_samples", "attrs_json")
_GZIP = {"compression": "gzip", "compression_opts": 4}


# Episode ----------------------------------------------------------------------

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
            if key in _RESERVED_ATTRS:
                raise ValueError(f"attrs key {key!r} is reserved by the demo file format")
        _to_json(attrs, "episode attrs")  # fail early, not mid-write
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


def _to_json(value, what: str) -> str:
    try:
        return json.dumps(value, default=_json_default)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} must be JSON serialisable: {e}") from None


def _native_attr(value):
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


# Writing ----------------------------------------------------------------------

def _encode_frame(frame: np.ndarray, codec: str, jpeg_quality: int) -> np.ndarray:
    bgr = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2BGR)
    if codec == "png":
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    else:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    if not ok:
        raise ValueError(f"cv2 could not encode a {frame.shape} frame as {codec}")
    return np.asarray(buf, dtype=np.uint8).reshape(-1)


def _dataset(group: h5py.Group, name: str, data: np.ndarray) -> h5py.Dataset:
    options = _GZIP if data.size else {}
    return group.create_dataset(name, data=data, **options)


def _write_episode(group: h5py.Group, ep: DemoEpisode, codec: str, jpeg_quality: int) -> None:
    t = ep.num_steps
    group.attrs["num_samples"] = t
    group.attrs["attrs_json"] = _to_json(ep.attrs, "episode attrs")
    for key, value in ep.attrs.items():
        native = _native_attr(value)
        group.attrs[key] = native if native is not None else _to_json(value, f"attrs[{key!r}]")
    _dataset(group, "actions", np.asarray(ep.actions, dtype=np.float64))
    _dataset(group, "next_ee_displacement", np.asarray(ep.next_ee_displacement, np.float64))
    obs = group.create_group("obs", track_order=True)
    for name in ("q", "v", "ee_pos", "ee_vel"):
        _dataset(obs, name, np.asarray(getattr(ep, name), dtype=np.float64))
    counts = np.array([len(h) for h in ep.hypotheses], dtype=np.int32)
    n_max, dim = int(counts.max(initial=0)), ep.feature_dim
    boxes = np.zeros((t, n_max, 4), np.float32)
    scores = np.zeros((t, n_max), np.float32)
    features = np.zeros((t, n_max, dim), np.float32)
    for i, h in enumerate(ep.hypotheses):
        n = len(h)
        if n:
            boxes[i, :n], scores[i, :n], features[i, :n] = h.boxes, h.scores, h.features
    _dataset(obs, "boxes", boxes)
    _dataset(obs, "scores", scores)
    _dataset(obs, "features", features)
    _dataset(obs, "num_boxes", counts)
    rewards = np.zeros(t, np.float64)
    rewards[-1] = 1.0 if ep.attrs.get("success") is True else 0.0
    dones = np.zeros(t, np.int64)
    dones[-1] = 1
    _dataset(group, "rewards", rewards)
    _dataset(group, "dones", dones)
    gt = obs.create_group("gt_boxes", track_order=True)
    for name, value in ep.gt_boxes.items():
        _dataset(gt, name, np.asarray(value, dtype=np.float32))
    if ep.rgb is not None:
        rgb = obs.create_dataset("rgb", shape=(t,), dtype=h5py.vlen_dtype(np.uint8))
        rgb.attrs["codec"] = codec
        rgb.attrs["shape"] = np.array(ep.rgb.shape[1:], dtype=np.int64)
        rgb.attrs["channel_order"] = "RGB"
        for i in range(t):
            rgb[i] = _encode_frame(ep.rgb[i], codec, jpeg_quality)


def train_valid_split(count: int) -> tuple[list[str], list[str]]:
    """(train, valid) demo names of a file of `count` demos (mask/ filter
    keys): valid is every tenth demo (demo_9, demo_19, ...), or the last one
    when there are fewer than ten (none for a single demo)."""
    names = [f"demo_{k}" for k in range(count)]
    valid = names[9::10] if count >= 10 else names[-1:] if count > 1 else []
    return [n for n in names if n not in valid], valid


def _write_masks(file: h5py.File, count: int) -> None:
    mask = file.create_group("mask")
    for key, names in zip(("train", "valid"), train_valid_split(count)):
        mask.create_dataset(key, data=np.array(names, dtype="S"))


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class DemoWriter:
    """Streams episodes into a temp file beside `path`; `close()` (or leaving
    the `with` block normally) fsyncs it and renames it over `path`. Leaving
    the block by an exception, or `abort()`, deletes the temp file and leaves
    any previous `path` untouched.

        with DemoWriter(path, scenario_text=..., seed=0, code_version=..., env_meta={}) as w:
            for ...:
                w.add(episode)

    An episode whose serialisation fails is removed again before `add`
    re-raises, so the writer stays usable if the caller catches the error.
    """

    def __init__(self, path: str | os.PathLike, *, scenario_text: str, seed: int,
                 code_version: str, env_meta: dict, rgb_codec: str = "png",
                 jpeg_quality: int = 95):
        if rgb_codec not in RGB_CODECS:
            raise ValueError(f"rgb_codec {rgb_codec!r} is not one of {RGB_CODECS}")
        if not 0 <= int(jpeg_quality) <= 100:
            raise ValueError(f"jpeg_quality {jpeg_quality} is not in [0, 100]")
        self.path = Path(path)
        self._codec, self._jpeg_quality = rgb_codec, int(jpeg_quality)
        self._env_args = _to_json({
            "env_name": "drake_objattn",
            "type": "drake_objattn",
            "scenario_text": str(scenario_text),
            "seed": int(seed),
            "code_version": str(code_version),
            "env_meta": dict(env_meta),
            "env_kwargs": {},
        }, "env_meta")
        self._image_size: tuple[int, int] | None = None
        self._count = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.",
                                   suffix=".tmp")
        os.close(fd)
        self._tmp = Path(tmp)
        try:
            self._file = h5py.File(self._tmp, "w", track_order=True)
            self._data = self._file.create_group("data")
        except BaseException:
            self._tmp.unlink(missing_ok=True)
            raise

    def __enter__(self) -> DemoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __len__(self) -> int:
        return self._count

    @property
    def closed(self) -> bool:
        return self._file is None

    def add(self, episode: DemoEpisode) -> int:
        """Writes `episode` as data/demo_<k> and returns k."""
        if self._file is None:
            raise ValueError(f"DemoWriter for {self.path} is closed")
        if not isinstance(episode, DemoEpisode):
            raise TypeError(f"expected a DemoEpisode, got {type(episode).__name__}")
        size = episode.image_size
        if self._image_size is not None and size != self._image_size:
            raise ValueError(f"episode image size {size} differs from the dataset's "
                             f"{self._image_size}")
        name = f"demo_{self._count}"
        group = self._data.create_group(name, track_order=True)
        try:
            _write_episode(group, episode, self._codec, self._jpeg_quality)
        except BaseException:
            del self._data[name]
            raise
        self._image_size = size
        self._count += 1
        return self._count - 1

    def close(self) -> Path:
        """Finishes the file and renames it over `path`. Zero episodes is an
        error (the temp file is deleted and `path` is left alone)."""
        if self._file is None:
            raise ValueError(f"DemoWriter for {self.path} is closed")
        if self._count == 0:
            self.abort()
            raise ValueError(f"no episodes to write to {self.path}")
        try:
            self._file.attrs["format"] = DEMOS_FORMAT
            self._file.attrs["image_size"] = np.array(self._image_size, dtype=np.int64)
            self._file.attrs["control_rate_hz"] = CONTROL_RATE_HZ
            self._data.attrs["total"] = self._count
            self._data.attrs["env_args"] = self._env_args
            _write_masks(self._file, self._count)
            self._file.close()
            self._file = None
            with open(self._tmp, "rb+") as f:
                os.fsync(f.fileno())
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self._tmp, 0o666 & ~umask)  # mkstemp makes 0600
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        _fsync_dir(self.path.parent)
        return self.path

    def abort(self) -> None:
        """Drops everything written so far; `path` is untouched."""
        if self._file is not None:
            try:
                self._file.close()
            except Exception:
                pass
            self._file = None
        self._tmp.unlink(missing_ok=True)

    def __del__(self):
        if getattr(self, "_file", None) is not None:
            self.abort()


def write_demos(path: str | os.PathLike, episodes: Iterable[DemoEpisode], *,
                scenario_text: str, seed: int, code_version: str, env_meta: dict,
                rgb_codec: str = "png", jpeg_quality: int = 95) -> Path:
    """Writes all `episodes` to `path` atomically (see DemoWriter)."""
    with DemoWriter(path, scenario_text=scenario_text, seed=seed, code_version=code_version,
                    env_meta=env_meta, rgb_codec=rgb_codec, jpeg_quality=jpeg_quality) as writer:
        for episode in episodes:
            writer.add(episode)
    return writer.path


# Reading ----------------------------------------------------------------------

class _Invalid(ValueError):
    pass


def _get(group: h5py.Group, key: str, where: str, kind=h5py.Dataset):
    if key not in group:
        raise _Invalid(f"missing {where}/{key}")
    item = group[key]
    if not isinstance(item, kind):
        raise _Invalid(f"{where}/{key} is not a {'group' if kind is h5py.Group else 'dataset'}")
    return item


def _read(group: h5py.Group, key: str, where: str, shape: tuple) -> np.ndarray:
    ds = _get(group, key, where)
    if ds.shape != shape:
        raise _Invalid(f"{where}/{key} has shape {ds.shape}, expected {shape}")
    return ds[()]


def _decode_frame(buf: np.ndarray, codec: str, shape: tuple, where: str) -> np.ndarray:
    bgr = cv2.imdecode(np.asarray(buf, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise _Invalid(f"{where} is not a decodable {codec} image")
    if bgr.shape != shape:
        raise _Invalid(f"{where} decodes to shape {bgr.shape}, expected {shape}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _read_episode(group: h5py.Group, where: str, image_size: tuple[int, int],
                  load_rgb: bool) -> DemoEpisode:
    if "num_samples" not in group.attrs:
        raise _Invalid(f"missing {where}.attrs['num_samples']")
    try:
        t = int(group.attrs["num_samples"])
    except (TypeError, ValueError):
        t = 0
    if t < 1:
        raise _Invalid(f"{where}.attrs['num_samples'] is {t}")
    actions = _read(group, "actions", where, (t, NUM_JOINTS))
    next_disp = _read(group, "next_ee_displacement", where, (t, 3))
    obs_where = f"{where}/obs"
    obs = _get(group, "obs", where, h5py.Group)
    state = {name: _read(obs, name, obs_where, (t, width))
             for name, width in (("q", NUM_JOINTS), ("v", NUM_JOINTS),
                                 ("ee_pos", 3), ("ee_vel", 3))}
    counts = _read(obs, "num_boxes", obs_where, (t,))
    boxes_ds = _get(obs, "boxes", obs_where)
    if boxes_ds.ndim != 3 or boxes_ds.shape[0] != t or boxes_ds.shape[2] != 4:
        raise _Invalid(f"{obs_where}/boxes has shape {boxes_ds.shape}, expected ({t}, N, 4)")
    n_max = boxes_ds.shape[1]
    boxes = boxes_ds[()]
    scores = _read(obs, "scores", obs_where, (t, n_max))
    features_ds = _get(obs, "features", obs_where)
    if features_ds.ndim != 3 or features_ds.shape[:2] != (t, n_max):
        raise _Invalid(f"{obs_where}/features has shape {features_ds.shape}, "
                       f"expected ({t}, {n_max}, D)")
    features = features_ds[()]
    if counts.dtype.kind not in "iu" or np.any(counts < 0) or np.any(counts > n_max):
        raise _Invalid(f"{obs_where}/num_boxes must be integers in [0, {n_max}]")
    hypotheses = []
    for i, n in enumerate(counts.tolist()):
        try:
            hypotheses.append(ObjectHypotheses(boxes[i, :n], scores[i, :n], features[i, :n],
                                               image_size))
        except ValueError as e:
            raise _Invalid(f"{obs_where} step {i}: {e}") from None
    gt_group = _get(obs, "gt_boxes", obs_where, h5py.Group)
    gt_boxes = {name: _read(gt_group, name, f"{obs_where}/gt_boxes", (t, 4))
                for name in gt_group}
    rgb = None
    if "rgb" in obs and load_rgb:
        ds = _get(obs, "rgb", obs_where)
        if ds.shape != (t,):
            raise _Invalid(f"{obs_where}/rgb has shape {ds.shape}, expected ({t},)")
        codec = str(ds.attrs.get("codec", ""))
        shape = tuple(int(s) for s in ds.attrs.get("shape", ()))
        if codec not in RGB_CODECS or len(shape) != 3:
            raise _Invalid(f"{obs_where}/rgb has bad codec/shape attrs ({codec!r}, {shape})")
        rgb = np.stack([_decode_frame(ds[i], codec, shape, f"{obs_where}/rgb[{i}]")
                        for i in range(t)])
    if "attrs_json" in group.attrs:
        try:
            attrs = json.loads(group.attrs["attrs_json"])
        except (TypeError, ValueError) as e:
            raise _Invalid(f"{where}.attrs['attrs_json'] is not JSON: {e}") from None
    else:  # tolerate files written by other tools: take the plain attrs
        attrs = {k: (v.item() if isinstance(v, np.generic) else v)
                 for k, v in group.attrs.items() if k not in _RESERVED_ATTRS}
    try:
        return DemoEpisode(hypotheses=hypotheses, actions=actions, next_ee_displacement=next_disp,
                           gt_boxes=gt_boxes, rgb=rgb, attrs=attrs, **state)
    except (TypeError, ValueError) as e:
        raise _Invalid(f"{where}: {e}") from None


def read_demos(path: str | os.PathLike, *, load_rgb: bool = True) -> DemoSet:
    """Loads and validates a demo file. A missing file raises FileNotFoundError;
    a file that is not HDF5, truncated, of another format, missing a key or
    with inconsistent shapes raises ValueError naming the file and the key.
    `load_rgb=False` skips decoding the frames (episodes get rgb=None)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"demo file not found: {path}")
    try:
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format")
            if isinstance(fmt, bytes):
                fmt = fmt.decode()
            if fmt != DEMOS_FORMAT:
                raise _Invalid(f"format {fmt!r} is not {DEMOS_FORMAT!r}")
            size = np.asarray(f.attrs.get("image_size", ()))
            if size.shape != (2,) or np.any(size <= 0):
                raise _Invalid(f"attrs['image_size'] is {size.tolist()!r}, expected (W, H)")
            image_size = (int(size[0]), int(size[1]))
            data = _get(f, "data", "", h5py.Group)
            try:
                env_args = json.loads(data.attrs["env_args"])
                total = int(data.attrs["total"])
            except KeyError as e:
                raise _Invalid(f"missing data.attrs[{e}]") from None
            except (TypeError, ValueError) as e:
                raise _Invalid(f"data.attrs['env_args'] is not JSON: {e}") from None
            if not isinstance(env_args, dict):
                raise _Invalid("data.attrs['env_args'] is not a JSON object")
            if total == 0 or len(data) == 0:
                raise _Invalid("holds zero episodes")
            expected = {f"demo_{k}" for k in range(total)}
            if set(data) != expected:
                missing = sorted(expected - set(data), key=lambda s: int(s.split("_")[-1]))
                extra = sorted(set(data) - expected)
                raise _Invalid(f"data.attrs['total'] is {total} but data holds "
                               f"{len(data)} groups (missing {missing}, unexpected {extra})")
            episodes = [_read_episode(_get(data, f"demo_{k}", "data", h5py.Group),
                                      f"demo_{k}", image_size, load_rgb)
                        for k in range(total)]
    except _Invalid as e:
        raise ValueError(f"demo file {path}: {e}") from None
    except (OSError, KeyError, RuntimeError) as e:  # not HDF5, truncated, corrupt
        raise ValueError(f"demo file {path} is not a readable HDF5 demo file: {e}") from None
    return DemoSet(
        episodes=episodes,
        scenario_text=str(env_args.get("scenario_text", "")),
        seed=int(env_args.get("seed", 0)),
        code_version=str(env_args.get("code_version", "")),
        env_meta=dict(env_args.get("env_meta", {})),
        image_size=image_size,
        env_args=env_args,
        path=path,
    )
