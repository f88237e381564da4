"""Depth cues of the meta-attention (perception/occlusion.py) and the NMS and
part rule that use them (perception/proposal_filters.py), on synthetic frames: a whole
mug box behind a better-scoring carton box and a part box on the carton."""

import numpy as np
import pytest

from drake_objattn.perception.proposal_filters import nms_with_voting, suppress_parts
from drake_objattn.perception.occlusion import (
    OCCLUDER_FILL,
    behind,
    check_depth,
    crop_region,
    mask_occluders,
    near_surface_depth,
)

W, H = 320, 240
CARTON = [100.0, 95.0, 170.0, 170.0]  # in front, at 0.70 m
MUG = [110.0, 50.0, 160.0, 105.0]  # behind it, at 0.82 m; its lower part hidden


def _scene():
    depth = np.full((H, W), 1.2, np.float32)  # the table far behind
    x0, y0, x1, y1 = (int(v) for v in MUG)
    depth[y0:y1, x0:x1] = 0.82
    x0, y0, x1, y1 = (int(v) for v in CARTON)
    depth[y0:y1, x0:x1] = 0.70
    return depth


def test_near_surface_depth_reads_the_middle_of_each_box():
    depth = _scene()
    near = near_surface_depth([CARTON, MUG, [0, 0, 40, 30]], depth)
    np.testing.assert_allclose(near, [0.70, 0.82, 1.2], atol=1e-6)
    # No finite depth in the box: unknown (inf), never "behind" anything.
    depth[:] = np.inf
    assert np.isinf(near_surface_depth([MUG], depth)).all()


def test_behind_needs_the_gap_and_is_off_at_zero():
    near = np.array([0.70, 0.82, 0.73, np.inf])
    b = behind(near, 0.05)
    assert b[0, 1] and not b[1, 0]  # the mug lies behind the carton
    assert not b[0, 2]  # 3 cm: the same object
    assert not b[:, 3].any() and not b[3].any()  # unknown depth
    assert not behind(near, 0.0).any()


def test_nms_keeps_boxes_at_other_depths_and_does_not_vote_across_them():
    front = [100.0, 100.0, 150.0, 150.0]
    back = [105.0, 105.0, 155.0, 155.0]  # IoU 0.68 with front
    boxes = np.array([front, back], np.float32)
    scores = np.array([0.99, 0.98], np.float32)
    kept, _ = nms_with_voting(boxes, scores, iou=0.3)
    assert len(kept) == 1 and kept[0, 0] > front[0]  # voted towards back
    near = np.array([0.70, 0.85])
    kept, kept_scores = nms_with_voting(boxes, scores, iou=0.3, near=near, depth_gap=0.05)
    np.testing.assert_allclose(kept, boxes, atol=1e-4)
    np.testing.assert_allclose(kept_scores, scores)
    # Symmetric: a better box behind spares the one in front of it too.
    kept, _ = nms_with_voting(boxes, scores, iou=0.3, near=near[::-1].copy(), depth_gap=0.05)
    assert len(kept) == 2
    # 3 cm apart: one object, suppressed and voted as without depth.
    a = nms_with_voting(boxes, scores, iou=0.3)
    b = nms_with_voting(boxes, scores, iou=0.3, near=np.array([0.70, 0.73]), depth_gap=0.05)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    # depth_gap 0 gives exactly the colour-only result.
    a = nms_with_voting(boxes, scores, iou=0.3)
    b = nms_with_voting(boxes, scores, iou=0.3, near=near, depth_gap=0.0)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(ValueError, match="near has shape"):
        nms_with_voting(boxes, scores, iou=0.3, near=near[:1], depth_gap=0.05)


def test_part_rule_keeps_an_object_seen_behind_the_whole():
    big = [95.0, 40.0, 175.0, 175.0]  # a carton's box grown over the mug above it
    part = [120.0, 120.0, 150.0, 160.0]  # a label patch on the carton
    boxes = np.array([big, MUG, part], np.float32)
    scores = np.array([0.999, 0.99, 0.98], np.float32)
    assert suppress_parts(boxes, scores).tolist() == [0]
    near = near_surface_depth(boxes, _scene())
    np.testing.assert_allclose(near, [0.70, 0.82, 0.70], atol=1e-6)
    keep = suppress_parts(boxes, scores, behind=behind(near, 0.05))
    assert keep.tolist() == [0, 1]  # the mug stays, the label patch goes


def test_mask_occluders_greys_only_nearer_pixels_of_the_crop():
    depth = _scene()
    rgb = np.full((H, W, 3), 200, np.uint8)
    near = float(near_surface_depth([MUG], depth)[0])
    region = crop_region(MUG, 1.3, (W, H))
    out = mask_occluders(rgb, depth, near, 0.05, region)
    assert out is not None and out is not rgb
    x0, y0, x1, y1 = region
    inside = (depth[y0:y1, x0:x1] < near - 0.05)
    assert (out[y0:y1, x0:x1][inside] == OCCLUDER_FILL).all()
    assert (out[y0:y1, x0:x1][~inside] == 200).all()
    outside = np.ones((H, W), bool)
    outside[y0:y1, x0:x1] = False
    assert (out[outside] == 200).all()
    assert (rgb == 200).all()  # the frame itself is untouched
    # Nothing in front of the carton: the frame is used as it is.
    carton_near = float(near_surface_depth([CARTON], depth)[0])
    assert mask_occluders(rgb, depth, carton_near, 0.05, crop_region(CARTON, 1.3, (W, H))) is None


def test_crop_region_stays_inside_the_image():
    assert crop_region([0, 0, 20, 10], 1.3, (W, H)) == (0, 0, 23, 18)
    assert crop_region([300, 220, 320, 240], 2.0, (W, H)) == (290, 210, 320, 240)


def test_depth_of_the_wrong_size_is_named():
    with pytest.raises(ValueError, match=r"depth image has shape \(10, 10\), expected \(240, 320\)"):
        check_depth(np.zeros((10, 10)), (W, H))
    assert check_depth(np.zeros((H, W, 1)), (W, H)).shape == (H, W)
