"""Tests for drake_objattn.perception.boxes (pure torch box utilities)."""

import math

import numpy as np
import pytest
import torch

from drake_objattn.perception.boxes import (
    DELTA_CLAMP,
    box_area,
    box_iou,
    box_iou_np,
    clip_boxes,
    decode_deltas,
    encode_deltas,
    make_anchors,
    nms,
    validate_boxes,
)


def _random_boxes(n, *, seed, extent=200.0, max_side=80.0):
    g = torch.Generator().manual_seed(seed)
    xy = torch.rand(n, 2, generator=g) * extent
    wh = torch.rand(n, 2, generator=g) * max_side + 1.0
    return torch.cat([xy, xy + wh], dim=1)


# IoU / area -----------------------------------------------------------------

def test_box_area_and_iou_known_values():
    a = torch.tensor([[0.0, 0.0, 10.0, 10.0], [0.0, 0.0, 4.0, 2.0]])
    b = torch.tensor([
        [0.0, 0.0, 10.0, 10.0],   # identical
        [5.0, 0.0, 15.0, 10.0],   # half overlap: 50 / 150
        [20.0, 20.0, 30.0, 30.0],  # disjoint
        [2.0, 2.0, 4.0, 4.0],     # contained: 4 / 100
        [10.0, 0.0, 20.0, 10.0],  # touching edge
    ])
    torch.testing.assert_close(box_area(a), torch.tensor([100.0, 8.0]))
    iou = box_iou(a, b)
    assert iou.shape == (2, 5)
    torch.testing.assert_close(iou[0], torch.tensor([1.0, 1.0 / 3.0, 0.0, 0.04, 0.0]))
    # [0,0,4,2] vs [0,0,10,10]: 8/100; vs [2,2,4,4]: touches at y=2 -> 0.
    torch.testing.assert_close(iou[1], torch.tensor([0.08, 0.0, 0.0, 0.0, 0.0]))


def test_box_iou_degenerate_boxes_give_zero_not_nan():
    a = torch.tensor([[1.0, 1.0, 1.0, 1.0]])
    iou = box_iou(a, a)
    torch.testing.assert_close(iou, torch.zeros(1, 1))


def test_box_iou_matches_per_pair_formula():
    a, b = _random_boxes(7, seed=1), _random_boxes(5, seed=2)
    iou = box_iou(a, b)
    for i in range(7):
        for j in range(5):
            ix = max(0.0, min(a[i, 2], b[j, 2]) - max(a[i, 0], b[j, 0]))
            iy = max(0.0, min(a[i, 3], b[j, 3]) - max(a[i, 1], b[j, 1]))
            inter = float(ix * iy)
            union = float(box_area(a[i:i + 1])[0] + box_area(b[j:j + 1])[0]) - inter
            np.testing.assert_allclose(float(iou[i, j]), inter / union, rtol=1e-5, atol=1e-7)


# NMS ------------------------------------------------------------------------

def _iou_numpy(b):
    """Independent float64 IoU matrix for the NMS reference."""
    b = np.asarray(b, dtype=np.float64)
    ix = np.clip(np.minimum(b[:, None, 2], b[None, :, 2]) - np.maximum(b[:, None, 0], b[None, :, 0]), 0, None)
    iy = np.clip(np.minimum(b[:, None, 3], b[None, :, 3]) - np.maximum(b[:, None, 1], b[None, :, 1]), 0, None)
    area = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    inter = ix * iy
    return inter / (area[:, None] + area[None, :] - inter)


def _nms_reference(boxes, scores, thr):
    """Textbook greedy NMS: visit by score, keep unless overlapping a kept box."""
    iou = _iou_numpy(boxes)
    order = sorted(range(len(scores)), key=lambda i: (-float(scores[i]), i))
    kept = []
    for i in order:
        if all(iou[i, k] <= thr for k in kept):
            kept.append(i)
    return kept


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("thr", [0.0, 0.3, 0.6, 0.9])
def test_nms_matches_brute_force(seed, thr):
    boxes = _random_boxes(120, seed=seed)
    scores = torch.rand(120, generator=torch.Generator().manual_seed(100 + seed))
    want = _nms_reference(boxes, scores, thr)
    got = nms(boxes, scores, thr)
    assert got.dtype == torch.int64
    assert got.tolist() == want
    # max_output == truncating the full result (prefix shortcut is exact).
    for limit in (0, 1, 5, 30, 500):
        assert nms(boxes, scores, thr, max_output=limit).tolist() == want[:limit]


