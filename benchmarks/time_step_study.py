"""Time-step study: almond counts and pour success at several plant time steps.

    python benchmarks/time_step_study.py --json [--steps 0.001,0.002,0.005,0.01]
        [--positions 16] [--mode expert|policy] [--policy policies/pour.pt] [--workers 1]

For each plant time step the same held-out mug positions (the evaluation's,
conditions.heldout_positions) are poured, either by the scripted expert
(`--mode expert`, tasks/pour/expert.py GPS_POUR: no perception, the fast
check) or by a trained policy in the full closed loop (`--mode policy`, as
`objattn evaluate` runs it). Per step: k/n successes with the Wilson 95 %
interval, mean almond counts, and against the finest step the paired
per-position difference in almonds in the mug (mean and its 95 % t
interval). A step *agrees* with the finest when its success rate lies inside
the finest step's Wilson interval and the paired in-mug difference's
interval contains 0; `chosen` is the largest step that agrees (and every
finer step agrees too). CPU seconds per rollout are recorded (robust to the
load of a shared machine), with `os.getloadavg()`.

Measured (16 held-out positions, diagrams/pour.yaml):

  expert (the physics):  1 ms 16/16 [0.81, 1.00], in mug 7.62
                         2 ms 16/16, in mug 7.81 (diff +0.19 [-0.34, 0.71]) agrees
                         5 ms 16/16, in mug 7.81 (diff +0.19 [-0.30, 0.67]) agrees
                        10 ms 10/16 [0.39, 0.82], in mug 4.94 (diff -2.69 [-3.64, -1.74])
  -> chosen 5 ms (the scenario default): 10 ms spills (3.0 almonds a pour).
  policies/pour.pt:      1 ms 9/16, 2 ms 13/16, 5 ms 15/16, 10 ms 13/16; in the
                         mug 1.12 / 1.94 / 3.06 / 2.81. The policy was trained
                         by GPS on the 5 ms arm plant (ArmStepModel), so it
                         is tuned to that step's dynamics: it pours less at
                         finer steps. It is a reason to keep 5 ms, not a
                         measure of the physics (the expert's is).
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's package, whatever is installed

#: two-sided 95 % Student t quantiles by degrees of freedom (n - 1).
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
       9: 2.262, 10: 2.228, 11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120,
       17: 2.110, 18: 2.101, 19: 2.093, 20: 2.086, 24: 2.064, 29: 2.045, 31: 2.040, 63: 1.998}


def t95(dof: int) -> float:
    keys = sorted(T95)
    return T95[max([k for k in keys if k <= dof] or [1])]


def run_job(job: dict) -> dict:
    """One rollout: {'mode', 'scenario_text', 'spot', 'policy'} -> counts row."""
    import torch

    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.pour.conditions import condition_scenario

    torch.set_num_threads(1)
    scenario = load_scenario(text=job["scenario_text"])
    episode = condition_scenario(scenario, tuple(job["spot"]))
    c0, w0 = time.process_time(), time.perf_counter()
    if job["mode"] == "expert":
        from pydrake.systems.analysis import Simulator

        import drake_objattn.tasks.pour.expert as experts
        from drake_objattn.tasks.collect_demos import build_expert_rig
        from drake_objattn.tasks.pour.success import count_almonds
        from drake_objattn.timing import EPISODE_S

        rig = build_expert_rig(episode, None, pour_style=experts.GPS_POUR)
        simulator = Simulator(rig.diagram)
        simulator.AdvanceTo(EPISODE_S)
        context = rig.parts.plant.GetMyContextFromRoot(simulator.get_context())
        mug = next(p.name for p in episode.objects if p.role == "target")
        row = count_almonds(rig.parts.plant, context, rig.parts.world, mug_name=mug,
                            almond_radius=episode.held.almond_radius).as_dict()
    else:
        from drake_objattn.tasks.rollout import RolloutJob, run_rollout_job

        row = run_rollout_job(RolloutJob(policy=job["policy"], attention=job["attention"],
                                         scenario=episode, mug="brown", position=job["position"],
                                         mug_xy_yaw=tuple(job["spot"])))
        row = {k: row[k] for k in ("in_mug", "spilled", "in_bottle", "success")}
    row.update(time_step=job["time_step"], position=job["position"],
               cpu_s=round(time.process_time() - c0, 2), wall_s=round(time.perf_counter() - w0, 2))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--steps", default="0.001,0.002,0.005,0.01")
    parser.add_argument("--positions", type=int, default=16)
    parser.add_argument("--mode", choices=("expert", "policy"), default="expert")
    parser.add_argument("--policy", type=Path, default=ROOT / "policies" / "pour.pt")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import yaml

    from drake_objattn.executor import map_jobs
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.loaded_policy import beside_policy
    from drake_objattn.tasks.pour.conditions import heldout_positions
    from drake_objattn.tasks.success_cells import success_cell, wilson_interval

    base = yaml.safe_load(args.scenario_file.read_text())
    steps = sorted(float(s) for s in args.steps.split(","))
    spots = heldout_positions(load_scenario(text=yaml.safe_dump(base)), args.positions)
    attention = None
    if args.mode == "policy":
        from drake_objattn.gps.policy_net import load_policy

        extra = load_policy(args.policy).extra.get("gps", {})
        if extra.get("attention"):
            attention = str(beside_policy(extra["attention"], args.policy))
    jobs = [{"mode": args.mode, "time_step": h, "position": k, "spot": list(spot),
             "scenario_text": yaml.safe_dump({**base, "plant_time_step": h}),
             "policy": str(args.policy), "attention": attention}
            for h in steps for k, spot in enumerate(spots)]
    start = time.perf_counter()
    rows = map_jobs(run_job, jobs, workers=args.workers)
    by_step = {h: [r for r in rows if r["time_step"] == h] for h in steps}
    finest = by_step[steps[0]]
    ref_ci = wilson_interval(sum(bool(r["success"]) for r in finest), len(finest))
    table = []
    for h in steps:
        cell = success_cell(by_step[h])
        diff = np.array([r["in_mug"] for r in by_step[h]], float) - \
            np.array([r["in_mug"] for r in finest], float)
        n = len(diff)
        half = t95(n - 1) * diff.std(ddof=1) / np.sqrt(n) if n > 1 else float("inf")
        interval = [round(float(diff.mean() - half), 3), round(float(diff.mean() + half), 3)]
        rate = cell["k"] / cell["n"]
        agrees = bool(ref_ci[0] <= rate <= ref_ci[1] and interval[0] <= 0 <= interval[1])
        table.append({"time_step": h, **cell, "in_mug_diff_vs_finest": round(float(diff.mean()), 3),
                      "in_mug_diff_ci95": interval, "agrees_with_finest": agrees,
                      "cpu_s_per_rollout": round(float(np.mean([r["cpu_s"] for r in by_step[h]])), 2),
                      "wall_s_per_rollout": round(float(np.mean([r["wall_s"] for r in by_step[h]])), 2)})
    chosen = steps[0]
    for entry in table:
        if not entry["agrees_with_finest"]:
            break
        chosen = entry["time_step"]
    out = {"benchmark": "time_step_study", "mode": args.mode,
           "policy": str(args.policy.name) if args.mode == "policy" else None,
           "scenario": str(args.scenario_file.name), "positions": len(spots),
           "finest_ci95": ref_ci, "table": table, "chosen_time_step": chosen,
           "loadavg": [round(v, 2) for v in os.getloadavg()],
           "wall_s": round(time.perf_counter() - start, 1), "workers": args.workers,
           "rollouts": rows}
    print(json.dumps(out, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
