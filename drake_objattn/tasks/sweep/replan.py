"""The re-planning sweep teacher's law: from the true state (the arm's q, v,
the orange's centre and velocity, the dustpan's pose) to the arm's torque,
with no memory between calls (systems/sweep_replanner.py runs it at every
control step; a DAgger labeller can call it at any visited state).

* Before the push (t < PUSH_START_S) the arm tracks the cleared plan
  (tasks/sweep/expert.plan_sweep, drawn from the orange's first pose) with
  a computed-torque PD law: the approach, where the orange lies still
  (held-out layouts 16..47 of diagrams/sweep_narrow.yaml,
  benchmarks/expert_sweep.py --teacher replan
  --first_position 16 --positions 32: the orange had moved 0.0 mm at the
  push's start in all 32, the brush's front edge was a median 1.9 mm, at
  most 4.5 mm, from the plan's push start), so there is nothing to
  re-plan before the push.
* From the push's start the brush's front edge is re-aimed at every call:
  the push line runs from where the orange is NOW to an aim point on the
  dustpan's axis (its entry, ENTRY_X, or `lookahead` deeper than the
  orange once the orange comes near, so the line bends into the pan
  instead of swinging sideways at the lip); the front edge goes to the
  point behind the orange on that line where it touches and moves on along
  the line at `push_speed` (rising to `kick_speed` as the orange nears the
  lip: it has to climb the pan's 4 mm floor), following the orange's
  sideways velocity, so a push always drives the orange toward the pan.
  The brush's heading is the line's, turned toward the pan's axis (TURN)
  over `turn_window` before the lip; its height follows the orange's base
  (up onto the pan's floor with it). Once the orange is at the lip ("guard")
  the brush goes to the push's end, square to the pan, PUSH_END_BEFORE_LIP
  past the lip and clear of the side walls, closing the opening behind the
  orange. A brush that is not behind the orange, or has lost it off its
  face ("round"), rises `lift` and goes round to the start point behind it.
* The front edge's velocity and the brush's angular velocity (P laws to the
  target and the level heading) become a joint velocity by damped least
  squares on the front edge's Jacobian, the redundancy pulled toward the
  plan's q at that time (the cleared posture family); the arm's links are
  kept off the table and the joints inside their limits by bounds on their
  approach speeds (heavily weighted rows, a few active-set rounds); the
  torque is the arm model's inverse dynamics of a velocity-loop
  acceleration, clipped to the effort limits, held for the control period.

Measured against the plan teacher in docs/sweeping.md ("The re-planning
teacher"); the rig that runs it closed loop is replan_rig.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from drake_objattn.tasks.planning import level_tool
from drake_objattn.tasks.sweep.expert import (
    BRUSH_BOTTOM_Z,
    BRUSH_CLEARANCE,
    BRUSH_FRONT_X,
    ENTRY_X,
    LIP_X,
    PUSH_END_BEFORE_LIP,
    PUSH_END_S,
    PUSH_START_S,
    START_BEHIND,
    TURN,
)

#: The wooden head stands this far [m] proud of the bristles' front edge
#: (tasks/sweep/expert.START_BEHIND's note): the brush touches the orange at
#: its radius plus this behind its centre.
HEAD_PROUD = 0.0034
#: Half the brush's length [m] across the push (world/families/tools.make_sweeper's
#: head_length 0.13).
BRUSH_HALF_LENGTH = 0.065
#: The dustpan's inner half-width [m] (make_dustpan's width 0.22 less its wall).
PAN_INNER_HALF_WIDTH = 0.106


@dataclasses.dataclass(frozen=True)
class ReplanGains:
    """The teacher's gains and push geometry (units in each comment)."""

    kp_joint: float = 120.0  # approach: joint PD [1/s^2] (collect_demos.KP)
    kd_joint: float = 22.0  # approach: [1/s] (collect_demos.KD)
    k_task: float = 4.0  # front edge position across the table -> velocity [1/s]
    k_height: float = 20.0  # front edge height -> velocity [1/s]
    k_rot: float = 20.0  # heading error -> angular velocity [1/s]
    k_vel: float = 16.0  # joint velocity loop [1/s]
    k_posture: float = 1.0  # redundancy pull toward the plan's q [1/s]
    posture_weight: float = 1e-2  # its weight against the task in the least squares
    max_speed: float = 0.25  # front edge speed cap [m/s]
    max_joint_speed: float = 10.0  # joint velocity command cap [rad/s]
    push_speed: float = 0.10  # the front edge's speed along the push at the orange [m/s]
    kick_speed: float = 0.25  # ... rising to this as the orange comes to the lip [m/s]
    kick_window: float = 0.06  # over this distance [m] of the orange's front to the lip
    lookahead: float = 0.15  # aim this far [m] deeper on the pan's axis than the orange
    lip_lift: float = 0.004  # the guarding brush this much [m] over the orange's base height
    lift: float = 0.07  # a brush going round the orange rises this high [m]
    turn_window: float = 0.10  # heading turns to the pan's axis over this [m] before the lip
    table_margin: float = 0.01  # arm links kept this far [m] off the table ...
    k_table: float = 5.0  # ... by bounding their approach speed to k_table x the gap [1/s]
    joint_margin: float = 0.1  # joints kept this far [rad] inside their limits, likewise
    # The tool's commanded turn rate is capped here [rad/s]; the default is
    # above k_rot x pi, so nothing is capped. Uncapped, a push line turned by
    # an orange 3 cm to its left asks 5.6 rad/s of yaw, and the damped least
    # squares leak that into the front edge, which then accelerates to the
    # right (tests/systems/test_sweep_replanner.py); 1 rad/s turns it left.
    max_turn_rate: float = 100.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"ReplanGains.{f.name}={value!r} must be finite and > 0")


