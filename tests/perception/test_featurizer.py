"""Tests for drake_objattn.perception.featurizer (torch only)."""

import numpy as np
import pytest
import torch

from drake_objattn.perception.backbone import load_efficientnet_lite0, preprocess_rgb
from drake_objattn.perception.backbone_stages import FEATURE_STAGE_INFO, feature_stages
from drake_objattn.perception.box_pooling import grow_box, roi_mean_pool
from drake_objattn.perception.featurizer import FeatureExtractor
from drake_objattn.perception.featurizer_config import FeaturizerConfig
from drake_objattn.perception.hypotheses import ObjectHypotheses


@pytest.fixture(scope="module")
def model():
    torch.set_num_threads(1)
    return load_efficientnet_lite0()


@pytest.fixture(scope="module")
def coffee():
    cv2 = pytest.importorskip("cv2")
    data = pytest.importorskip("skimage.data")
    return cv2.resize(data.coffee(), (320, 240), interpolation=cv2.INTER_AREA)


# Boxes around the cup, saucer, spoon and background of the coffee photo.
COFFEE_BOXES = np.array([[60, 20, 250, 200], [20, 150, 300, 240], [150, 60, 260, 160],
                         [0, 0, 120, 90], [200, 0, 320, 100]], np.float32)


def brute_force_pool(fmap: np.ndarray, boxes: np.ndarray, stride: int, sub: int) -> np.ndarray:
    """Nearest-upsample the map to 1/sub pixel resolution, average over each box."""
    up = np.repeat(np.repeat(fmap, stride * sub, axis=1), stride * sub, axis=2)
    out = []
    for x1, y1, x2, y2 in boxes:
        a = up[:, int(round(y1 * sub)):int(round(y2 * sub)), int(round(x1 * sub)):int(round(x2 * sub))]
        out.append(a.mean(axis=(1, 2)))
    return np.stack(out)


# roi_mean_pool -----------------------------------------------------------------

@pytest.mark.parametrize("stride", [1, 4, 16])
def test_roi_mean_pool_matches_brute_force(stride):
    rng = np.random.default_rng(stride)
    c, h, w = 5, 4, 6
    fmap = rng.normal(size=(c, h, w)).astype(np.float32)
    sub = 2  # box corners on a half-pixel grid
    xs = rng.integers(0, w * stride * sub + 1, size=(40, 2)) / sub
    ys = rng.integers(0, h * stride * sub + 1, size=(40, 2)) / sub
    boxes = np.stack([xs.min(1), ys.min(1), xs.max(1), ys.max(1)], axis=1)
    boxes = boxes[(boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])]
    boxes = np.concatenate([boxes, [[0, 0, w * stride, h * stride], [0.5, 0.5, 1.0, 1.5]]])
    got = roi_mean_pool(fmap, boxes, stride)
    assert isinstance(got, np.ndarray) and got.dtype == np.float32
    np.testing.assert_allclose(got, brute_force_pool(fmap, boxes, stride, sub),
                               rtol=1e-5, atol=1e-5)
    got_t = roi_mean_pool(torch.from_numpy(fmap)[None], boxes, stride)
    assert isinstance(got_t, torch.Tensor)
    np.testing.assert_allclose(got_t.numpy(), got, rtol=1e-6, atol=1e-6)


def test_roi_mean_pool_small_box_gets_its_cell():
    fmap = np.arange(2 * 3 * 4, dtype=np.float32).reshape(2, 3, 4)
    # A 2x2-px box inside cell (1, 2) of a stride-16 map.
    got = roi_mean_pool(fmap, [[35, 20, 37, 22]], 16)
    np.testing.assert_allclose(got[0], fmap[:, 1, 2])
    # Straddling cells (0, 0) and (0, 1) equally.
    got = roi_mean_pool(fmap, [[15, 2, 17, 4]], 16)
    np.testing.assert_allclose(got[0], 0.5 * (fmap[:, 0, 0] + fmap[:, 0, 1]))
    assert roi_mean_pool(fmap, np.zeros((0, 4)), 16).shape == (0, 2)


def test_roi_mean_pool_bad_inputs():
    fmap = np.zeros((2, 3, 4), np.float32)
    with pytest.raises(ValueError, match=r"boxes\[1\].*degenerate"):
        roi_mean_pool(fmap, [[0, 0, 5, 5], [3, 3, 3, 8]], 16)
    with pytest.raises(ValueError, match=r"boxes\[0\].*out of bounds.*64x48"):
        roi_mean_pool(fmap, [[0, 0, 65, 5]], 16)
    with pytest.raises(ValueError, match="shape"):
        roi_mean_pool(np.zeros((3, 4), np.float32), [[0, 0, 1, 1]], 16)
    with pytest.raises(ValueError, match="stride"):
        roi_mean_pool(fmap, [[0, 0, 1, 1]], 0)
    with pytest.raises(TypeError, match="floating"):
        roi_mean_pool(np.zeros((2, 3, 4), np.int64), [[0, 0, 1, 1]], 16)


