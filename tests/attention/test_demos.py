"""Tests for the demo files of drake_objattn.attention (demo_episode, demo_writer,
demo_reader, demo_robomimic: HDF5, robomimic layout)."""

import json
import os

import h5py
import numpy as np
import pytest

from drake_objattn.attention.demo_episode import DEMOS_FORMAT, DemoEpisode
from drake_objattn.attention.demo_reader import read_demos
from drake_objattn.attention.demo_writer import DemoWriter, write_demos
from drake_objattn.perception.hypotheses import ObjectHypotheses

IMAGE_SIZE = (64, 48)  # (W, H)
DIM = 8
META = {"scenario_text": "directives: [mug, cup]\n", "seed": 7, "code_version": "abc123",
        "env_meta": {"camera": "head", "dt": 0.05}}


def _hypotheses(rng, n, dim=DIM):
    if n == 0:
        return ObjectHypotheses.empty(IMAGE_SIZE, dim)
    xy = rng.uniform(0, 30, (n, 2))
    boxes = np.concatenate([xy, xy + rng.uniform(1, 15, (n, 2))], axis=1)
    features = rng.normal(size=(n, dim))
    features /= np.linalg.norm(features, axis=1, keepdims=True)
    return ObjectHypotheses(boxes, rng.uniform(size=n), features, IMAGE_SIZE)


def _episode(seed, counts=(3, 0, 5, 1, 0), *, rgb=False, attrs=None):
    rng = np.random.default_rng(seed)
    t = len(counts)
    mug = rng.uniform(0, 40, (t, 4)).astype(np.float32)
    mug[1] = np.nan
    frames = None
    if rgb:  # smooth images so JPEG error stays small
        yy, xx = np.mgrid[0:IMAGE_SIZE[1], 0:IMAGE_SIZE[0]]
        frames = np.stack([np.stack([(xx * 3 + k * 10) % 256, (yy * 4) % 256,
                                     np.full_like(xx, 100 + k)], axis=-1)
                           for k in range(t)]).astype(np.uint8)
    return DemoEpisode(
        hypotheses=[_hypotheses(rng, n) for n in counts],
        q=rng.normal(size=(t, 7)), v=rng.normal(size=(t, 7)),
        ee_pos=rng.normal(size=(t, 3)), ee_vel=rng.normal(size=(t, 3)),
        actions=rng.normal(size=(t, 7)), next_ee_displacement=rng.normal(size=(t, 3)),
        gt_boxes={"mug": mug, "cup": np.full((t, 4), np.nan, np.float32)},
        rgb=frames,
        attrs=attrs if attrs is not None else {
            "object_names": ["mug", "cup"], "variant": "tall", "seed": seed, "success": True,
            "positions": {"mug": [0.1, 0.2, 0.0]}, "mug_xyz": np.array([0.1, 0.2, 0.3])},
    )


