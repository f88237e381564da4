"""Where a sweep policy's brush goes, closed loop, against its layout's own plan.

    python benchmarks/sweep_tracking.py --policy policies/sweep.pt --positions 16 --json
    python benchmarks/sweep_tracking.py --policy policies/sweep.pt --layouts 0,2,3 --json

For each held-out layout (the evaluation's, tasks/sweep/conditions.
heldout_poses) it runs the same closed loop as `objattn evaluate` (camera,
proposals, f(o), attention with the hold, policy, torques, the orange
rolling under real contact) and samples every 0.1 s the brush's front edge
p_b (BrushKinematics' point) and the orange's centre. It compares them with
the plan the GPS nominal of that layout is drawn through
(tasks/sweep/expert.plan_sweep with clear_table, the privileged poses):

* at the push's start (PUSH_START_S): p_b's distance [mm] from the plan's
  push start in the table plane, and its height over the plan's push height
  (> 0: higher; the orange's centre is 34 mm over the table);
* the push (PUSH_START_S .. PUSH_END_S): the angle [deg] between p_b's
  displacement and the plan's push direction, and how far p_b travelled along
  that direction [mm] against the plan's push length; the brush's heading
  (tool x, the way its face looks) against the plan's posture at the same
  time [deg], at the push's start and its largest over the push;
* the orange: how far it moved before the push's start (> 10 mm: met early),
  how far it travelled along the push, and where it ended (behind the lip,
  tasks/sweep/success.py).

Each failure gets one cause, the first that holds: `unplannable` (no plan
that clears the table), `met_early` (the orange moved > 10 mm before the
push's start), `high` (the brush > 20 mm over its push height at the push's
start), `off_line` (push > 20 deg off the plan's line), `short_push` (the
brush covered < 80 % of the plan's push), otherwise `orange_stopped` (the
brush pushed along the plan and the orange still did not end in the pan).
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: Sampling period of the logged paths [s].
LOG_DT = 0.1


def track_layout(scenario, poses, *, models) -> dict:
    """One closed-loop rollout at `poses`, logged and compared with the plan."""
    from pydrake.systems.analysis import Simulator

    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.planning import PlanningError
    from drake_objattn.tasks.sweep.conditions import sweep_scenario
    from drake_objattn.tasks.sweep.expert import (
        BRUSH_BOTTOM_Z,
        BRUSH_CLEARANCE,
        BRUSH_FRONT_X,
        PUSH_END_S,
        PUSH_START_S,
    )
    from drake_objattn.tasks.sweep.success import fruit_centre_offset, sweep_objects, sweep_outcome
    from drake_objattn.timing import EPISODE_S
    from drake_objattn.world.pr2 import TOOL_FRAME

    policy, attention_model, perception = models
    episode = sweep_scenario(scenario, poses)
    fruit, pan = sweep_objects(episode)
    loop = MakeClosedLoopDiagram(episode, perception=perception, attention_model=attention_model,
                                 policy=policy)
    station = loop.station
    plant, world = station.plant, station.world
    try:
        plan = plan_for(episode, world, clear_table=True)
    except PlanningError as error:
        plan = None
        unplannable = str(error)
    tool = world.pr2.frame(TOOL_FRAME)
    p_TB = np.array([BRUSH_FRONT_X, 0.0, BRUSH_BOTTOM_Z])
    lift = fruit_centre_offset(world, fruit)
    simulator = Simulator(station.diagram)
    simulator.Initialize()
    context = plant.GetMyContextFromRoot(simulator.get_context())
    times = np.round(np.arange(0.0, EPISODE_S + 1e-9, LOG_DT), 3)
    root = simulator.get_context().Clone()  # for the plan's arm posture at each logged time
    planned = plant.GetMyMutableContextFromRoot(root)
    brush, orange, heading = [], [], []
    start = time.perf_counter()
    for t in times:
        simulator.AdvanceTo(float(t))
        X_WT = tool.CalcPoseInWorld(context)
        brush.append(X_WT.multiply(p_TB))
        heading.append(X_WT.rotation().matrix()[:2, 0])
        X_WF = plant.EvalBodyPoseInWorld(context, world.objects[fruit].body)
        orange.append(X_WF.multiply(np.array([0.0, 0.0, lift])))
    brush, orange = np.array(brush), np.array(orange)
    outcome = sweep_outcome(plant, context, world, fruit=fruit, dustpan=pan)
    row = {"layout": [round(v, 4) for v in (*poses[fruit], *poses[pan])],
           **outcome.as_dict(), "wall_s": round(time.perf_counter() - start, 1)}
    i0, i1 = int(np.argmin(abs(times - PUSH_START_S))), int(np.argmin(abs(times - PUSH_END_S)))
    moved_early = float(np.linalg.norm(orange[i0, :2] - orange[0, :2]))
    row["orange_moved_before_push_mm"] = round(1000 * moved_early, 1)
    if plan is None:
        row.update(unplannable=unplannable, cause=None if outcome.success else "unplannable")
        return row
    arm = world.pr2.arm_instance
    plan_heading = []
    for t in times:
        plant.SetPositions(planned, arm, plan.trajectory.value(float(t)).ravel())
        plan_heading.append(tool.CalcPoseInWorld(planned).rotation().matrix()[:2, 0])
    heading, plan_heading = np.array(heading), np.array(plan_heading)
    cross = plan_heading[:, 0] * heading[:, 1] - plan_heading[:, 1] * heading[:, 0]
    yaw_error = np.degrees(np.arctan2(cross, np.sum(plan_heading * heading, axis=1)))
    u = np.asarray(plan.targets["direction"], float)
    push_start = np.asarray(plan.targets["push_start"], float)
    push_end = np.asarray(plan.targets["push_end"], float)
    push_height = world.table_top_z + BRUSH_CLEARANCE
    travel = brush[i1, :2] - brush[i0, :2]
    angle = float(np.degrees(np.arctan2(u[0] * travel[1] - u[1] * travel[0], u @ travel)))
    planned_length = float(np.linalg.norm(push_end - push_start))
    along = float(u @ travel)
    row.update({
        "brush_at_push_start_mm": round(1000 * float(np.linalg.norm(brush[i0, :2] - push_start)), 1),
        "brush_height_over_plan_mm": round(1000 * float(brush[i0, 2] - push_height), 1),
        "push_angle_deg": round(angle, 1),
        "push_along_mm": round(1000 * along, 1),
        "planned_push_mm": round(1000 * planned_length, 1),
        "brush_at_push_end_mm": round(1000 * float(np.linalg.norm(brush[i1, :2] - push_end)), 1),
        "orange_along_push_mm": round(1000 * float(u @ (orange[-1, :2] - orange[0, :2])), 1),
        "heading_error_at_push_start_deg": round(float(yaw_error[i0]), 1),
        "heading_error_max_in_push_deg": round(float(np.max(np.abs(yaw_error[i0:i1 + 1]))), 1),
    })
    if outcome.success:
        row["cause"] = None
    elif moved_early > 0.010:
        row["cause"] = "met_early"
    elif row["brush_height_over_plan_mm"] > 20:
        row["cause"] = "high"
    elif abs(angle) > 20:
        row["cause"] = "off_line"
    elif along < 0.8 * planned_length:
        row["cause"] = "short_push"
    else:
        row["cause"] = "orange_stopped"
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", type=Path, default=ROOT / "policies" / "sweep.pt")
    parser.add_argument("--attention", type=Path, default=None,
                        help="default: the attention file the policy was trained with")
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "sweep.yaml")
    parser.add_argument("--positions", type=int, default=16,
                        help="held-out layouts 0 .. N-1 (as evaluate --positions)")
    parser.add_argument("--layouts", default=None,
                        help="comma-separated held-out layout indices instead of --positions")
    parser.add_argument("--training_layouts", action="store_true",
                        help="the policy's own GPS training layouts instead of held-out ones")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import torch
    from tqdm import tqdm

    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.loaded_policy import load_policy_for
    from drake_objattn.tasks.success_cells import wilson_interval
    from drake_objattn.tasks.sweep.conditions import heldout_poses, training_poses

    torch.set_num_threads(1)
    scenario = load_scenario(filename=args.scenario_file)
    indices = ([int(k) for k in args.layouts.split(",") if k] if args.layouts
               else list(range(args.positions)))
    loaded = load_policy_for(args.policy, scenario, args.attention)
    policy, attention = loaded.policy, loaded.attention_path
    models = (loaded.policy, loaded.attention_model, loaded.perception)
    if args.training_layouts:
        layouts = training_poses(policy, scenario)
        if max(indices) >= len(layouts):
            parser.error(f"--training_layouts: {args.policy} records {len(layouts)} training "
                         f"layouts; layout {max(indices)} asked for")
    else:
        layouts = heldout_poses(scenario, max(indices) + 1)
    rows = []
    for k in tqdm(indices, desc="sweep tracking", unit="layout", disable=args.json):
        rows.append({"position": k, **track_layout(scenario, layouts[k], models=models)})
    k = sum(r["success"] for r in rows)
    causes = {}
    for r in rows:
        if r["cause"] is not None:
            causes[r["cause"]] = causes.get(r["cause"], 0) + 1

    def median(key):
        values = [r[key] for r in rows if key in r]
        return round(float(np.median(values)), 1) if values else None

    result = {"benchmark": "sweep_tracking", "policy": str(args.policy),
              "layouts": "training" if args.training_layouts else "held_out",
              "attention": attention, "scenario": str(args.scenario_file),
              "cell": {"k": k, "n": len(rows), "ci95": wilson_interval(k, len(rows))},
              "failure_causes": causes,
              "median": {key: median(key) for key in (
                  "brush_at_push_start_mm", "brush_height_over_plan_mm", "push_angle_deg",
                  "brush_at_push_end_mm", "heading_error_at_push_start_deg",
                  "heading_error_max_in_push_deg")},
              "rollouts": rows}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
