"""Evaluation throughput as a user meets it: `objattn evaluate` run as a
command, start-up included, in rollouts per minute of wall time.

    python benchmarks/evaluate_throughput.py --json [--mugs brown,pink,white,blue]
        [--positions 8] [--workers 2] [--policy policies/pour.pt]

Runs ``objattn evaluate --policy POLICY --mugs MUGS --positions N --workers W
--json`` in a child process and records its wall time, the CPU time of the
command and every worker it started (``resource.getrusage`` of the waited
children), and the machine's load average before and after (the cores are
shared: under load the wall figure falls while the CPU figure holds).
``rollouts_per_min_cpu`` is the throughput the same CPU time would give on
``--workers`` cores of its own (rollouts x 60 x workers / CPU seconds).
Each rollout's outcome (almond counts, nu) is kept, so that runs before and
after a speed change can be compared row by row (``--compare FILE``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's package, whatever is installed

from drake_objattn.provenance import script_made_by  # noqa: E402

OUTCOME_KEYS = ("mug", "position", "in_mug", "spilled", "in_bottle", "success", "nu")


def outcomes(result: dict) -> list[dict]:
    """The rows' outcome fields (what must not change with speed work)."""
    return [{k: r[k] for k in OUTCOME_KEYS if k in r} for r in result["rollouts"]]



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="policies/pour.pt", help="policy file to evaluate")
    parser.add_argument("--mugs", default="brown,pink,white,blue", help="mug presets")
    parser.add_argument("--positions", type=int, default=8, help="held-out positions per mug")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--compare", type=Path, default=None,
                        help="a JSON of this benchmark: are the rollouts' outcomes identical?")
    parser.add_argument("--json", action="store_true", help="print JSON only")
    args = parser.parse_args()

    command = ["objattn", "evaluate", "--policy", args.policy, "--mugs", args.mugs,
               "--positions", str(args.positions), "--workers", str(args.workers), "--json"]
    # `objattn` is `python -m drake_objattn.cli`: run from this checkout, its own package.
    run = [sys.executable, "-m", "drake_objattn.cli", *command[1:]]
    from drake_objattn.host_speed import reference_ms

    host = reference_ms()
    load_before = [round(v, 2) for v in os.getloadavg()]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(run, cwd=ROOT, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        sys.exit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    result = json.loads(done.stdout)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    n = len(result["rollouts"])
    out = {
        "made_by": script_made_by(__file__, sys.argv[1:]),
        "benchmark": "evaluate_throughput",
        "command": " ".join(command),
        "rollouts": n,
        "wall_s": round(wall, 1),
        "rollouts_per_min": round(60 * n / wall, 1),
        "cpu_s": round(cpu, 1),
        "cpu_s_per_rollout": round(cpu / n, 2),
        "rollouts_per_min_cpu": round(60 * n * args.workers / cpu, 1),
        "rollout_wall_s_mean": round(sum(r["wall_s"] for r in result["rollouts"]) / n, 2),
        "success_overall": result["success_overall"],
        "goal_rollouts_per_min": 60.0,
        "loadavg_before": load_before,
        "loadavg_after": [round(v, 2) for v in os.getloadavg()],
        "host_reference_ms": host,
        "outcomes": outcomes(result),
    }
    if args.compare is not None:
        reference = json.loads(args.compare.read_text())["outcomes"]
        out["outcomes_identical_to"] = {"file": str(args.compare),
                                        "identical": reference == out["outcomes"],
                                        **paired_outcomes(reference, out["outcomes"])}
    print(json.dumps(out, indent=None if args.json else 1))


def paired_outcomes(before: list, after: list) -> dict:
    """Success counts and almonds in the mug of two runs over the same
    placements: each run's k/n and the mean of the per-placement difference
    in the mug (after - before), with a normal 95 % interval."""
    import numpy as np

    pairs = [(b, a) for b, a in zip(before, after)
             if (b["mug"], b["position"]) == (a["mug"], a["position"])]
    diff = np.array([a["in_mug"] - b["in_mug"] for b, a in pairs], float)
    half = 1.96 * diff.std(ddof=1) / np.sqrt(len(diff)) if len(diff) > 1 else float("nan")
    return {"paired": len(pairs),
            "success_before": sum(bool(b["success"]) for b, _ in pairs),
            "success_after": sum(bool(a["success"]) for _, a in pairs),
            "in_mug_before_mean": round(float(np.mean([b["in_mug"] for b, _ in pairs])), 3),
            "in_mug_after_mean": round(float(np.mean([a["in_mug"] for _, a in pairs])), 3),
            "in_mug_difference_mean_ci95": [round(float(diff.mean() - half), 3),
                                            round(float(diff.mean() + half), 3)]}


if __name__ == "__main__":
    main()