def test_nms_many_duplicates_max_output_counts_kept_boxes():
    # 200 near-identical boxes then 20 distinct ones with lower scores:
    # max_output caps the kept boxes, not the candidates (OpenCV's top_k).
    dup = torch.tensor([[10.0, 10.0, 60.0, 60.0]]).repeat(200, 1)
    dup[:, :2] += torch.linspace(0, 1, 200)[:, None]
    distinct = torch.stack([torch.tensor([100.0 + 10 * i, 0.0, 105.0 + 10 * i, 5.0])
                            for i in range(20)])
    boxes = torch.cat([dup, distinct])
    scores = torch.cat([torch.linspace(1.0, 0.5, 200), torch.linspace(0.4, 0.1, 20)])
    got = nms(boxes, scores, 0.5, max_output=10)
    assert got.tolist() == _nms_reference(boxes, scores, 0.5)[:10]
    assert got.tolist() == [0] + list(range(200, 209))


def test_nms_iou_convention_float_xyxy_no_plus_one():
    # [0,0,2,2] vs [1,0,3,2]: IoU 2/6 = 1/3 here; a "+1 pixel" convention
    # would give 6/12 = 0.5 and suppress at 0.4.
    boxes = torch.tensor([[0.0, 0.0, 2.0, 2.0], [1.0, 0.0, 3.0, 2.0]])
    scores = torch.tensor([0.9, 0.8])
    assert nms(boxes, scores, 0.4).tolist() == [0, 1]
    assert nms(boxes, scores, 0.3).tolist() == [0]
    # Sub-pixel boxes are not rounded to integers: IoU 1.5 / 3 = 0.5 (rounded
    # to whole pixels both would be [0, 0, 1, 1], IoU 1).
    boxes = torch.tensor([[0.0, 0.0, 1.5, 1.5], [0.5, 0.0, 2.0, 1.5]])
    assert nms(boxes, scores, 0.6).tolist() == [0, 1]
    assert nms(boxes, scores, 0.45).tolist() == [0]
    # IoU exactly at the threshold is kept (suppression needs IoU > thr).
    assert nms(boxes, scores, 0.5).tolist() == [0, 1]


def test_nms_ties_and_non_positive_scores():
    # Equal scores: lower index first; zero and negative scores are boxes too.
    boxes = torch.tensor([[0.0, 0.0, 10.0, 10.0], [0.0, 0.0, 10.0, 10.0],
                          [20.0, 0.0, 30.0, 10.0], [40.0, 0.0, 50.0, 10.0]])
    assert nms(boxes, torch.tensor([0.0, 0.0, -1.0, 0.0]), 0.5).tolist() == [0, 3, 2]
    assert nms(boxes, torch.tensor([0.5, 0.5, 0.5, 0.5]), 0.5).tolist() == [0, 2, 3]
    assert nms(boxes, torch.tensor([0.1, 0.2, 0.5, 0.5]), 0.5).tolist() == [2, 3, 1]


def test_nms_empty_and_bad_args():
    assert nms(torch.zeros(0, 4), torch.zeros(0), 0.5).shape == (0,)
    with pytest.raises(ValueError, match="scores must have shape"):
        nms(torch.zeros(3, 4), torch.zeros(2), 0.5)
    with pytest.raises(ValueError, match="iou_threshold"):
        nms(torch.zeros(3, 4), torch.zeros(3), 1.5)


# Deltas ---------------------------------------------------------------------

def test_encode_decode_round_trip():
    anchors = _random_boxes(50, seed=3)
    gt = _random_boxes(50, seed=4)
    deltas = encode_deltas(anchors, gt)
    torch.testing.assert_close(decode_deltas(anchors, deltas), gt, rtol=1e-5, atol=1e-3)
    # Identity: a box encodes to zero deltas against itself.
    torch.testing.assert_close(encode_deltas(gt, gt), torch.zeros(50, 4), rtol=0, atol=1e-6)


def test_encode_known_values_and_decode_clamp():
    anchor = torch.tensor([[0.0, 0.0, 10.0, 20.0]])
    gt = torch.tensor([[5.0, 0.0, 25.0, 20.0]])  # centre +10 in x, width x2
    torch.testing.assert_close(encode_deltas(anchor, gt),
                               torch.tensor([[1.0, 0.0, math.log(2.0), 0.0]]))
    huge = decode_deltas(anchor, torch.tensor([[0.0, 0.0, 1e4, 1e4]]))
    assert torch.isfinite(huge).all()
    torch.testing.assert_close(huge[0, 2] - huge[0, 0], torch.tensor(10.0 * math.exp(DELTA_CLAMP)))


# Anchors --------------------------------------------------------------------