@dataclasses.dataclass(frozen=True)
class TeacherCommand:
    """One call's result: the torque and what it was made from."""

    torque: np.ndarray  # (7,) [N m], clipped to the effort limits
    v_desired: np.ndarray  # (7,) joint velocity the torque drives toward [rad/s]
    brush_target: np.ndarray  # (3,) the front edge's target [m] (world)
    brush_velocity: np.ndarray  # (3,) its commanded velocity [m/s]
    mode: str  # "plan" (approach), "push" or "round" (going round the orange)


def _yaw_of(d) -> float:
    return float(np.arctan2(d[1], d[0]))


def _wrap(a: float) -> float:
    return float(np.angle(np.exp(1j * a)))


class SweepPushLaw:
    """(t, q, v, orange centre, orange velocity, X_WD) -> TeacherCommand.

    `plan`: the cleared ExpertPlan of this layout (its trajectory is the
    approach and the posture); `orange_radius` [m]: the orange's centre
    height over the table; `table_top` [m]. Keeps a scratch context of the
    arm model only (no state between calls)."""

    def __init__(self, *, scenario, plan, orange_radius: float, table_top: float,
                 effort_limits, push_start: float = PUSH_START_S,
                 gains: ReplanGains | None = None):
        from drake_objattn.world.counterbalance import make_counterbalance_plant
        from drake_objattn.world.pr2 import TOOL_FRAME

        if not (np.isfinite(orange_radius) and 0.01 < orange_radius < 0.1):
            raise ValueError(f"orange_radius={orange_radius!r} must be in (0.01, 0.1) m")
        if not np.isfinite(table_top):
            raise ValueError(f"table_top={table_top!r} must be finite")
        if not (np.isfinite(push_start) and push_start >= 0):
            raise ValueError(f"push_start={push_start!r} must be finite and >= 0")
        limits = np.asarray(effort_limits, float)
        if limits.shape != (7,) or not np.all(np.isfinite(limits)) or np.any(limits <= 0):
            raise ValueError(f"effort_limits={effort_limits!r} must be 7 finite values > 0")
        self.gains = gains or ReplanGains()
        self.plan, self.radius, self.push_start = plan, float(orange_radius), float(push_start)
        self.effort_limits = limits
        self.z_push = float(table_top) + BRUSH_CLEARANCE
        self._traj = plan.trajectory
        self._traj_v = plan.trajectory.derivative(1)
        self._traj_a = plan.trajectory.derivative(2)
        self.plant, pr2 = make_counterbalance_plant(scenario, payload=False)
        if self.plant.num_positions() != 7:
            raise ValueError(f"the arm model has {self.plant.num_positions()} positions, not 7")
        self.tool = pr2.frame(TOOL_FRAME)
        self.p_TB = np.array([BRUSH_FRONT_X, 0.0, BRUSH_BOTTOM_Z])
        self._context = self.plant.CreateDefaultContext()
        self._forces = MultibodyForces(self.plant)
        from drake_objattn.tasks.table_clearance import TableClearance

        self.clearance = TableClearance(scenario)
        self._q_lower = self.plant.GetPositionLowerLimits()
        self._q_upper = self.plant.GetPositionUpperLimits()

    def joint_limit_rows(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(G (k, 7), lower (k,)) of the joints within 2 joint_margin of a
        limit: their velocity away from it bounded below by
        k_table (joint_margin - distance to the limit)."""
        g = self.gains
        rows, lower = [], []
        for i, (qi, lo, hi) in enumerate(zip(q, self._q_lower, self._q_upper)):
            for gap, sign in ((qi - lo, 1.0), (hi - qi, -1.0)):
                if gap < 2 * g.joint_margin:
                    row = np.zeros(7)
                    row[i] = sign
                    rows.append(row)
                    lower.append(g.k_table * (g.joint_margin - gap))
        return np.reshape(rows, (-1, 7)), np.asarray(lower)

    def table_rows(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(G (k, 7), lower (k,)): the arm's closest points to the table
        within 2 table_margin, each G_i v = its distance's rate, bounded
        below by k_table (table_margin - distance)."""
        from pydrake.multibody.tree import JacobianWrtVariable as Wrt

        g, tc = self.gains, self.clearance
        plant, ctx = tc.plant, tc.plant_context
        plant.SetPositions(ctx, np.asarray(q, float))
        query = plant.get_geometry_query_input_port().Eval(ctx)
        inspector = query.inspector()
        rows, lower = [], []
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(2 * g.table_margin):
            rate = np.zeros(7)
            for gid, p_G, sign in ((pair.id_A, pair.p_ACa, 1.0), (pair.id_B, pair.p_BCb, -1.0)):
                body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
                if body.index() == plant.world_body().index():
                    continue
                p_BC = inspector.GetPoseInFrame(gid).multiply(p_G)
                J = plant.CalcJacobianTranslationalVelocity(ctx, Wrt.kV, body.body_frame(), p_BC,
                                                            plant.world_frame(),
                                                            plant.world_frame())
                rate += sign * pair.nhat_BA_W @ J
            rows.append(rate)
            lower.append(g.k_table * (g.table_margin - pair.distance))
        return np.reshape(rows, (-1, 7)), np.asarray(lower)

    # -- the arm model ---------------------------------------------------
    def _inverse_dynamics(self, q, v, vdot) -> np.ndarray:
        plant, ctx = self.plant, self._context
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        plant.CalcForceElementsContribution(ctx, self._forces)
        tau = plant.CalcInverseDynamics(ctx, vdot, self._forces)
        return np.clip(tau, -self.effort_limits, self.effort_limits)

    def brush_pose(self, q) -> tuple[np.ndarray, RotationMatrix, np.ndarray]:
        """(front edge p_b (3,), tool rotation R_WT, J (6, 7)): J maps v to
        the tool's angular velocity and the front edge's velocity."""
        plant, ctx, world = self.plant, self._context, self.plant.world_frame()
        plant.SetPositions(ctx, q)
        X = self.tool.CalcPoseInWorld(ctx)
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, self.tool, self.p_TB,
                                              world, world)
        return X.multiply(self.p_TB), X.rotation(), J

    # -- the push geometry -----------------------------------------------
    def push_target(self, p_b, orange, orange_velocity, X_WD: RigidTransform):
        """(front edge target (3,), its feed-forward velocity (3,), heading
        yaw, mode, xy speed scale) for the brush's front edge at p_b."""
        g = self.gains
        o = np.asarray(orange, float)[:2]
        X_DW = X_WD.inverse()
        o_D = X_DW.multiply(np.array([*o, 0.0]))
        aim = X_WD.multiply(np.array([min(ENTRY_X, o_D[0] - g.lookahead), 0.0, 0.0]))[:2]
        u = aim - o
        u /= max(np.linalg.norm(u), 1e-6)
        n = np.array([-u[1], u[0]])
        touch = self.radius + HEAD_PROUD
        behind = float((o - p_b[:2]) @ u)  # > 0: the brush is behind the centre
        across = float((p_b[:2] - o) @ n)
        near_lip = float(np.clip(1.0 - (o_D[0] - self.radius - LIP_X) / g.kick_window,
                                 0.0, 1.0))
        # Behind the orange, the orange on the brush's face (near the lip
        # the brush keeps pushing whatever: going round there lets the
        # orange roll back).
        ok = (behind > 0.5 * self.radius and abs(across) < BRUSH_HALF_LENGTH) or near_lip > 0
        at_lip = o_D[0] < LIP_X + 0.5 * self.radius and abs(o_D[1]) < PAN_INNER_HALF_WIDTH
        if at_lip:
            # The orange on the lip or in: the brush to the push's end,
            # square to the pan, closing the opening behind it.
            x_end = LIP_X + PUSH_END_BEFORE_LIP
            target = X_WD.multiply(np.array([x_end, o_D[1], 0.0]))[:2]
            feed = np.zeros(2)
            # The brush a little higher than the orange's base: an orange
            # jammed on the floor's edge climbs when the contact rises with
            # it (the brush's friction then lifts it instead of holding it).
            rise = float(np.clip(orange[2] - self.z_push + BRUSH_CLEARANCE - self.radius
                                 + g.lip_lift, 0.0, 0.01))
            mode, scale, z = "guard", 1.0, self.z_push + rise
            u = -X_WD.rotation().matrix()[:2, 0]
        elif ok:
            # At the touching point, moving on at the push speed; the
            # orange's sideways velocity followed.
            target = o - touch * u
            speed = g.push_speed + near_lip * (g.kick_speed - g.push_speed)
            feed = speed * u + float(np.asarray(orange_velocity, float)[:2] @ n) * n
            # As high over the orange's base as over the table: where the
            # orange climbs onto the pan's floor the brush rises with it.
            rise = float(np.clip(orange[2] - self.z_push + BRUSH_CLEARANCE - self.radius,
                                 0.0, 0.01))
            mode, scale, z = "push", 1.0, self.z_push + rise
        else:
            target = o - START_BEHIND * u
            feed = np.zeros(2)
            mode = "round"
            near = np.linalg.norm(p_b[:2] - o) < touch + 0.07
            far_from_start = np.linalg.norm(p_b[:2] - target) > 0.02
            z = self.z_push + (g.lift if far_from_start else 0.0)
            scale = (float(np.clip((p_b[2] - self.z_push) / g.lift, 0.0, 1.0))
                     if near and far_from_start else 1.0)
        # The heading: the line's, turned toward the pan's axis near the lip.
        axis = -X_WD.rotation().matrix()[:2, 0]
        yaw_u = _yaw_of(u)
        p_D = X_DW.multiply(np.array([*target, 0.0]))
        w = TURN * float(np.clip(1.0 - (p_D[0] - LIP_X) / g.turn_window, 0.0, 1.0))
        yaw = yaw_u + w * _wrap(_yaw_of(axis) - yaw_u)
        # Not past the push's end, clear of the side walls in the opening.
        x_min = LIP_X + PUSH_END_BEFORE_LIP
        x_D = max(p_D[0], x_min)
        y_D = p_D[1]
        if x_D < LIP_X + 0.02:
            rel = _wrap(yaw - _yaw_of(axis))
            room = (PAN_INNER_HALF_WIDTH - BRUSH_HALF_LENGTH * abs(np.cos(rel))
                    - 0.0225 * abs(np.sin(rel)) - 0.005)
            y_D = float(np.clip(y_D, -max(room, 0.0), max(room, 0.0)))
        if x_D != p_D[0] or y_D != p_D[1]:
            target = X_WD.multiply(np.array([x_D, y_D, 0.0]))[:2]
            feed = np.zeros(2)
        if X_DW.multiply(np.array([*p_b[:2], 0.0]))[0] < x_min + 0.01:
            feed = np.zeros(2)  # the brush at the push's end: it stays
        return np.array([*target, z]), np.array([*feed, 0.0]), yaw, mode, scale

    # -- the law ---------------------------------------------------------
    def __call__(self, t: float, q, v, orange, orange_velocity, X_WD: RigidTransform
                 ) -> TeacherCommand:
        g = self.gains
        q, v = np.asarray(q, float), np.asarray(v, float)
        p_b, R, J = self.brush_pose(q)
        if t < self.push_start:
            q_d = self._traj.value(t).ravel()
            v_d = self._traj_v.value(t).ravel()
            a = self._traj_a.value(t).ravel() + g.kp_joint * (q_d - q) + g.kd_joint * (v_d - v)
            target, _, J_d = self.brush_pose(q_d)
            return TeacherCommand(self._inverse_dynamics(q, v, a), v_d, target, J_d[3:] @ v_d,
                                  "plan")
        target, feed, yaw, mode, scale = self.push_target(p_b, orange, orange_velocity, X_WD)
        vel = feed + g.k_task * (target - p_b)
        vel[2] = g.k_height * (target[2] - p_b[2])
        vel[:2] *= scale
        speed = np.linalg.norm(vel[:2])
        if speed > g.max_speed:
            vel[:2] *= g.max_speed / speed
        R_err = level_tool(yaw).multiply(R.inverse())
        aa = R_err.ToAngleAxis()
        omega = g.k_rot * aa.angle() * aa.axis()
        turn = np.linalg.norm(omega)
        if turn > g.max_turn_rate:
            omega *= g.max_turn_rate / turn
        q_nom = self._traj.value(min(max(t, self.push_start), PUSH_END_S)).ravel()
        mu = g.posture_weight
        A = J.T @ J + mu * np.eye(7)
        b = J.T @ np.concatenate([omega, vel]) + mu * g.k_posture * (q_nom - q)
        v_d = np.linalg.solve(A, b)
        # The arm kept off the table: each bound the solution breaks becomes
        # a heavily weighted equality (a few active-set rounds).
        G, lower = self.table_rows(q)
        G_j, lower_j = self.joint_limit_rows(q)
        G, lower = np.vstack([G, G_j]), np.concatenate([lower, lower_j])
        active = np.zeros(len(lower), bool)
        for _ in range(3):
            broken = (G @ v_d < lower - 1e-9) & ~active
            if not broken.any():
                break
            active |= broken
            Ga = G[active]
            v_d = np.linalg.solve(A + 100.0 * Ga.T @ Ga, b + 100.0 * Ga.T @ lower[active])
        peak = np.abs(v_d).max()
        if peak > g.max_joint_speed:  # near a singularity: slower, same direction
            v_d *= g.max_joint_speed / peak
        tau = self._inverse_dynamics(q, v, g.k_vel * (v_d - v))
        return TeacherCommand(tau, v_d, target, vel, mode)
