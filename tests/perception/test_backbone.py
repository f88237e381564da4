"""Tests for drake_objattn.perception.backbone (EfficientNet-Lite0, torch only)."""

import numpy as np
import pytest
import torch

skimage_data = pytest.importorskip("skimage.data")

from drake_objattn.perception.backbone import (  # noqa: E402
    HEAD_CHANNELS,
    IMAGENET_CAT_CLASSES,
    IMAGENET_MUG_CLASSES,
    classify,
    default_weights_path,
    load_efficientnet_lite0,
    preprocess_rgb,
)
from drake_objattn.perception.backbone_stages import (  # noqa: E402
    FEATURE_STAGE_INFO,
    feature_stages,
)


@pytest.fixture(scope="module")
def model():
    return load_efficientnet_lite0()


# (a) real photos ------------------------------------------------------------

def test_coffee_is_classified_as_cup(model):
    top = classify(model, skimage_data.coffee(), topk=5)
    assert len(top) == 5
    probs = [p for _, p in top]
    assert probs == sorted(probs, reverse=True)
    assert top[0][0] in IMAGENET_MUG_CLASSES, top
    assert any(c in IMAGENET_MUG_CLASSES for c, _ in top), top


def test_chelsea_is_classified_as_cat(model):
    top = classify(model, skimage_data.chelsea(), topk=5)
    assert top[0][0] in IMAGENET_CAT_CLASSES, top
    assert set(IMAGENET_CAT_CLASSES) == set(range(281, 286))


# (b) feature stage shapes ---------------------------------------------------

def test_feature_stage_shapes_240x320(model):
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, size=(240, 320, 3), dtype=np.uint8)
    x = preprocess_rgb(img)
    assert x.shape == (1, 3, 240, 320) and x.dtype == torch.float32
    with torch.inference_mode():
        feats = feature_stages(model, x)
        ref = model.extract_features(x)
    expected = {
        2: (1, 16, 120, 160),
        4: (1, 24, 60, 80),
        8: (1, 40, 30, 40),
        16: (1, 112, 15, 20),
        32: (1, 320, 8, 10),  # ceil(240/32) = 8: needs dynamic "SAME" padding
        "head": (1, HEAD_CHANNELS, 8, 10),
    }
    assert {k: tuple(v.shape) for k, v in feats.items()} == expected
    for k, (c, s) in FEATURE_STAGE_INFO.items():
        assert feats[k].shape[1] == c
        assert feats[k].shape[2] == -(-240 // s)
    torch.testing.assert_close(feats["head"], ref, rtol=0, atol=0)


def test_preprocess_batch_and_values():
    img = np.array([[[0, 127, 255]]], dtype=np.uint8)
    x = preprocess_rgb(np.stack([img, img]))
    assert x.shape == (2, 3, 1, 1)
    torch.testing.assert_close(
        x[0, :, 0, 0], torch.tensor([-127 / 128, 0.0, 128 / 128], dtype=torch.float32)
    )
    # non-contiguous (BGR->RGB view) input is accepted
    bgr = np.zeros((4, 5, 3), np.uint8)
    bgr[..., 0] = 255
    y = preprocess_rgb(bgr[..., ::-1])
    torch.testing.assert_close(y[0, 2], torch.full((4, 5), 1.0))


# (c) bad inputs -------------------------------------------------------------

def test_bad_inputs_raise_clear_errors(model):
    with pytest.raises(TypeError, match="float32"):
        preprocess_rgb(np.zeros((8, 8, 3), np.float32))
    with pytest.raises(ValueError, match="2 channels"):
        preprocess_rgb(np.zeros((8, 8, 2), np.uint8))
    with pytest.raises(ValueError, match=r"empty.*\(0, 0, 3\)"):
        preprocess_rgb(np.zeros((0, 0, 3), np.uint8))
    with pytest.raises(ValueError, match="ndim 2"):
        preprocess_rgb(np.zeros((8, 8), np.uint8))
    with pytest.raises(ValueError, match="ndim 5"):
        preprocess_rgb(np.zeros((1, 1, 8, 8, 3), np.uint8))
    with pytest.raises(TypeError, match="list"):
        preprocess_rgb([[[0, 0, 0]]])
    # classify validates too, before cv2 sees the data
    with pytest.raises(TypeError, match="float64"):
        classify(model, np.zeros((8, 8, 3)))
    with pytest.raises(ValueError, match="empty"):
        classify(model, np.zeros((0, 0, 3), np.uint8))
    with pytest.raises(ValueError, match="single"):
        classify(model, np.zeros((2, 8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="topk"):
        classify(model, np.zeros((8, 8, 3), np.uint8), topk=0)


# (d) weights files ----------------------------------------------------------

def test_missing_weights_file(tmp_path):
    missing = tmp_path / "nope.pth"
    with pytest.raises(FileNotFoundError, match="nope.pth"):
        load_efficientnet_lite0(missing)


def test_junk_weights_file(tmp_path):
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"\x00this is not a checkpoint\xff" * 50)
    with pytest.raises(ValueError, match="junk.pth.*could not be read"):
        load_efficientnet_lite0(junk)


def test_truncated_and_empty_weights_file(tmp_path):
    data = open(default_weights_path(), "rb").read()
    trunc = tmp_path / "trunc.pth"
    trunc.write_bytes(data[: len(data) // 3])
    with pytest.raises(ValueError, match="trunc.pth"):
        load_efficientnet_lite0(trunc)
    empty = tmp_path / "empty.pth"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="empty.pth.*empty"):
        load_efficientnet_lite0(empty)


def test_not_a_state_dict_or_wrong_keys(tmp_path, model):
    lst = tmp_path / "list.pth"
    torch.save([torch.zeros(1)], lst)
    with pytest.raises(ValueError, match="list.pth.*does not contain a state dict"):
        load_efficientnet_lite0(lst)

    sd = {k: v.clone() for k, v in model.state_dict().items()}
    sd["bogus.weight"] = sd.pop("_fc.weight")
    wrong = tmp_path / "wrongkeys.pth"
    torch.save(sd, wrong)
    with pytest.raises(ValueError, match=r"wrongkeys.pth.*wrong keys.*_fc\.weight"):
        load_efficientnet_lite0(wrong)

    sd = {k: v.clone() for k, v in model.state_dict().items()}
    sd["_fc.bias"] = torch.zeros(10)
    shape = tmp_path / "shape.pth"
    torch.save(sd, shape)
    with pytest.raises(ValueError, match=r"shape.pth.*wrong shape.*_fc\.bias"):
        load_efficientnet_lite0(shape)


# (e) determinism --------------------------------------------------------------

def test_two_loads_identical_outputs(model):
    other = load_efficientnet_lite0(default_weights_path())
    assert not other.training
    x = preprocess_rgb(skimage_data.coffee()[::4, ::4].copy())
    with torch.inference_mode():
        a, b = model(x), other(x)
        a2 = model(x)
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    torch.testing.assert_close(a, a2, rtol=0, atol=0)
    assert a.shape == (1, 1000)
