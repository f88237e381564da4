"""Almond counts of the scripted pouring expert (the paper's success check).

    python benchmarks/expert_pour.py --json [--episodes 4] [--style demo|gps]

Runs the demonstrator of tasks/pour/expert.py (with perception in the loop, as
`collect-demos` does) for 7 s per episode on diagrams/pour.yaml scenes and
counts the almonds in the mug, spilled and still in the bottle.
"""

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--style", choices=("demo", "gps"), default="gps",
                        help="DEMO_POUR (the attention demos) or GPS_POUR (the GPS nominal)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from pydrake.systems.analysis import Simulator

    import drake_objattn.tasks.pour.expert as experts
    from drake_objattn.scenario import load_scenario
    from drake_objattn.systems.perception import Perception
    from drake_objattn.tasks.collect_demos import build_expert_rig, episode_scenario
    from drake_objattn.tasks.pour.success import count_almonds

    style = experts.GPS_POUR if args.style == "gps" else experts.DEMO_POUR
    perception = Perception()
    scenario = load_scenario(filename=args.scenario_file)
    rows = []
    for k in range(args.episodes):
        episode = episode_scenario(scenario, k)
        rig = build_expert_rig(episode, perception, pour_style=style)
        simulator = Simulator(rig.diagram)
        simulator.AdvanceTo(7.0)
        context = rig.parts.plant.GetMyContextFromRoot(simulator.get_context())
        rows.append(count_almonds(rig.parts.plant, context, rig.parts.world, mug_name="mug",
                                  almond_radius=episode.held.almond_radius).as_dict())
    result = {"benchmark": "expert_pour", "style": args.style, "tilt": style.tilt, "episodes": rows,
              "success_rate": sum(r["success"] for r in rows) / len(rows)}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
