"""Almond counts of the scripted pouring expert (the paper's success check).

    python benchmarks/expert_pour.py --json [--positions 12] [--style gps|gps_2_6|demo|all]
        [--mugs brown,tall_green]

Runs the demonstrator of tasks/pour/expert.py (InverseDynamicsController
tracking the keyframe spline; no perception, which the expert does not use)
for the GPS horizon (5 s) with the brown mug at the evaluation's held-out
positions of the scenario (default diagrams/pour.yaml), and counts the
almonds in the mug, spilled and still in the bottle. `--style all` is the
study that chose GPS_POUR (its docstring has the figures).
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    import drake_objattn.tasks.pour.expert as experts

    styles = {"gps": experts.GPS_POUR, "gps_2_6": experts.GPS_POUR_2_6,
              "demo": experts.DEMO_POUR}
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--positions", type=int, default=12)
    parser.add_argument("--style", choices=(*styles, "all"), default="gps",
                        help="GPS_POUR (the GPS nominal), GPS_POUR_2_6 (the earlier one), "
                             "DEMO_POUR (the attention demos), or all three")
    parser.add_argument("--mugs", default="",
                        help="comma-separated mug presets to pour into (default: the "
                             "scenario's own target); the expert is told each mug's height")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from pydrake.systems.analysis import Simulator

    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.collect_demos import build_expert_rig
    from drake_objattn.tasks.pour.conditions import condition_scenario, heldout_positions
    from drake_objattn.tasks.pour.success import count_almonds
    from drake_objattn.tasks.success_cells import success_cell
    from drake_objattn.timing import EPISODE_S

    scenario = load_scenario(filename=args.scenario_file)
    spots = heldout_positions(scenario, args.positions)
    results = []
    mugs = [m for m in args.mugs.split(",") if m] or [None]
    for name, mug_variant in [(s, m) for s in (styles if args.style == "all" else [args.style])
                              for m in mugs]:
        rows, start = [], time.perf_counter()
        for spot in spots:
            episode = condition_scenario(scenario, spot, mug_variant=mug_variant)
            rig = build_expert_rig(episode, None, pour_style=styles[name])
            simulator = Simulator(rig.diagram)
            simulator.AdvanceTo(EPISODE_S)
            context = rig.parts.plant.GetMyContextFromRoot(simulator.get_context())
            mug = next(p.name for p in episode.objects if p.role == "target")
            rows.append(count_almonds(rig.parts.plant, context, rig.parts.world, mug_name=mug,
                                      almond_radius=episode.held.almond_radius).as_dict())
        results.append({"style": name, "mug": mug_variant, "tilt": styles[name].tilt,
                        "mid_tilts": list(styles[name].mid_tilts), **success_cell(rows),
                        "wall_s": round(time.perf_counter() - start, 1), "rollouts": rows})
    out = {"benchmark": "expert_pour", "scenario": str(args.scenario_file),
           "positions": len(spots), "horizon_s": EPISODE_S, "styles": results,
           "in_mug_mean": float(np.mean([r["in_mug_mean"] for r in results]))}
    print(json.dumps(out, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
