"""The brush's kinematics for the sweep's GPS cost: p_b(q), the brush's
front edge, and its heading, with their Jacobians in the arm's q."""

from __future__ import annotations

import numpy as np

from drake_objattn.tasks.pour.kinematics import ArmKinematics, _skew


class BrushKinematics(ArmKinematics):
    """ArmKinematics whose 'mouth' is the brush's front edge (the centre of
    the bristles' front bottom edge) and whose 'axis' is the brush's heading
    (the tool's x: the push direction)."""

    def __init__(self, scenario):
        from drake_objattn.tasks.sweep.expert import BRUSH_BOTTOM_Z, BRUSH_FRONT_X

        if scenario.held.kind != "sweeper":
            raise ValueError(f"held.kind: {scenario.held.kind!r}: the sweep needs held.kind sweeper")
        super().__init__(scenario)
        self.p_TB = np.array([BRUSH_FRONT_X, 0.0, BRUSH_BOTTOM_Z])

    def mouth_and_axis(self, q):
        """(p_b (3,), a (3,), J_p (3, 7), J_a (3, 7)): the front edge, the
        heading and their Jacobians in q."""
        plant, ctx, world = self.plant, self._context, self.plant.world_frame()
        plant.SetPositions(ctx, q)
        X = self.tool.CalcPoseInWorld(ctx)
        J = plant.CalcJacobianSpatialVelocity(ctx, self._wrt, self.tool, self.p_TB, world, world)
        a = X.rotation().matrix()[:, 0]
        return X.multiply(self.p_TB), a, J[3:], -_skew(a) @ J[:3]
