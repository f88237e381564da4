"""Real-time factor of the closed loop: camera + perception at 10 Hz,
attention + policy at 20 Hz, the pour scene; and evaluation throughput.

    python benchmarks/closed_loop_speed.py --json [--duration 3] [--repeats 3] [--policy FILE]
        [--rollouts 8] [--throughput inprocess:1,spawn:2,ray:2]

Throughput: `evaluate_policy` (the `objattn evaluate` call) of the shipped
policy (or --policy) over --rollouts held-out positions, once per engine and
worker count, in rollouts per minute of wall time (Ray's start-up included;
the machine's load average is recorded, since it is shared); the rows of
every engine are checked to be identical.

Without --policy an untrained 4x80 network (seeded) drives the arm with
small torques (--torque_scale): the cost of perception, attention and policy
does not depend on the weights; large random torques would add contact work. The attention is
attention/pour_brown.pt; with --policy, the one the policy file names (the sweep:
`--policy policies/sweep.pt --scenario_file diagrams/sweep.yaml`). The figures are
wall time (realtime_factor) and CPU time (realtime_factor_cpu: what the loop
costs, whatever else the machine runs; the load average is recorded).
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


def main() -> None:
    from drake_objattn.errors import int_at_least

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--attention", type=Path, default=None,
                        help="attention file (default: the one --policy names, else "
                             "attention/pour_brown.pt)")
    parser.add_argument("--policy", type=Path, default=None)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--repeats", type=int_at_least(1, 100), default=3,
                        help="fresh loops timed one after the other; the factors are their "
                             "medians (this machine's CPU speed drifts between runs)")
    parser.add_argument("--torque_scale", type=float, default=0.05,
                        help="output scale [N m] of the untrained network (keeps the arm near rest)")
    parser.add_argument("--baseline", action="store_true",
                        help="the real-time factor of the loop as first built too "
                             "(lazy_perception=False: discrete camera, perception every frame)")
    parser.add_argument("--rollouts", type=int, default=8,
                        help="held-out positions per throughput run (0: no throughput runs)")
    parser.add_argument("--throughput", default="inprocess:1,spawn:2,ray:2",
                        help="engine:workers of the throughput runs (ray skipped if missing)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import torch
    from pydrake.systems.analysis import Simulator

    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet
    from drake_objattn.scenario import load_scenario

    scenario = load_scenario(filename=args.scenario_file)
    if args.policy:
        from drake_objattn.tasks.loaded_policy import load_policy_for

        loaded = load_policy_for(args.policy, scenario, args.attention)
        policy, attention, perception = loaded.policy, loaded.attention_model, loaded.perception
    else:
        policy = PolicyNet(PolicyConfig(num_vectors=1), generator=torch.Generator().manual_seed(0))
        policy.set_normalization(np.zeros(24), np.ones(24), np.full(7, args.torque_scale))
        attention = load_attention(args.attention or ROOT / "attention" / "pour_brown.pt")
        perception = perception_for(attention)

    def run(lazy: bool):
        loop = MakeClosedLoopDiagram(scenario, perception=perception,
                                     attention_model=attention, policy=policy,
                                     lazy_perception=lazy)
        simulator = Simulator(loop.diagram)
        simulator.Initialize()
        simulator.AdvanceTo(0.1)  # warm-up: first renders and backbone passes
        start, cpu0 = time.perf_counter(), time.process_time()
        simulator.AdvanceTo(0.1 + args.duration)
        return loop, simulator, time.perf_counter() - start, time.process_time() - cpu0

    baseline = None
    if args.baseline:
        _, _, b_wall, b_cpu = run(False)
        baseline = {"realtime_factor": round(args.duration / b_wall, 3),
                    "realtime_factor_cpu": round(args.duration / b_cpu, 3)}
    runs = [run(True) for _ in range(args.repeats)]
    walls, cpus = [r[2] for r in runs], [r[3] for r in runs]
    loop, simulator = runs[-1][0], runs[-1][1]
    wall, cpu = float(np.median(walls)), float(np.median(cpus))
    context = simulator.get_context()
    from drake_objattn.host_speed import reference_ms

    result = {
        "benchmark": "closed_loop_speed",
        "scenario": str(args.scenario_file.name),
        "simulated_s": args.duration,
        "wall_s": round(wall, 3),
        "realtime_factor": round(args.duration / wall, 3),
        "realtime_factor_cpu": round(args.duration / cpu, 3),
        "repeats": args.repeats,
        "realtime_factor_runs": [round(args.duration / w, 3) for w in walls],
        "realtime_factor_cpu_runs": [round(args.duration / c, 3) for c in cpus],
        "policy": str(args.policy) if args.policy else "untrained (seeded)",
        "task": scenario.task,
        "camera_hz": scenario.camera.fps,
        "policy_hz": 20.0,
        "terminated": bool(loop.diagram.GetOutputPort("policy.terminated").Eval(context)[0]),
        "goal_realtime_factor": 4.0,
        "baseline_lazy_perception_off": baseline,
        "loadavg": [round(v, 2) for v in os.getloadavg()],
        "host_reference_ms": reference_ms(),
    }
    from drake_objattn.provenance import script_made_by

    result["made_by"] = script_made_by(__file__, sys.argv[1:])
    if args.rollouts > 0:
        result["throughput"] = throughput(args, scenario)
    print(json.dumps(result, indent=None if args.json else 2))


def throughput(args, scenario) -> list[dict]:
    """Rollouts per minute of evaluate_policy per engine:workers."""
    from drake_objattn import executor
    from drake_objattn.tasks.evaluate_policy import evaluate_policy

    policy = args.policy or ROOT / "policies" / "pour.pt"
    out, reference = [], None
    for spec in args.throughput.split(","):
        engine, _, workers = spec.partition(":")
        workers = int(workers or 1)
        if engine == "ray":
            try:
                import ray  # noqa: F401
            except ImportError:
                out.append({"executor": engine, "workers": workers, "skipped": executor.RAY_MISSING})
                continue
        load = [round(v, 2) for v in os.getloadavg()]
        executor.configure(engine)
        start = time.perf_counter()
        result = evaluate_policy(policy, scenario, mugs=["brown"], positions=args.rollouts,
                                 progress=False, workers=workers)
        wall = time.perf_counter() - start
        rows = [{k: r[k] for k in ("position", "in_mug", "spilled", "in_bottle", "nu")
                 if k in r} for r in result["rollouts"]]
        reference = reference or rows
        out.append({"executor": engine, "workers": workers, "rollouts": len(rows),
                    "wall_s": round(wall, 1), "rollouts_per_min": round(60 * len(rows) / wall, 1),
                    "realtime_factor_mean": result["realtime_factor_mean"],
                    "success": result["cells"]["brown"], "rows_identical": rows == reference,
                    "loadavg_before": load, "loadavg_after": [round(v, 2) for v in os.getloadavg()]})
    executor.configure("auto")
    executor.shutdown_ray()
    return out


if __name__ == "__main__":
    main()