def _assert_episodes_equal(a, b, *, rgb="exact"):
    assert len(a) == len(b)
    for ha, hb in zip(a.hypotheses, b.hypotheses):
        np.testing.assert_array_equal(hb.boxes, ha.boxes)
        np.testing.assert_array_equal(hb.scores, ha.scores)
        np.testing.assert_array_equal(hb.features, ha.features)
        assert hb.features.shape == ha.features.shape
        assert hb.image_size == ha.image_size
    for name in ("q", "v", "ee_pos", "ee_vel", "actions", "next_ee_displacement"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
    assert list(b.gt_boxes) == list(a.gt_boxes)
    for name in a.gt_boxes:
        np.testing.assert_array_equal(b.gt_boxes[name], a.gt_boxes[name])  # NaNs equal
    if a.rgb is None:
        assert b.rgb is None
    elif rgb == "exact":
        np.testing.assert_array_equal(b.rgb, a.rgb)


def _write(path, episodes, **kw):
    return write_demos(path, episodes, **META, **kw)


def test_round_trip_with_varying_and_zero_hypotheses(tmp_path):
    episodes = [_episode(0), _episode(1, counts=(0, 0, 0)), _episode(2, counts=(4,) * 6)]
    path = _write(tmp_path / "demos.hdf5", episodes)
    demos = read_demos(path)
    assert len(demos) == 3
    for a, b in zip(episodes, demos):
        _assert_episodes_equal(a, b)
    assert [len(h) for h in demos[0].hypotheses] == [3, 0, 5, 1, 0]
    assert np.isnan(demos[0].gt_boxes["mug"][1]).all()
    assert demos.scenario_text == META["scenario_text"]
    assert demos.seed == 7 and demos.code_version == "abc123"
    assert demos.env_meta == META["env_meta"]
    assert demos.image_size == IMAGE_SIZE
    assert demos[0].attrs == {"object_names": ["mug", "cup"], "variant": "tall", "seed": 0,
                              "success": True, "positions": {"mug": [0.1, 0.2, 0.0]},
                              "mug_xyz": [0.1, 0.2, 0.3]}


def test_padding_is_zero_and_num_boxes_counts(tmp_path):
    path = _write(tmp_path / "d.hdf5", [_episode(0)])
    with h5py.File(path, "r") as f:
        obs = f["data/demo_0/obs"]
        np.testing.assert_array_equal(obs["num_boxes"][()], [3, 0, 5, 1, 0])
        assert obs["boxes"].shape == (5, 5, 4)
        assert obs["features"].shape == (5, 5, DIM)
        np.testing.assert_array_equal(obs["boxes"][0, 3:], 0)
        np.testing.assert_array_equal(obs["scores"][1], 0)
        np.testing.assert_array_equal(obs["features"][3, 1:], 0)


@pytest.mark.parametrize("codec", ["png", "jpeg"])
def test_rgb_compression_round_trip(tmp_path, codec):
    episode = _episode(3, rgb=True)
    path = _write(tmp_path / "d.hdf5", [episode], rgb_codec=codec, jpeg_quality=95)
    with h5py.File(path, "r") as f:
        ds = f["data/demo_0/obs/rgb"]
        assert ds.shape == (len(episode),) and ds.attrs["codec"] == codec
        assert ds[0].dtype == np.uint8 and ds[0].size < episode.rgb[0].nbytes
    back = read_demos(path)[0]
    assert back.rgb.shape == episode.rgb.shape and back.rgb.dtype == np.uint8
    if codec == "png":
        np.testing.assert_array_equal(back.rgb, episode.rgb)
    else:
        error = np.abs(back.rgb.astype(float) - episode.rgb.astype(float)).mean()
        assert error < 4.0, error
        # channels not swapped: the blue channel is near-constant ~100
        np.testing.assert_allclose(back.rgb[..., 2].mean(), episode.rgb[..., 2].mean(), atol=3)
    assert read_demos(path, load_rgb=False)[0].rgb is None


def test_robomimic_layout(tmp_path):
    path = _write(tmp_path / "d.hdf5", [_episode(0), _episode(1)])
    with h5py.File(path, "r") as f:
        for key in ("data/demo_0/obs/q", "data/demo_0/obs/v", "data/demo_0/obs/ee_pos",
                    "data/demo_0/obs/ee_vel", "data/demo_0/obs/boxes",
                    "data/demo_0/obs/scores", "data/demo_0/obs/features",
                    "data/demo_0/obs/num_boxes", "data/demo_0/obs/gt_boxes/mug",
                    "data/demo_0/actions", "data/demo_0/next_ee_displacement",
                    "data/demo_1/actions"):
            assert key in f, key
        assert f.attrs["format"] == DEMOS_FORMAT
        np.testing.assert_array_equal(f.attrs["image_size"], IMAGE_SIZE)
        assert f["data"].attrs["total"] == 2
        assert f["data/demo_0"].attrs["num_samples"] == 5
        assert f["data/demo_0/actions"].shape == (5, 7)
        assert f["data/demo_0"].attrs["variant"] == "tall"
        assert bool(f["data/demo_0"].attrs["success"]) is True
        env_args = json.loads(f["data"].attrs["env_args"])
    assert env_args["scenario_text"] == META["scenario_text"]
    assert env_args["seed"] == 7 and env_args["code_version"] == "abc123"
    assert env_args["env_meta"] == META["env_meta"]
    assert "env_name" in env_args


class _Explodes:
    def __array__(self, dtype=None, copy=None):
        raise RuntimeError("boom during serialisation")


def test_failed_write_leaves_old_file(tmp_path):
    path = tmp_path / "d.hdf5"
    _write(path, [_episode(0)])
    before = path.read_bytes()
    bad = _episode(1)
    object.__setattr__(bad, "actions", _Explodes())  # fails mid-file, after demo_0
    with pytest.raises(RuntimeError, match="boom"):
        _write(path, [_episode(2), _episode(3), bad])
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["d.hdf5"]  # no temp file left behind
    _assert_episodes_equal(_episode(0), read_demos(path)[0])


def test_demo_writer_incremental_and_crash(tmp_path):
    path = tmp_path / "d.hdf5"
    with DemoWriter(path, **META) as writer:
        for seed in range(3):
            assert writer.add(_episode(seed)) == seed
            assert not path.exists()  # nothing at path until close
    assert len(read_demos(path)) == 3
    with pytest.raises(KeyboardInterrupt):
        with DemoWriter(path, **META) as writer:
            writer.add(_episode(9))
            raise KeyboardInterrupt
    assert len(read_demos(path)) == 3
    assert sorted(os.listdir(tmp_path)) == ["d.hdf5"]


def test_writer_drops_a_failed_episode_and_continues(tmp_path):
    bad = _episode(1)
    object.__setattr__(bad, "actions", _Explodes())
    with DemoWriter(tmp_path / "d.hdf5", **META) as writer:
        writer.add(_episode(0))
        with pytest.raises(RuntimeError):
            writer.add(bad)
        writer.add(_episode(2))
    demos = read_demos(tmp_path / "d.hdf5")
    assert len(demos) == 2
    _assert_episodes_equal(_episode(2), demos[1])


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.hdf5"):
        read_demos(tmp_path / "nope.hdf5")


def test_not_hdf5(tmp_path):
    path = tmp_path / "junk.hdf5"
    path.write_bytes(b"this is not an HDF5 file\n" * 20)
    with pytest.raises(ValueError, match="junk.hdf5"):
        read_demos(path)


def test_truncated_file(tmp_path):
    path = _write(tmp_path / "cut.hdf5", [_episode(0), _episode(1)])
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="cut.hdf5"):
        read_demos(path)


