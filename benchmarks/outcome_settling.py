"""When a pour's outcome is settled: the almond counts along each rollout.

    python benchmarks/outcome_settling.py --json [--mugs brown,blue] [--positions 8]
        [--step 0.25]

Runs the shipped pour policy's closed loop (what `objattn evaluate` runs,
tasks/built_loops.py) at the held-out positions and counts the almonds
(tasks/pour/success.count_almonds) every `--step` simulated seconds up to
the 5 s horizon. Prints, per rollout, the counts along it and the last time
they changed (`settled_at_s`): a rollout could stop early, with the same
outcome, only after every rollout's counts stopped changing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's package, whatever is installed

from drake_objattn.provenance import script_made_by  # noqa: E402


def counts_along(scenario, loaded, times) -> list[list[int]]:
    """[in_mug, spilled, in_bottle] at each of `times` along one rollout."""
    from pydrake.systems.analysis import Simulator

    from drake_objattn.tasks.built_loops import closed_loop_and_context
    from drake_objattn.tasks.pour.conditions import target_container
    from drake_objattn.tasks.pour.success import count_almonds

    _, station, context = closed_loop_and_context(
        scenario, policy=loaded.policy, attention_model=loaded.attention_model,
        perception=loaded.perception)
    simulator = Simulator(station.diagram, context)
    simulator.Initialize()
    plant_context = station.plant.GetMyContextFromRoot(context)
    out = []
    for t in times:
        simulator.AdvanceTo(t)
        c = count_almonds(station.plant, plant_context, station.world,
                          mug_name=target_container(scenario).name,
                          almond_radius=scenario.held.almond_radius)
        out.append([c.in_mug, c.spilled, c.in_bottle])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mugs", default="brown,blue", help="mug presets")
    parser.add_argument("--positions", type=int, default=8, help="held-out positions per mug")
    parser.add_argument("--step", type=float, default=0.25, help="simulated s between counts")
    parser.add_argument("--json", action="store_true", help="print JSON only")
    args = parser.parse_args()
    if not 0 < args.step <= 5:
        sys.exit(f"--step {args.step!r} must be in (0, 5] s")
    import torch

    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.loaded_policy import loaded_policy
    from drake_objattn.tasks.pour.conditions import condition_scenario, heldout_positions
    from drake_objattn.tasks.rollout import one_torch_thread
    from drake_objattn.timing import EPISODE_S

    one_torch_thread(torch)
    base = load_scenario(filename=ROOT / "diagrams" / "pour.yaml")
    loaded = loaded_policy(str(ROOT / "policies" / "pour.pt"),
                           str(ROOT / "attention" / "pour_brown.pt"))
    times = [round(float(t), 4) for t in np.arange(args.step, EPISODE_S + 1e-9, args.step)]
    load_before = [round(v, 2) for v in os.getloadavg()]
    rows = []
    for mug in args.mugs.split(","):
        for k, spot in enumerate(heldout_positions(base, args.positions)):
            counts = counts_along(condition_scenario(base, spot, mug_variant=mug), loaded, times)
            changed = [times[i] for i in range(1, len(times)) if counts[i] != counts[i - 1]]
            rows.append({"mug": mug, "position": k, "final": counts[-1],
                         "settled_at_s": changed[-1] if changed else times[0],
                         "counts": counts})
    out = {"made_by": script_made_by(__file__, sys.argv[1:]), "benchmark": "outcome_settling",
           "times_s": times, "count_fields": ["in_mug", "spilled", "in_bottle"],
           "latest_settled_at_s": max(r["settled_at_s"] for r in rows),
           "settled_at_s": [r["settled_at_s"] for r in rows],
           "loadavg_before": load_before,
           "loadavg_after": [round(v, 2) for v in os.getloadavg()], "rollouts": rows}
    print(json.dumps(out, indent=None if args.json else 1))


if __name__ == "__main__":
    main()