def test_grow_box():
    assert grow_box([10, 10, 12, 12], 28, 320, 240) == (-3 + 3, 0, 28, 28)
    assert grow_box([100, 50, 200, 60], 28, 320, 240) == (100, 41, 200, 69)
    assert grow_box([310, 230, 320, 240], 28, 320, 240) == (292, 212, 320, 240)
    assert grow_box([0, 0, 5, 5], 28, 20, 10) == (0, 0, 20, 10)  # image smaller than 28


# backbone early exit / resume ----------------------------------------------------

def test_feature_stages_early_exit_and_resume(model):
    x = preprocess_rgb(np.random.default_rng(0).integers(0, 256, (64, 96, 3), np.uint8))
    with torch.inference_mode():
        full = feature_stages(model, x)
        s16 = feature_stages(model, x, stages=(16,))
        rest = feature_stages(model, s16[16], stages=(32, "head"), from_stage=16)
    assert list(s16) == [16] and set(rest) == {32, "head"}
    torch.testing.assert_close(s16[16], full[16], rtol=0, atol=0)
    torch.testing.assert_close(rest["head"], full["head"], rtol=0, atol=0)
    with pytest.raises(ValueError, match="unknown"):
        feature_stages(model, x, stages=(7,))
    with pytest.raises(ValueError, match="not deeper"):
        feature_stages(model, s16[16], stages=(8,), from_stage=16)


# FeatureExtractor ----------------------------------------------------------------

@pytest.mark.parametrize("stages", [(16,), (32,), (16, "head")])
@pytest.mark.parametrize("mode", ["shared", "crop"])
def test_unit_rows_and_empty(model, coffee, stages, mode):
    f = FeatureExtractor(model, FeaturizerConfig(stages=stages, mode=mode))
    d = sum(FEATURE_STAGE_INFO[k][0] for k in stages)
    assert f.feature_dim == d
    out = f.features(coffee, COFFEE_BOXES[:3])
    assert out.shape == (3, d) and out.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, rtol=1e-5)
    empty = f.features(coffee, np.zeros((0, 4)))
    assert empty.shape == (0, d) and empty.dtype == np.float32
    assert f.features(coffee, []).shape == (0, d)