def test_missing_key_is_named(tmp_path):
    path = _write(tmp_path / "d.hdf5", [_episode(k) for k in range(4)])
    with h5py.File(path, "a") as f:
        del f["data/demo_3/obs/features"]
    with pytest.raises(ValueError, match="demo_3/obs/features") as info:
        read_demos(path)
    assert "d.hdf5" in str(info.value)


def test_inconsistent_length_is_named(tmp_path):
    path = _write(tmp_path / "d.hdf5", [_episode(0), _episode(1)])
    with h5py.File(path, "a") as f:
        del f["data/demo_1/obs/q"]
        f["data/demo_1/obs/q"] = np.zeros((4, 7))
    with pytest.raises(ValueError, match=r"demo_1/obs/q has shape \(4, 7\)"):
        read_demos(path)


def test_wrong_format_tag(tmp_path):
    path = _write(tmp_path / "d.hdf5", [_episode(0)])
    with h5py.File(path, "a") as f:
        f.attrs["format"] = "something/else"
    with pytest.raises(ValueError, match="format"):
        read_demos(path)


def test_zero_episodes(tmp_path):
    path = tmp_path / "d.hdf5"
    with pytest.raises(ValueError, match="no episodes"):
        _write(path, [])
    assert not path.exists() and os.listdir(tmp_path) == []
    with h5py.File(path, "w") as f:  # a file with the right tag but no demos
        f.attrs["format"] = DEMOS_FORMAT
        f.attrs["image_size"] = IMAGE_SIZE
        data = f.create_group("data")
        data.attrs["total"] = 0
        data.attrs["env_args"] = json.dumps({})
    with pytest.raises(ValueError, match="zero episodes"):
        read_demos(path)


