"""The pour's kinematics from Drake's frame Jacobians: the bottle mouth's
position p_m(q) and axis a(q), the tool's position and velocity, and the
policy's robot observation (q, v, tool position, tool velocity) with its
Jacobian in x = (q, v) (the d(J v)/dq term dropped), so the global policy's
linearisation is d pi / d o * d o / d x."""

from __future__ import annotations

import numpy as np


class ArmKinematics:
    """FK and Jacobians of the bottle mouth, the bottle axis and the tool
    frame on the counterbalanced arm model (7 positions)."""

    def __init__(self, scenario):
        from pydrake.multibody.tree import JacobianWrtVariable

        from drake_objattn.world.counterbalance import make_counterbalance_plant
        from drake_objattn.world.pr2 import TOOL_FRAME

        self.plant, pr2 = make_counterbalance_plant(scenario, payload=False)
        # (None for the brush: tasks/sweep/gps.py's BrushKinematics has its own point.)
        self.mouth = (self.plant.GetFrameByName("bottle_mouth")
                      if self.plant.HasFrameNamed("bottle_mouth") else None)
        self.tool = pr2.frame(TOOL_FRAME)
        self._context = self.plant.CreateDefaultContext()
        self._wrt = JacobianWrtVariable.kV

    def mouth_and_axis(self, q):
        """(p_m (3,), a (3,), J_p (3, 7), J_a (3, 7)): the mouth position, the
        bottle's axis (its z, 'up' when upright) and their Jacobians in q."""
        plant, ctx, world = self.plant, self._context, self.plant.world_frame()
        plant.SetPositions(ctx, q)
        X = self.mouth.CalcPoseInWorld(ctx)
        J = plant.CalcJacobianSpatialVelocity(ctx, self._wrt, self.mouth, np.zeros(3), world, world)
        a = X.rotation().matrix()[:, 2]
        J_a = -_skew(a) @ J[:3]  # a_dot = w x a = -[a]x w
        return X.translation(), a, J[3:], J_a

    def tool_and_jacobian(self, x):
        """(p_T (3,), v_T (3,), J_T (3, 7)) of the tool frame at x = (q, v)."""
        plant, ctx, world = self.plant, self._context, self.plant.world_frame()
        plant.SetPositionsAndVelocities(ctx, x)
        p = self.tool.CalcPoseInWorld(ctx).translation()
        J = plant.CalcJacobianTranslationalVelocity(ctx, self._wrt, self.tool, np.zeros(3),
                                                    world, world)
        return p, J @ x[7:], J


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def robot_features_and_jacobian(kinematics: ArmKinematics, X: np.ndarray):
    """(O (T, 20), dO/dx (T, 20, 14)): (q, v, p_T, v_T) and its Jacobian
    (d(J v)/dq dropped)."""
    T = len(X)
    obs_t = np.zeros((T, 20))
    D = np.zeros((T, 20, 14))
    eye = np.eye(14)
    for t in range(T):
        p, v, J = kinematics.tool_and_jacobian(X[t])
        obs_t[t] = np.concatenate([X[t], p, v])
        D[t, :14] = eye
        D[t, 14:17, :7] = J
        D[t, 17:20, 7:] = J
    return obs_t, D