def test_multi_stage_is_normalised_concat(model, coffee):
    parts = [FeatureExtractor(model, FeaturizerConfig(stages=(k,))).features(coffee, COFFEE_BOXES)
             for k in (16, 32)]
    both = FeatureExtractor(model, FeaturizerConfig(stages=(16, 32))).features(coffee, COFFEE_BOXES)
    cat = np.concatenate(parts, axis=1)
    np.testing.assert_allclose(both, cat / np.linalg.norm(cat, axis=1, keepdims=True),
                               rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("stages", [(16,), (32, "head")])
def test_shared_with_given_maps_equals_own_pass(model, coffee, stages):
    f = FeatureExtractor(model, FeaturizerConfig(stages=stages, mode="shared"))
    own = f.features(coffee, COFFEE_BOXES)
    with torch.inference_mode():
        maps16 = feature_stages(model, preprocess_rgb(coffee), stages=(16,))
    # only the proposer's stride-16 map: deeper stages are resumed from it
    given = f.features(coffee, COFFEE_BOXES, feature_maps=maps16)
    np.testing.assert_allclose(given, own, rtol=0, atol=1e-6)
    maps = f.feature_maps(coffee)
    np.testing.assert_allclose(f.features(coffee, COFFEE_BOXES, feature_maps=maps), own,
                               rtol=0, atol=1e-6)


def test_featurize_hypotheses(model, coffee):
    f = FeatureExtractor(model)
    hyps = ObjectHypotheses(COFFEE_BOXES, np.ones(len(COFFEE_BOXES)), np.zeros((5, 0)), (320, 240))
    out = f.featurize(coffee, hyps)
    assert out.feature_dim == f.feature_dim and len(out) == 5
    np.testing.assert_allclose(out.features, f.features(coffee, COFFEE_BOXES), rtol=1e-6)


def test_crop_and_shared_agree(model, coffee):
    """Large boxes: crop and shared features point the same way.

    Measured (stride 16): per-box cosines 0.93, 0.83, 0.80, 0.82, 0.78 for
    these boxes (stride 32 / head: 0.51-0.92); whole image box: 1.0.  Small
    boxes agree much less (mean 0.52 for 30 random 16-100 px boxes, see
    benchmarks/perception.py) because a small crop sees no context and
    mostly padding.
    """
    cfg = dict(stages=(16,))
    shared = FeatureExtractor(model, FeaturizerConfig(mode="shared", **cfg))
    crop = FeatureExtractor(model, FeaturizerConfig(mode="crop", **cfg))
    fs, fc = shared.features(coffee, COFFEE_BOXES), crop.features(coffee, COFFEE_BOXES)
    cos = np.sum(fs * fc, axis=1)
    assert cos.min() > 0.7, cos
    # The disjoint boxes (0: cup, 3, 4: background corners) match their own crop best.
    cross = fs[[0, 3, 4]] @ fc[[0, 3, 4]].T
    np.testing.assert_array_equal(np.argmax(cross, axis=1), [0, 1, 2])
    whole = np.array([[0, 0, 320, 240]])
    np.testing.assert_allclose(shared.features(coffee, whole), crop.features(coffee, whole),
                               rtol=0, atol=1e-5)


# errors --------------------------------------------------------------------------

def test_bad_inputs(model, coffee):
    f = FeatureExtractor(model)
    box = np.array([[10, 10, 50, 50]], np.float32)
    with pytest.raises(TypeError, match="float32"):
        f.features(coffee.astype(np.float32), box)
    with pytest.raises(TypeError, match="list"):
        f.features(coffee.tolist(), box)
    with pytest.raises(ValueError, match=r"shape \(240, 320\)"):
        f.features(coffee[..., 0], box)
    with pytest.raises(ValueError, match="4 channels"):
        f.features(np.zeros((240, 320, 4), np.uint8), box)
    with pytest.raises(ValueError, match="empty"):
        f.features(np.zeros((0, 320, 3), np.uint8), box)
    with pytest.raises(ValueError, match=r"shape \(N, 4\).*\(2, 3\)"):
        f.features(coffee, np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"boxes\[1\] = \[5\.0, 5\.0, 5\.0, 9\.0\] is degenerate"):
        f.features(coffee, [[0, 0, 4, 4], [5, 5, 5, 9]])
    with pytest.raises(ValueError, match=r"boxes\[0\] = \[9\.0, 9\.0, 3\.0, 12\.0\] is degenerate"):
        f.features(coffee, [[9, 9, 3, 12]])
    with pytest.raises(ValueError, match=r"boxes\[1\] = \[300\.0, 0\.0, 321\.0, 10\.0\] is out "
                                         r"of bounds of the 320x240"):
        f.features(coffee, [[0, 0, 4, 4], [300, 0, 321, 10]])
    with pytest.raises(ValueError, match=r"boxes\[0\].*out of bounds"):
        f.features(coffee, [[-1, 0, 4, 4]])
    with pytest.raises(ValueError, match=r"boxes\[0\].*not finite"):
        f.features(coffee, [[0, 0, np.nan, 4]])
    # feature maps
    with pytest.raises(ValueError, match=r"feature_maps\[16\] has shape \(1, 112, 14, 20\)"):
        f.features(coffee, box, feature_maps={16: torch.zeros(1, 112, 14, 20)})
    with pytest.raises(ValueError, match="cannot be computed"):
        FeatureExtractor(model, FeaturizerConfig(stages=(8,))).features(
            coffee, box, feature_maps={16: torch.zeros(1, 112, 15, 20)})
    with pytest.raises(TypeError, match="dict"):
        f.features(coffee, box, feature_maps=[torch.zeros(1, 112, 15, 20)])
    crop = FeatureExtractor(model, FeaturizerConfig(mode="crop"))
    with pytest.raises(ValueError, match="shared mode"):
        crop.features(coffee, box, feature_maps={16: torch.zeros(1, 112, 15, 20)})
    # config
    with pytest.raises(ValueError, match="mode"):
        FeaturizerConfig(mode="roi")
    with pytest.raises(ValueError, match="unknown"):
        FeaturizerConfig(stages=(64,))
    with pytest.raises(ValueError, match="duplicates"):
        FeaturizerConfig(stages=(16, 16))
    with pytest.raises(ValueError, match="min_crop_side"):
        FeaturizerConfig(min_crop_side=0)
    with pytest.raises(ValueError, match="input_scale"):
        FeaturizerConfig(input_scale=0.0)
    with pytest.raises(TypeError, match="FeaturizerConfig"):
        FeatureExtractor(model, {"mode": "crop"})