def test_make_anchors_count_centres_and_shapes():
    sizes, ratios = (16.0, 64.0), (0.5, 1.0, 2.0)
    anchors = make_anchors((15, 20), 16, sizes, ratios)
    a = len(sizes) * len(ratios)
    assert anchors.shape == (15 * 20 * a, 4)
    assert anchors.dtype == torch.float32
    grid = anchors.view(15, 20, a, 4)
    centres = 0.5 * (grid[..., :2] + grid[..., 2:])
    torch.testing.assert_close(centres[3, 7], torch.tensor([[7.5 * 16, 3.5 * 16]]).expand(a, 2))
    torch.testing.assert_close(centres[0, 0, 0], torch.tensor([8.0, 8.0]))
    torch.testing.assert_close(centres[14, 19, 0], torch.tensor([312.0, 232.0]))
    wh = grid[0, 0, :, 2:] - grid[0, 0, :, :2]
    torch.testing.assert_close(wh[:, 0] * wh[:, 1], torch.tensor([256.0] * 3 + [4096.0] * 3))
    torch.testing.assert_close(wh[:, 1] / wh[:, 0], torch.tensor(list(ratios) * 2))


def test_clip_boxes():
    boxes = torch.tensor([[-5.0, -3.0, 50.0, 400.0], [10.0, 10.0, 20.0, 20.0]])
    torch.testing.assert_close(clip_boxes(boxes, 320, 240),
                               torch.tensor([[0.0, 0.0, 50.0, 240.0], [10.0, 10.0, 20.0, 20.0]]))


# validate_boxes -------------------------------------------------------------

def test_validate_boxes_accepts_good_and_empty():
    validate_boxes(np.zeros((0, 4)), 320, 240)
    validate_boxes(np.array([[0, 0, 320, 240], [-0.9, -0.5, 320.9, 240.5]]), 320, 240)
    validate_boxes(torch.tensor([[1.0, 2.0, 3.0, 4.0]]), 320, 240)


@pytest.mark.parametrize(
    "boxes, match",
    [
        (np.zeros((3, 5)), r"shape \(N, 4\).*\(3, 5\)"),
        (np.zeros(4), r"shape \(N, 4\).*\(4,\)"),
        (np.array([[0, 0, 5, 5], [1, 1, np.nan, 3]]), r"non-finite.*boxes\[1\] = \[1.0, 1.0, nan, 3.0\]"),
        (np.array([[0, 0, 5, 5], [0, 0, 5, 5], [4, 1, 4, 3]]), r"degenerate.*boxes\[2\] = \[4.0, 1.0, 4.0, 3.0\]"),
        (np.array([[3, 9, 5, 2]]), r"degenerate.*boxes\[0\]"),
        (np.array([[0, 0, 5, 5], [300, 10, 322, 20]]), r"outside the 320x240.*boxes\[1\] = \[300.0, 10.0, 322.0, 20.0\]"),
        (np.array([[-2, 0, 5, 5]]), r"outside.*boxes\[0\] = \[-2.0"),
        (np.array([[0, 0, 5, 241.5]]), r"outside.*boxes\[0\]"),
    ],
)
def test_validate_boxes_errors_name_the_box(boxes, match):
    with pytest.raises(ValueError, match=match):
        validate_boxes(boxes, 320, 240)


def test_validate_boxes_custom_name():
    with pytest.raises(ValueError, match=r"gt\[0\] = "):
        validate_boxes(np.array([[5, 5, 1, 1]]), 320, 240, name="gt")


def _box_iou_np_as_before(a, b):
    """box_iou_np as it was written before its per-coordinate rewrite."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=-1)
    area_a = np.prod(a[:, 2:] - a[:, :2], axis=-1)
    area_b = np.prod(b[:, 2:] - b[:, :2], axis=-1)
    return inter / (area_a[:, None] + area_b[None, :] - inter)


def test_box_iou_np_gives_the_bits_of_the_formula_before():
    rng = np.random.default_rng(3)
    for n, m in [(300, 300), (30, 7), (1, 5)]:
        xy, wh = rng.uniform(0, 300, (n, 2)), rng.uniform(0, 100, (n, 2))
        a = np.concatenate([xy, xy + wh], 1).astype(np.float32)
        xy, wh = rng.uniform(0, 300, (m, 2)), rng.uniform(0, 100, (m, 2))
        b = np.concatenate([xy, xy + wh], 1).astype(np.float32)
        b[0] = a[0]  # the same box
        a[-1] = [5, 5, 5, 9]  # zero width: 0 / 0 against itself
        b[-1] = a[-1]
        for x, y in ((a, b), (a, a), (b, a)):
            with np.errstate(invalid="ignore"):
                got, want = box_iou_np(x, y), _box_iou_np_as_before(x, y)
            assert got.shape == want.shape == (len(x), len(y))
            np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
    assert box_iou_np(np.zeros((0, 4)), a).shape == (0, len(a))
