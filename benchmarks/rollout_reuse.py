"""CPU time of one evaluation rollout with the diagram built for it against
the diagram reused from another placement (tasks/built_loops.py).

    python benchmarks/rollout_reuse.py --json [--positions 6] [--mug brown]

Runs tasks/rollout.run_rollout_job (what every `objattn evaluate` worker
runs) on the shipped pour policy at --positions held-out positions, each
position twice in turn: once building its diagram (REUSE_DIAGRAMS off) and
once on the kept one, so the machine's load falls on both alike. Prints the
median CPU seconds (time.process_time) of each and checks that the two rows
of every position are the same but for their timing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's package, whatever is installed

from drake_objattn.provenance import script_made_by  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--positions", type=int, default=6, help="held-out positions")
    parser.add_argument("--mug", default="brown", help="mug preset")
    parser.add_argument("--json", action="store_true", help="print JSON only")
    args = parser.parse_args()

    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks import rollout
    from drake_objattn.tasks.pour.conditions import condition_scenario, heldout_positions

    base = load_scenario(filename=ROOT / "diagrams" / "pour.yaml")
    jobs = [rollout.RolloutJob(policy=str(ROOT / "policies" / "pour.pt"),
                               attention=str(ROOT / "attention" / "pour_brown.pt"),
                               scenario=condition_scenario(base, spot, mug_variant=args.mug),
                               mug=args.mug, position=k, mug_xy_yaw=tuple(spot))
            for k, spot in enumerate(heldout_positions(base, args.positions))]
    load_before = [round(v, 2) for v in os.getloadavg()]
    rollout.run_rollout_job(jobs[0])  # models loaded, a diagram kept, first-call costs paid
    cpu = {"built": [], "reused": []}
    same = []
    timing = ("wall_s", "realtime_factor")
    for job in jobs:
        rows = {}
        for mode in ("built", "reused"):
            rollout.REUSE_DIAGRAMS = mode == "reused"
            start = time.process_time()
            rows[mode] = rollout.run_rollout_job(job)
            cpu[mode].append(time.process_time() - start)
        same.append(all({k: v for k, v in rows[m].items() if k not in timing}
                        == {k: v for k, v in rows["built"].items() if k not in timing}
                        for m in rows))
    built, reused = (float(np.median(cpu[m])) for m in ("built", "reused"))
    out = {"made_by": script_made_by(__file__, sys.argv[1:]), "benchmark": "rollout_reuse", "positions": len(jobs),
           "mug": args.mug, "cpu_s_built": round(built, 3), "cpu_s_reused": round(reused, 3),
           "saved_cpu_s": round(built - reused, 3),
           "cpu_s_each": {m: [round(v, 3) for v in cpu[m]] for m in cpu},
           "rows_identical": all(same),
           "loadavg_before": load_before,
           "loadavg_after": [round(v, 2) for v in os.getloadavg()]}
    print(json.dumps(out, indent=None if args.json else 1))


if __name__ == "__main__":
    main()
