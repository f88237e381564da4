"""The brush's V face (families/tools.SWEEPER_FACE_ANGLE_DEG): its outer ends
stand ahead of its middle by the angle, the middle where the flat face was
(the plans' BRUSH_FRONT_X), and the collision is the visual's shape."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_objattn.world import shapes
from drake_objattn.world.families.base import BoxPrimitive
from drake_objattn.world.families.tools import SWEEPER_FACE_ANGLE_DEG


def test_the_faces_outer_ends_stand_ahead_of_its_middle_by_the_angle():
    for angle in (0.0, SWEEPER_FACE_ANGLE_DEG):
        v = shapes.make_sweeper(face_angle_deg=angle).visual.vertices
        middle = v[np.abs(v[:, 1]) < 1e-6, 0].max()
        assert middle == pytest.approx(0.045 / 2, abs=1e-6)
        assert v[:, 0].max() - middle == pytest.approx(0.065 * np.sin(np.deg2rad(angle)), abs=1e-4)
    with pytest.raises(ValueError, match="face_angle_deg"):
        shapes.make_sweeper(face_angle_deg=50.0)


def _box_corners(box: BoxPrimitive) -> np.ndarray:
    X = RigidTransform(RollPitchYaw(box.rpy), np.asarray(box.xyz))
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return (X @ (signs * np.asarray(box.size) / 2).T).T


def test_the_collision_boxes_are_the_visual_boxes():
    brush = shapes.make_sweeper()
    boxes = [p for p in brush.collision if isinstance(p, BoxPrimitive)]
    assert len(boxes) == 4  # bristles and wood, two halves each
    corners = np.concatenate([_box_corners(b) for b in boxes])
    v = brush.visual.vertices
    head = v[v[:, 0] > -0.03]  # the handle leaves the head backwards
    assert corners[:, 0].max() == pytest.approx(head[:, 0].max(), abs=1e-6)
    assert np.abs(corners[:, 1]).max() == pytest.approx(np.abs(head[:, 1]).max(), abs=1e-6)
    assert corners[:, 2].min() == pytest.approx(0.0, abs=1e-9)
