"""Physical success of the scripted sweeping expert (the foundation of the
sweep policy: its keyframes are the GPS nominal's).

    python benchmarks/expert_sweep.py --positions 16 --json
    python benchmarks/expert_sweep.py --positions 16 --clear_table --json
    python benchmarks/expert_sweep.py --first_position 16 --positions 48 --clear_table --json
    python benchmarks/expert_sweep.py --teacher replan --first_position 16 --positions 32 --json
    python benchmarks/expert_sweep.py --clear_table --first_position 500 --positions 64 --json
    python benchmarks/expert_sweep.py --clear_table --split test --positions 64 --json
    python benchmarks/expert_sweep.py --teacher search --split test --positions 64 --json
    python benchmarks/expert_sweep.py --teacher search --variants left10 --first_position 500 --positions 64 --json

`--clear_table`: the plan GPS's nominal is drawn through (the arm kept 1 cm
off the table; tasks/sweep/expert.plan_sweep), not the demonstrations'.
`--orange_error 0,0.01`: the plan is made for an orange 1 cm to the left of
the push, the world's orange stays where it is (how much a plan may miss).

Runs the demonstrator of tasks/sweep/expert.py (InverseDynamicsController
tracking the keyframe spline; no perception) for the 5 s horizon in the full
world: the brush held in the gripper, the orange a free body rolling under
real contact, the dustpan free on the table; the orange and the dustpan at
the evaluation's held-out layouts (tasks/sweep/conditions.heldout_poses).
`--teacher replan`: the re-planning teacher instead
(systems/sweep_replanner.SweepReplanner, tasks/sweep/replan.py: the cleared
plan's approach, then the push re-aimed from the orange's true centre at
every control step, torques sample-and-hold at 20 Hz; the world without
the camera). `--teacher search`: the searching teacher
(tasks/sweep/plan_variants.py: per layout the first of the plan variants
`--variants` whose tracked rollout sweeps; each row names the variant kept
and every variant tried; one variant alone is that plan's teacher).
`--clear_table` and `--orange_error` are the plan teacher's.

Success (tasks/sweep/success.py): the orange's centre ends inside the
dustpan's footprint, behind its lip. Prints k/n with the Wilson interval
and per layout the outcome, the orange's centre in the dustpan frame,
to_pan_m (its horizontal distance to the dustpan's footprint, 0 over it)
and, for the replan teacher, teacher_step_ms (one law call's wall time).

On diagrams/sweep_narrow.yaml (the regions of the design studies), held-out
layouts 16..47 / 48..79: the plan teacher (--clear_table) 28/32
[0.72, 0.95] / 27/32 [0.68, 0.93], the replan teacher 31/32 [0.84, 0.99]
/ 28/32 [0.72, 0.95] (tasks/sweep/replan.py lists the designs measured on
the way; two of 48..79 are out of the cleared plan's reach for both).
Layouts 100..163, once, the replan design fixed before: the plan teacher
56/64 [0.77, 0.94], the replan teacher 53/64 [0.72, 0.90]. On
diagrams/sweep.yaml's wider regions, layouts 500..563: the plan teacher
50/64 [0.67, 0.87], the replan teacher 47/64 [0.62, 0.83]; the search
teacher (its list chosen on 500..563 and 600..727) 179/192 of those, and
60/64 [0.85, 0.98] of the paper table's test split (--split test), where
the plan teacher sweeps 44/64 and the replan teacher 45/64.
"""

import argparse
import json
import time
from pathlib import Path

from drake_objattn.errors import float_tuple
from drake_objattn.provenance import portable_path

ROOT = Path(__file__).resolve().parents[1]


