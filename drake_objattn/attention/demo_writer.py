"""Writing demonstrations to disk: one HDF5 file per dataset, in robomimic's
layout (demo_reader.py reads it back, demo_episode.py holds the episode).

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

Rewards, dones and the mask/ filter keys follow robomimic's conventions
(demo_robomimic.py). The frames, when recorded, are encoded (obs/rgb): a
reader that wants robomimic's (T, H, W, 3) image arrays decodes them
(cv2.imdecode); the raw arrays are not stored twice.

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

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

import cv2
import h5py
import numpy as np

from drake_objattn.attention.demo_episode import (
    CONTROL_RATE_HZ,
    DEMOS_FORMAT,
    RGB_CODECS,
    DemoEpisode,
    native_attr,
    to_json,
)
from drake_objattn.attention.demo_robomimic import last_step_dones, sparse_rewards, write_masks

_GZIP = {"compression": "gzip", "compression_opts": 4}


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
    group.attrs["attrs_json"] = to_json(ep.attrs, "episode attrs")
    for key, value in ep.attrs.items():
        native = native_attr(value)
        group.attrs[key] = native if native is not None else to_json(value, f"attrs[{key!r}]")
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
    _dataset(group, "rewards", sparse_rewards(t, ep.attrs))
    _dataset(group, "dones", last_step_dones(t))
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
        self._env_args = to_json({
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
            write_masks(self._file, self._count)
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