def test_episode_validation():
    good = _episode(0)
    with pytest.raises(ValueError, match="actions"):
        DemoEpisode(**{**good.__dict__, "actions": np.zeros((4, 7))})
    with pytest.raises(ValueError, match="reserved"):
        DemoEpisode(**{**good.__dict__, "attrs": {"num_samples": 1}})
    with pytest.raises(ValueError, match="JSON"):
        DemoEpisode(**{**good.__dict__, "attrs": {"x": object()}})
    with pytest.raises(ValueError, match="at least one step"):
        DemoEpisode([], *(np.zeros((0, 7)),) * 2, *(np.zeros((0, 3)),) * 2,
                    np.zeros((0, 7)), np.zeros((0, 3)))


def test_a_robomimic_style_reader_finds_rewards_dones_and_filter_keys(tmp_path):
    """Read as robomimic's SequenceDataset does, with h5py alone: the demos
    named by a filter key, each demo's num_samples, actions, rewards, dones
    and obs/ of that length; data's total and env_args (JSON)."""
    episodes = [_episode(k, attrs={"success": k != 3}) for k in range(12)]
    path = _write(tmp_path / "d.hdf5", episodes)
    with h5py.File(path, "r") as f:
        data = f["data"]
        assert data.attrs["total"] == 12
        assert isinstance(json.loads(data.attrs["env_args"]), dict)
        train = [name.decode() for name in f["mask/train"][:]]
        valid = [name.decode() for name in f["mask/valid"][:]]
        assert f["mask/train"].dtype.kind == "S"
        assert valid == ["demo_9"] and len(train) == 11 and not set(train) & set(valid)
        assert sorted(train + valid, key=lambda n: int(n[5:])) == [f"demo_{k}" for k in range(12)]
        for name in train + valid:
            demo = data[name]
            t = int(demo.attrs["num_samples"])
            assert demo["actions"].shape == (t, 7)
            rewards, dones = demo["rewards"][:], demo["dones"][:]
            assert rewards.shape == dones.shape == (t,)
            assert dones.tolist() == [0] * (t - 1) + [1]
            success = name != "demo_3"
            assert rewards.tolist() == [0.0] * (t - 1) + [1.0 if success else 0.0]
            for key in ("q", "v", "ee_pos", "ee_vel", "boxes", "scores", "num_boxes"):
                assert demo["obs"][key].shape[0] == t, key


@pytest.mark.parametrize("count, valid", [(1, []), (2, ["demo_1"]), (9, ["demo_8"]),
                                          (25, ["demo_9", "demo_19"])])
def test_the_documented_train_valid_split(count, valid):
    from drake_objattn.attention.demo_robomimic import train_valid_split

    train, got = train_valid_split(count)
    assert got == valid and len(train) + len(got) == count


def test_a_file_without_rewards_dones_or_masks_still_loads(tmp_path):
    path = _write(tmp_path / "d.hdf5", [_episode(0), _episode(1)])
    with h5py.File(path, "a") as f:  # as written before these keys existed
        del f["mask"]
        for k in (0, 1):
            del f[f"data/demo_{k}/rewards"], f[f"data/demo_{k}/dones"]
    back = read_demos(path)
    assert len(back) == 2 and back[0].num_steps == 5
