"""The brush's face (families/tools.make_sweeper's face_angle_deg; the
shipped SWEEPER_FACE_ANGLE_DEG is flat): flat at 0, else a V whose outer
ends stand ahead of its middle by the angle, the middle where the flat face
is (the plans' BRUSH_FRONT_X); the collision is the visual's shape."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_objattn.world import shapes
from drake_objattn.world.families.base import BoxPrimitive
from drake_objattn.world.families.tools import SWEEPER_FACE_ANGLE_DEG

V_DEG = 20.0  # the V measured in docs/sweeping.md


def test_the_shipped_face_is_flat_at_the_plans_front():
    assert SWEEPER_FACE_ANGLE_DEG == 0.0
    v = shapes.make_sweeper().visual.vertices
    head = v[v[:, 0] > -0.03]  # the handle leaves the head backwards
    front = head[np.isclose(head[:, 0], head[:, 0].max())]
    assert head[:, 0].max() == pytest.approx(0.045 / 2, abs=1e-9)
    assert np.ptp(front[:, 1]) == pytest.approx(0.13, abs=1e-9)  # the whole length is the face


def test_the_v_faces_outer_ends_stand_ahead_of_its_middle_by_the_angle():
    v = shapes.make_sweeper(face_angle_deg=V_DEG).visual.vertices
    middle = v[np.abs(v[:, 1]) < 1e-6, 0].max()
    assert middle == pytest.approx(0.045 / 2, abs=1e-6)
    assert v[:, 0].max() - middle == pytest.approx(0.065 * np.sin(np.deg2rad(V_DEG)), abs=1e-4)
    with pytest.raises(ValueError, match="face_angle_deg"):
        shapes.make_sweeper(face_angle_deg=50.0)


def _box_corners(box: BoxPrimitive) -> np.ndarray:
    X = RigidTransform(RollPitchYaw(box.rpy), np.asarray(box.xyz))
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return (X @ (signs * np.asarray(box.size) / 2).T).T


@pytest.mark.parametrize("angle, n_boxes", [(0.0, 2), (V_DEG, 4)])
def test_the_collision_boxes_are_the_visual_boxes(angle, n_boxes):
    brush = shapes.make_sweeper(face_angle_deg=angle)
    boxes = [p for p in brush.collision if isinstance(p, BoxPrimitive)]
    assert len(boxes) == n_boxes  # bristles and wood (two halves each in a V)
    corners = np.concatenate([_box_corners(b) for b in boxes])
    v = brush.visual.vertices
    head = v[v[:, 0] > -0.03]  # the handle leaves the head backwards
    assert corners[:, 0].max() == pytest.approx(head[:, 0].max(), abs=1e-6)
    assert np.abs(corners[:, 1]).max() == pytest.approx(np.abs(head[:, 1]).max(), abs=1e-6)
    assert corners[:, 2].min() == pytest.approx(0.0, abs=1e-9)
