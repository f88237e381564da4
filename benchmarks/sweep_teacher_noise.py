"""How much torque error the sweep tolerates: the re-planning teacher in
the policy's closed loop (tasks/sweep/dagger.dagger_rollout, teacher share
1, no vision) with its torque perturbed at every control step by
N(0, (noise x each joint's effort limit)^2), on the first layouts of
DAgger's iteration 0; the labels (the teacher's torques) are not perturbed.

    python benchmarks/sweep_teacher_noise.py --layouts 8 --noise 0,0.01,0.02,0.05 --json

A policy imitating the teacher with a larger error per step than the
teacher survives as noise cannot be expected to sweep.
"""

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "sweep.yaml")
    parser.add_argument("--layouts", type=int, default=8)
    parser.add_argument("--noise", default="0,0.01,0.02,0.05",
                        help="comma-separated noise levels (shares of the effort limits)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    levels = [float(v) for v in args.noise.split(",") if v]

    import torch

    from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.planning import PlanningError
    from drake_objattn.tasks.success_cells import wilson_interval
    from drake_objattn.tasks.sweep.conditions import sweep_scenario
    from drake_objattn.tasks.sweep.dagger import dagger_rollout, iteration_layouts

    torch.set_num_threads(1)
    scenario = load_scenario(filename=args.scenario_file)
    net = PolicyNet(PolicyConfig(num_vectors=0, hidden=(16,)))  # never acts: teacher share 1
    cells = []
    for noise in levels:
        swept, unreachable = [], []
        for j, poses in enumerate(iteration_layouts(scenario, args.layouts, 0)):
            try:
                out = dagger_rollout(sweep_scenario(scenario, poses), net=net,
                                     attention_model=None, perception=None, beta=1.0,
                                     noise=noise, noise_seed=(scenario.random_seed, 0, j))
                swept.append(bool(out["success"]))
            except PlanningError:
                unreachable.append(j)
        k, n = sum(swept), len(swept)
        cells.append({"noise": noise, "k": k, "n": n, "ci95": wilson_interval(k, n),
                      "per_layout": [int(s) for s in swept], "unreachable": unreachable})
    print(json.dumps({"benchmark": "sweep_teacher_noise", "scenario": str(args.scenario_file),
                      "cells": cells}, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
