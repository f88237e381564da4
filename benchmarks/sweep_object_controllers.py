"""The sweep's initial local controllers with the orange moved off their plan.

    python benchmarks/sweep_object_controllers.py --conditions 8 --offsets=-0.02,0.02 --json

For each of the first training layouts (tasks/sweep/conditions.condition_poses)
the orange is placed `offset` [m] across the push (to its left for > 0)
from where the plan was made, and both kinds of initial TVLQR controller
run, without noise, in that layout's full world under contact:

* plan: SweepGpsProblem's, on the arm's state, tracking the brush path
  planned for the orange's planned pose (the shipped recipe);
* object: SweepObjectGpsProblem's (train-policy --object_state), on the
  task state with the orange and the dustpan, the push re-aimed across at
  the orange (tasks/sweep/object_cost.py).

Success: the orange's centre in the dustpan (tasks/sweep/success.py). The
layouts are GPS's own (the design layouts of a controller), not held-out
ones.
"""

import argparse
import json
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--conditions", type=int, default=8)
    parser.add_argument("--offsets", default="-0.02,0.02",
                        help="comma-separated offsets [m] across the push")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    try:
        offsets = [float(v) for v in args.offsets.split(",")]
    except ValueError:
        parser.error(f"--offsets={args.offsets!r}: give comma-separated numbers [m]")
    if args.conditions < 1 or not all(np.isfinite(offsets)) or max(map(abs, offsets)) > 0.1:
        parser.error("--conditions must be >= 1 and every offset within 0.1 m")

    from drake_objattn.resources import diagrams_dir
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.pour.sampling import SamplerSpec
    from drake_objattn.tasks.sweep.conditions import sweep_scenario
    from drake_objattn.tasks.sweep.contact_sampler import (
        ContactSpec,
        contact_sample_job,
        contact_world,
    )
    from drake_objattn.tasks.sweep.gps import SweepGpsProblem
    from drake_objattn.tasks.sweep.object_gps import SweepObjectGpsProblem
    from drake_objattn.tasks.sweep.object_sampler import object_models, object_sample_job
    from drake_objattn.tasks.sweep.success import sweep_objects

    start = time.perf_counter()
    scenario = load_scenario(filename=diagrams_dir() / "sweep.yaml")
    fruit, pan = sweep_objects(scenario)
    obj = SweepObjectGpsProblem(scenario, num_conditions=args.conditions, progress=False)
    plan = SweepGpsProblem(scenario, num_conditions=args.conditions, progress=False)
    rows = []
    for i, cond in enumerate(obj.conditions):
        across = np.linalg.eigh(cond.cost.across)[1][:, 1]  # the normal to the push
        u = np.asarray(cond.cost.o_target[-1, :2] - cond.cost.o_target[0, :2])
        if u[0] * across[1] - u[1] * across[0] < 0:  # the normal to the push's left
            across = -across
        xy = cond.xy_yaw
        k_obj = obj.initial_controller(i, init_var=0.2)
        k_plan = plan.initial_controller(i, init_var=0.2)
        for off in offsets:
            layout = sweep_scenario(scenario, {fruit: (xy[0] + off * across[0],
                                                       xy[1] + off * across[1], xy[2]),
                                               pan: tuple(xy[3:6])})
            spec = SamplerSpec(layout, obj.T, obj.dt, obj.x0_arm)
            object_sample_job((spec, "controller", k_obj, None, None))
            sampler = object_models(spec)[0]
            ok_obj = sampler.outcome().success
            spec = ContactSpec(layout, plan.T, plan.dt, plan.x0)
            contact_sample_job((spec, "controller", k_plan, None, None))
            ok_plan = contact_world(spec)[0].outcome().success
            rows.append({"condition": i, "offset_m": off, "object": bool(ok_obj),
                         "plan": bool(ok_plan)})
    summary = {"conditions": args.conditions, "offsets_m": offsets,
               "object_swept": sum(r["object"] for r in rows),
               "plan_swept": sum(r["plan"] for r in rows), "rollouts": len(rows),
               "rows": rows, "seconds": round(time.perf_counter() - start, 1)}
    print(json.dumps(summary, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
