"""The sweep expert: the brush goes down behind the orange (on the far side
from the dustpan), then pushes it along the line into the dustpan's opening."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from drake_objattn.tasks.planning import (
    ExpertPlan,
    PlanningError,
    level_tool,
    solve_arm_ik,
    spline_through,
)
from drake_objattn.timing import EPISODE_S
from drake_objattn.world.counterbalance import make_counterbalance_plant
from drake_objattn.world.pr2 import TOOL_FRAME

#: The brush's front edge in the tool frame (x ahead, z below).
BRUSH_FRONT_X = 0.155
BRUSH_BOTTOM_Z = -0.0625
#: Where the push ends: the brush's front edge this far [m] short of the
#: dustpan's lip, along the push (the orange rolls on into the pan).
PUSH_END_BEFORE_LIP = -0.05
#: The brush's bristles this high [m] over the table while pushing: over the
#: dustpan's floor (4 mm) as it follows the orange past the lip, well below
#: the orange's centre (34 mm), where the push meets it.
BRUSH_CLEARANCE = 0.012
#: The brush's front edge goes down this far [m] behind the orange's centre.
#: The brush's wooden head stands 3.4 mm proud of the bristles, its lower
#: front edge at the orange's equator (34 mm) when the bristles are
#: BRUSH_CLEARANCE over the table, so a brush that meets the orange a few mm
#: high is pushed up and rides over it. 5.5 cm behind, the tracking expert's
#: brush can arrive still settling (held-out layout 23, cleared plan: 17 mm
#: over the table at 3.0 s, the plan 9 mm; 49 mm at 3.25 s, and the orange
#: left behind). Cleared expert, held-out layouts 16..63 of
#: diagrams/sweep_narrow.yaml (the regions of the design studies)
#: (benchmarks/expert_sweep.py --clear_table --first_position 16
#: --positions 48): 34/48 swept at 5.5 cm, 42/48 at 7 cm, 41/48
#: at 8.5 cm. 7 cm for the cleared plan alone was tried and not kept: the
#: vision policy trained on its nominals (SWEEP_RECIPE) swept 18/32 of
#: layouts 16..47, the shipped one 19/32; the no-vision one 8/32, the
#: shipped one 6/32 (its first run had stopped in a C-step the KL search now
#: ends, gps/lqr.kl_constrained_lqr). The shipped policies and the
#: demonstrations use 5.5 cm.
START_BEHIND = 0.055
#: The approach passes this high [m] over the push's start.
VIA_HEIGHT = 0.15
#: How far the brush turns from square to the push toward square to the pan.
TURN = 1.0
#: The dustpan's opening in its own frame (x [m] along its +x, which the
#: opening faces): the push aims at the entry point in front of the lip.
ENTRY_X, LIP_X = 0.12, 0.09


#: With `clear_table`, each keyframe's IK that fails is retried from this
#: many perturbed guesses (tasks/planning.solve_arm_ik). Pulled toward
#: SWEEP_POSTURE, the solver misses the cleared keyframes of 9 of the first
#: 48 held-out layouts and 11 of the first 40 GPS grid layouts from its one
#: guess, 7 and 6 with 8 restarts (most of those left are approaches near
#: the body, which miss without the clearance too). (Before the posture,
#: with the previous keyframe as guess and pull: 16 of the 48, 6 with
#: restarts.) The plan without the clearance, the demonstrations', is left
#: as they were recorded.
CLEARED_IK_RESTARTS = 8

#: With `clear_table`, the posture [rad] every keyframe's IK is pulled toward
#: (the approach's IK also starts from it, not from the arm's start q0), and
#: POSTURE_BOX keeps the two continuous rolls (forearm, wrist) within half a
#: turn of it: one arm configuration for neighbouring layouts, which one
#: network has to fit. From q0, with the previous keyframe as the pull, the
#: push's start fell in four families over the first 40 GPS grid layouts
#: (15, 11, 6, 3 layouts: the shoulder pan -1.1..-0.8 or +0.4..+0.5, the
#: forearm roll 1.1-1.7, 2.1-2.9 or 4.2-4.5) and the rolls of some layouts
#: were a turn or more apart (their spread over the keyframes of the push:
#: 2.64 and 4.09 rad); with the posture 21, 6, 4, 3 and 0.40 and 0.59 rad
#: (5 and 6 layouts unplannable; a family scan of the plans). This is
#: the median push start of the most common family.
SWEEP_POSTURE = (-0.9, -0.19, -2.65, -1.55, 1.25, -1.2, 0.35)
POSTURE_BOX = np.array([np.inf, np.inf, np.inf, np.inf, np.pi, np.inf, np.pi])

#: The push: from the brush down behind the orange to its end, in this many
#: straight-line segments.
PUSH_START_S, PUSH_END_S, PUSH_KEYFRAMES = 2.7, 4.4, 4


def plan_sweep(scenario, orange_xy, dustpan_X_WO: RigidTransform, table_top: float, q0, *,
               push_end_before_lip: float | None = None, clear_table: bool = False,
               orange_error: tuple[float, float] = (0.0, 0.0),
               start_behind: float = START_BEHIND, posture=SWEEP_POSTURE,
               turn_start: float = 0.0) -> ExpertPlan:
    """Keyframes: start, brush raised behind the orange, brush down, push to
    the dustpan's opening, lift. With `clear_table` every keyframe, and the
    path a trajectory optimisation draws through them (the plan's
    path_constraints), keeps the arm ARM_TABLE_CLEARANCE off the table
    (tasks/table_clearance.py; GPS's nominal). Without it the plan is the
    one the demonstrations were recorded with. `orange_error` (along,
    across) [m]: the plan is made for an orange this far off along the push
    and to its left (benchmarks/expert_sweep.py --orange_error: how far the
    teacher forgives a plan that misses). `start_behind` [m]: where the
    brush goes down behind the orange; `posture`: the arm posture the
    cleared plan's IK is pulled toward (SWEEP_POSTURE; None: none, each
    keyframe's IK from the one before); `turn_start`: the fraction of the
    brush's turn toward the pan already made when it goes down (0: square
    to the push; an oblique brush keeps the wrist nearer the body)."""
    plant, pr2 = make_counterbalance_plant(scenario, payload=False)
    tool = pr2.frame(TOOL_FRAME)
    constraints, restarts = (), CLEARED_IK_RESTARTS if clear_table else 0
    if clear_table:
        from drake_objattn.tasks.table_clearance import TableClearance

        constraints = (TableClearance(scenario).constraint,)

    # The dustpan's opening edge faces its +x.
    entry = dustpan_X_WO @ np.array([ENTRY_X, 0.0, 0.0])
    lip = dustpan_X_WO @ np.array([LIP_X, 0.0, 0.0])
    orange = np.array([orange_xy[0], orange_xy[1]])
    u = entry[:2] - orange
    u /= max(np.linalg.norm(u), 1e-6)
    if any(orange_error):
        orange = orange + orange_error[0] * u + orange_error[1] * np.array([-u[1], u[0]])
        u = entry[:2] - orange
        u /= max(np.linalg.norm(u), 1e-6)
    # The brush starts square to the push and turns, along it, to face into
    # the dustpan (its -x) at the end: an oblique brush catches the pan's
    # side wall at the lip, and square to the pan from the start the arm
    # cannot reach the near orange positions.
    axis = -dustpan_X_WO.rotation().matrix()[:2, 0]
    yaw_push = float(np.arctan2(u[1], u[0]))
    yaw_pan = yaw_push + float(np.angle(np.exp(1j * (np.arctan2(axis[1], axis[0]) - yaw_push))))
    height = table_top - BRUSH_BOTTOM_Z + BRUSH_CLEARANCE

    def tool_at(front_xy, z, yaw):
        return np.array([*(front_xy - BRUSH_FRONT_X * np.array([np.cos(yaw), np.sin(yaw)])), z])

    start = orange - float(start_behind) * u
    d = PUSH_END_BEFORE_LIP if push_end_before_lip is None else float(push_end_before_lip)
    end = lip[:2] - d * u
    yaw_down = yaw_push + float(turn_start) * (yaw_pan - yaw_push)
    R = level_tool(yaw_down)
    posture = np.asarray(posture, float) if clear_table and posture is not None else None
    box = None if posture is None else (posture - POSTURE_BOX, posture + POSTURE_BOX)
    q_up = solve_arm_ik(plant, tool, tool_at(start, height + 0.06, yaw_down), R,
                        q0 if posture is None else posture, q_nominal=posture, q_box=box,
                        constraints=constraints, restarts=restarts, what="sweep approach")
    # High over the start first: a joint-space spline from q0 straight to
    # the low approach can swing the forearm through the table.
    # (Lower when the arm cannot reach that high there.)
    for via in (VIA_HEIGHT, 0.5 * (VIA_HEIGHT + 0.06), 0.06):
        try:
            q_via = solve_arm_ik(plant, tool, tool_at(start, height + via, yaw_down), R, q_up,
                                 q_nominal=posture, q_box=box, constraints=constraints, restarts=restarts,
                                 what="sweep via")
            break
        except PlanningError:
            continue
    q_down = solve_arm_ik(plant, tool, tool_at(start, height, yaw_down), R, q_up,
                          q_nominal=posture, q_box=box, constraints=constraints, restarts=restarts,
                          what="sweep start")
    # The push is a straight line: IK keyframes along it (a joint-space
    # spline between its two ends alone bows the brush off the line).
    push = [q_down]
    for s in np.linspace(0.0, 1.0, PUSH_KEYFRAMES + 1)[1:]:
        # (turn_start 0 keeps the expression the shipped plans were made with, bit for bit)
        yaw = (yaw_push + TURN * s * (yaw_pan - yaw_push) if not turn_start else
               yaw_down + s * (yaw_push + TURN * (yaw_pan - yaw_push) - yaw_down))
        push.append(solve_arm_ik(plant, tool, tool_at(start + s * (end - start), height, yaw),
                                 level_tool(yaw), push[-1], q_nominal=posture, q_box=box,
                                 constraints=constraints, restarts=restarts, what="sweep push"))
    q_end = push[-1]
    yaw = yaw_push + TURN * (yaw_pan - yaw_push)
    q_lift = solve_arm_ik(plant, tool, tool_at(end, height + 0.06, yaw), level_tool(yaw), q_end,
                          q_nominal=posture, q_box=box, constraints=constraints, restarts=restarts,
                          what="sweep lift")
    push_times = np.linspace(PUSH_START_S, PUSH_END_S, PUSH_KEYFRAMES + 1)
    times = np.array([0.0, 1.2, 2.0, *push_times, EPISODE_S])
    knots = np.array([q0, q_via, q_up, *push, q_lift])
    return ExpertPlan(times, knots, spline_through(times, knots),
                      {"push_start": start, "push_end": end, "direction": u},
                      path_constraints=constraints)
