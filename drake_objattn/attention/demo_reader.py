"""Reading a demo file (the layout is in demo_writer.py) back into a
`DemoSet`, validating it on the way: a file that is not HDF5, truncated, of
another format, missing a key or with inconsistent shapes raises one
ValueError naming the file and the key.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import h5py
import numpy as np

from drake_objattn.attention.demo_episode import (
    DEMOS_FORMAT,
    NUM_JOINTS,
    RESERVED_ATTRS,
    RGB_CODECS,
    DemoEpisode,
    DemoSet,
)
from drake_objattn.perception.hypotheses import ObjectHypotheses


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
                 for k, v in group.attrs.items() if k not in RESERVED_ATTRS}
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