def approach_check(rig, simulator, plant_context) -> dict:
    """Advances the replan rig to the push's start and returns how far the
    orange has moved [m] and how far the brush's front edge is from the
    plan's there [m] (what the approach, tracked at 20 Hz, leaves the push)."""
    import numpy as np

    from drake_objattn.tasks.sweep.expert import PUSH_START_S

    plant, replanner = rig.parts.plant, rig.replanner
    start, _, _ = replanner.objects_from_state(plant.GetPositionsAndVelocities(plant_context))
    simulator.AdvanceTo(PUSH_START_S)
    now, _, _ = replanner.objects_from_state(plant.GetPositionsAndVelocities(plant_context))
    q = plant.GetPositions(plant_context, rig.parts.world.pr2.arm_instance)
    brush = replanner.law.brush_pose(q)[0]
    planned = replanner.law.brush_pose(rig.plan.trajectory.value(PUSH_START_S).ravel())[0]
    return {"orange_moved_at_push_m": round(float(np.linalg.norm(now[:2] - start[:2])), 5),
            "brush_off_plan_at_push_m": round(float(np.linalg.norm(brush - planned)), 5)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "sweep.yaml")
    parser.add_argument("--positions", type=int, default=16)
    parser.add_argument("--first_position", type=int, default=0,
                        help="run held-out layouts K..K+positions-1 of the same draw")
    parser.add_argument("--split", choices=("heldout", "test"), default="heldout",
                        help="the layouts' seed stream: heldout (design), or the paper "
                             "table's test split (report only)")
    parser.add_argument("--clear_table", action="store_true",
                        help="track the cleared plan (GPS's nominal), not the demonstrations'")
    parser.add_argument("--training_layouts", type=Path, default=None, metavar="POLICY",
                        help="the GPS training layouts this policy file records, instead of "
                             "held-out ones (the teacher where the policy was taught)")
    parser.add_argument("--orange_error", type=float_tuple(2, 0.2, "ALONG,ACROSS [m]"),
                        default=(0.0, 0.0), metavar="ALONG,ACROSS",
                        help="plan for an orange this far [m] off along the push and to its "
                             "left, the world's orange where it is (how far the teacher "
                             "forgives a plan that misses)")
    parser.add_argument("--variants", default=None, metavar="NAME,...",
                        help="search teacher: the plan variants tried, in order "
                             "(tasks/sweep/plan_variants.VARIANTS; default SEARCH_VARIANTS)")
    parser.add_argument("--teacher", choices=("plan", "replan", "search"), default="plan",
                        help="plan: track the plan made once from the first poses "
                             "(tasks/sweep/expert.py); replan: re-aim the push from the true "
                             "state at every control step (tasks/sweep/replan.py); search: the "
                             "first plan variant that sweeps (tasks/sweep/plan_variants.py)")
    parser.add_argument("--max_turn_rate", type=float, default=None,
                        help="replan teacher: cap the tool's commanded turn rate [rad/s] "
                             "(ReplanGains.max_turn_rate; default: no cap)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    orange_error = tuple(args.orange_error)
    if args.training_layouts is not None and args.split != "heldout":
        parser.error("--split chooses held-out layouts; --training_layouts runs the policy's own")
    if args.teacher != "plan" and (args.clear_table or any(orange_error)):
        parser.error(f"--clear_table and --orange_error are the plan teacher's: the "
                     f"{args.teacher} teacher always draws its plans cleared")
    if args.variants is not None and args.teacher != "search":
        parser.error("--variants is the search teacher's (--teacher search)")
    from drake_objattn.tasks.sweep import plan_variants

    variants = plan_variants.SEARCH_VARIANTS
    if args.variants is not None:
        try:
            variants = plan_variants.variants_named(args.variants)
        except ValueError as e:
            parser.error(str(e))

    from pydrake.systems.analysis import Simulator

    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.collect_demos import build_expert_rig
    from drake_objattn.tasks.planning import PlanningError
    from drake_objattn.tasks.success_cells import wilson_interval
    from drake_objattn.tasks.sweep.conditions import (
        flat_pose,
        heldout_poses,
        sweep_scenario,
        training_poses,
    )
    from drake_objattn.tasks.sweep.replan_rig import build_replan_rig, teacher_step_ms
    from drake_objattn.tasks.sweep.success import sweep_objects, sweep_outcome
    from drake_objattn.timing import EPISODE_S

    scenario = load_scenario(filename=args.scenario_file)
    fruit, pan = sweep_objects(scenario)
    rows, start = [], time.perf_counter()
    if args.positions < 1 or args.first_position < 0:
        parser.error(f"--positions must be >= 1 and --first_position >= 0, got "
                     f"{args.positions} and {args.first_position}")
    if args.training_layouts is not None:
        from drake_objattn.gps.policy_net import load_policy

        draw = training_poses(load_policy(args.training_layouts), scenario)
        if args.first_position + args.positions > len(draw):
            parser.error(f"--training_layouts: {args.training_layouts} records {len(draw)} "
                         f"training layouts; --first_position {args.first_position} "
                         f"--positions {args.positions} asks for more")
    else:
        draw = heldout_poses(scenario, args.first_position + args.positions, split=args.split)
    for k, poses in enumerate(draw[args.first_position:args.first_position + args.positions],
                              start=args.first_position):
        episode = sweep_scenario(scenario, poses)
        layout = [round(v, 4) for v in flat_pose(poses, scenario)]
        if args.teacher == "search":
            found = plan_variants.search_teacher(episode, variants)
            rows.append({"position": k, "layout": layout, **found.outcome,
                         "variant": None if found.variant is None else found.variant.name,
                         "tried": [t["variant"] for t in found.tried]})
            continue
        try:
            if args.teacher == "replan":
                from drake_objattn.tasks.sweep.replan import ReplanGains

                rig = build_replan_rig(episode, gains=None if args.max_turn_rate is None else
                                       ReplanGains(max_turn_rate=args.max_turn_rate))
            else:
                rig = build_expert_rig(episode, None, clear_table=args.clear_table,
                                       orange_error=orange_error)
        except PlanningError as e:  # out of the arm's reach: a failure of the expert
            rows.append({"position": k, "layout": layout, "success": False,
                         "unreachable": str(e)})
            continue
        simulator = Simulator(rig.diagram)
        context = rig.parts.plant.GetMyContextFromRoot(simulator.get_context())
        at_push = {}
        if args.teacher == "replan":
            at_push = approach_check(rig, simulator, context)
        simulator.AdvanceTo(EPISODE_S)
        out = sweep_outcome(rig.parts.plant, context, rig.parts.world, fruit=fruit, dustpan=pan)
        row = {"position": k, "layout": layout, **out.as_dict(), **at_push}
        if args.teacher == "replan":
            row["teacher_step_ms"] = teacher_step_ms(rig, context)
        if rig.parts.dustpan_move is not None:
            row["dustpan_move"] = rig.parts.dustpan_move.as_dict()
        rows.append(row)
    k = sum(r["success"] for r in rows)
    result = {"benchmark": "expert_sweep", "scenario": portable_path(args.scenario_file),
              "positions": len(rows), "first_position": args.first_position, "horizon_s": EPISODE_S,
              "teacher": args.teacher, "max_turn_rate": args.max_turn_rate,
              "clear_table": bool(args.clear_table), "orange_error_m": list(orange_error),
              "split": args.split,
              "variants": ([v.name for v in variants] if args.teacher == "search" else None),
              "layouts": ("held_out" if args.training_layouts is None
                          else f"training layouts of {args.training_layouts}"),
              "cell": {"k": k, "n": len(rows), "ci95": wilson_interval(k, len(rows))},
              "wall_s": round(time.perf_counter() - start, 1), "rollouts": rows}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
