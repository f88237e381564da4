"""The sweep expert: the brush goes down behind the orange (on the far side
from the dustpan), then pushes it along the line into the dustpan's opening."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from drake_objattn.tasks.planning import ExpertPlan, level_tool, solve_arm_ik, spline_through
from drake_objattn.timing import EPISODE_S
from drake_objattn.world.counterbalance import make_counterbalance_plant
from drake_objattn.world.pr2 import TOOL_FRAME

#: The brush's front edge in the tool frame (x ahead, z below).
BRUSH_FRONT_X = 0.155
BRUSH_BOTTOM_Z = -0.0625


def plan_sweep(scenario, orange_xy, dustpan_X_WO: RigidTransform, table_top: float, q0
               ) -> ExpertPlan:
    """Keyframes: start, brush raised behind the orange, brush down, push to
    the dustpan's opening, lift."""
    plant, pr2 = make_counterbalance_plant(scenario, payload=False)
    tool = pr2.frame(TOOL_FRAME)
    # The dustpan's opening edge faces its +x.
    entry = dustpan_X_WO @ np.array([0.12, 0.0, 0.0])
    orange = np.array([orange_xy[0], orange_xy[1]])
    u = entry[:2] - orange
    u /= max(np.linalg.norm(u), 1e-6)
    yaw = float(np.arctan2(u[1], u[0]))
    height = table_top - BRUSH_BOTTOM_Z + 0.004

    def tool_at(front_xy, z):
        return np.array([*(front_xy - BRUSH_FRONT_X * u), z])

    start = orange - 0.07 * u
    end = entry[:2] - 0.10 * u
    R = level_tool(yaw)
    q_up = solve_arm_ik(plant, tool, tool_at(start, height + 0.06), R, q0, what="sweep approach")
    q_down = solve_arm_ik(plant, tool, tool_at(start, height), R, q_up, what="sweep start")
    q_end = solve_arm_ik(plant, tool, tool_at(end, height), R, q_down, what="sweep end")
    q_lift = solve_arm_ik(plant, tool, tool_at(end, height + 0.06), R, q_end, what="sweep lift")
    times = np.array([0.0, 2.0, 2.7, 4.4, EPISODE_S])
    knots = np.array([q0, q_up, q_down, q_end, q_lift])
    return ExpertPlan(times, knots, spline_through(times, knots),
                      {"push_start": start, "push_end": end, "direction": u})
