"""DustpanMover: a hand that moves the free dustpan once during the episode (the moving target)."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from drake_objattn.systems.sweep_replanner import free_body_slice

#: The hand's stiffness as a natural frequency [rad/s] (critically damped):
#: 60 rad/s keeps the pan within about 2 mm of its path against the table's
#: friction, and 60 x the 5 ms plant step (0.3) is well inside what the
#: explicitly applied force keeps stable.
HAND_OMEGA = 60.0
#: The largest horizontal force [N] the hand applies (it stops pushing
#: through an orange caught between the pan and the brush).
HAND_MAX_FORCE = 20.0


class DustpanMover(LeafSystem):
    """plant_state -> applied_spatial_force on the dustpan.

    .. pydrake_system::

        name: DustpanMover
        input_ports:
        - plant_state
        output_ports:
        - applied_spatial_force

    While `plan` (world/dustpan_move.DustpanMovePlan) is active, the output
    holds one ExternallyAppliedSpatialForce at the pan's centre of mass: a
    critically damped spring in the table plane to the plan's minimum-jerk
    path plus its acceleration as feed-forward, and a yaw spring to the
    start yaw; otherwise the list is empty and the pan is free. Direct
    feedthrough from ``plant_state`` (the world plant's full [q; v]) and
    the time; the plant's discrete step reads it once a step.
    """

    def __init__(self, *, plant, dustpan: str, plan):
        super().__init__()
        body = plant.GetBodyByName(dustpan)
        self._body_index = body.index()
        self._q_start, self._v_start = free_body_slice(plant, dustpan)
        inertia = body.default_spatial_inertia()
        self._mass = float(inertia.get_mass())
        self._p_BoBcm_B = np.asarray(inertia.get_com())
        about_com = inertia.Shift(self._p_BoBcm_B).CalcRotationalInertia()
        self._izz = float(about_com.get_moments()[2])
        self._plan = plan
        self._plant_state_port = self.DeclareVectorInputPort(
            "plant_state", plant.num_multibody_states())
        self._force_port = self.DeclareAbstractOutputPort(
            "applied_spatial_force", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_force,
            prerequisites_of_calc={self._plant_state_port.ticket(), self.time_ticket()})

    @staticmethod
    def AddToBuilder(*, builder, plant, dustpan: str, plan, name="dustpan_mover"):
        """Adds the mover and wires plant state -> mover -> the plant's applied spatial force."""
        mover = builder.AddNamedSystem(name, DustpanMover(plant=plant, dustpan=dustpan, plan=plan))
        builder.Connect(plant.get_state_output_port(), mover.get_plant_state_input_port())
        builder.Connect(mover.get_applied_spatial_force_output_port(),
                        plant.get_applied_spatial_force_input_port())
        return mover

    def get_plant_state_input_port(self):
        return self._plant_state_port

    def get_applied_spatial_force_output_port(self):
        return self._force_port

    def hand_force(self, t: float, x: np.ndarray) -> np.ndarray | None:
        """(torque (3,), force (3,)) in the world at the pan's centre of mass
        for plant state x at time t, None when the hand is off the pan."""
        if not self._plan.active(t):
            return None
        q0, v0 = self._q_start, self._v_start
        R_WB = RotationMatrix(Quaternion(x[q0:q0 + 4] / np.linalg.norm(x[q0:q0 + 4])))
        p_WBo, w_WB, v_WBo = x[q0 + 4:q0 + 7], x[v0:v0 + 3], x[v0 + 3:v0 + 6]
        p_ref, v_ref, a_ref = self._plan.reference(t)
        k, c = self._mass * HAND_OMEGA**2, 2.0 * self._mass * HAND_OMEGA
        f_xy = self._mass * a_ref + k * (p_ref - p_WBo[:2]) + c * (v_ref - v_WBo[:2])
        norm = float(np.linalg.norm(f_xy))
        if norm > HAND_MAX_FORCE:
            f_xy *= HAND_MAX_FORCE / norm
        yaw = float(np.arctan2(R_WB.matrix()[1, 0], R_WB.matrix()[0, 0]))
        error = float(np.angle(np.exp(1j * (self._plan.yaw - yaw))))
        tau_z = self._izz * (HAND_OMEGA**2 * error - 2.0 * HAND_OMEGA * w_WB[2])
        return np.array([0.0, 0.0, tau_z, f_xy[0], f_xy[1], 0.0])

    def _calc_force(self, context, output):
        wrench = self.hand_force(context.get_time(), self._plant_state_port.Eval(context))
        if wrench is None:
            output.set_value([])
            return
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self._body_index
        applied.p_BoBq_B = self._p_BoBcm_B
        applied.F_Bq_W = SpatialForce(tau=wrench[:3], f=wrench[3:])
        output.set_value([applied])
