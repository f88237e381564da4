"""How much torque error each sweep plan variant survives: on the held-out
layouts its tracked plan sweeps, the same rollout with Gaussian torque noise
of `--noise` times each joint's effort limit added to the tracking torque,
held for each 50 ms control period (tasks/collect_demos.build_expert_rig
torque_noise), `--seeds` draws per layout.

    python benchmarks/sweep_plan_noise.py --variants plan,oblique15,free,left20 --noise 0.01 --first_position 500 --positions 32 --json

The network imitating a plan makes torque errors of about this size, so a
plan whose sweeps survive the noise is a nominal the policy can keep
(docs/sweeping.md, "The searching teacher"). Prints per variant the layouts
swept without noise and the noisy rollouts that still sweep, k/n with the
Wilson interval.
"""

import argparse
import json
import time
from pathlib import Path

from drake_objattn.errors import float_in, int_at_least
from drake_objattn.provenance import portable_path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "sweep.yaml")
    parser.add_argument("--variants", default="plan,oblique15",
                        help="plan variants (tasks/sweep/plan_variants.VARIANTS), comma-separated")
    parser.add_argument("--noise", type=float_in(0.0, 0.5), default=0.01,
                        help="the noise's standard deviation, a share of each joint's effort limit")
    parser.add_argument("--seeds", type=int_at_least(1, 100), default=3)
    parser.add_argument("--first_position", type=int_at_least(0), default=500)
    parser.add_argument("--positions", type=int_at_least(1, 10000), default=32)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from drake_objattn.tasks.sweep import plan_variants

    try:
        variants = plan_variants.variants_named(args.variants)
    except ValueError as e:
        parser.error(str(e))

    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.success_cells import wilson_interval
    from drake_objattn.tasks.sweep.conditions import heldout_poses, sweep_scenario

    scenario = load_scenario(filename=args.scenario_file)
    draw = heldout_poses(scenario, args.first_position + args.positions)
    layouts = range(args.first_position, args.first_position + args.positions)
    start, rows = time.perf_counter(), []
    for variant in variants:
        swept, noisy = [], []
        for k in layouts:
            episode = sweep_scenario(scenario, draw[k])
            if not plan_variants.plan_rollout(episode, variant)["success"]:
                continue
            swept.append(k)
            noisy += [plan_variants.plan_rollout(episode, variant, torque_noise=args.noise,
                                                 seed=1000 * k + s)["success"]
                      for s in range(args.seeds)]
        k_noisy = int(sum(noisy))
        rows.append({"variant": variant.name, "swept": len(swept), "layouts": args.positions,
                     "noisy": {"k": k_noisy, "n": len(noisy),
                               "ci95": wilson_interval(k_noisy, len(noisy))}})
    print(json.dumps({"benchmark": "sweep_plan_noise", "scenario": portable_path(args.scenario_file),
                      "noise": args.noise, "seeds": args.seeds,
                      "first_position": args.first_position, "positions": args.positions,
                      "variants": rows, "wall_s": round(time.perf_counter() - start, 1)},
                     indent=None if args.json else 2))


if __name__ == "__main__":
    main()
