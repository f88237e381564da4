"""Tool-frame drift under zero commanded torque, per counterbalance mode.

    python benchmarks/arm_drift.py --json [--seconds 2] [--scenario_file diagrams/pour.yaml]

Prints, for gravity_off / compensation / none, the drift [mm] of
r_gripper_tool_frame after `seconds`, with the scenario's held bottle and
almonds, and without almonds.
"""

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def drift_mm(scenario, seconds: float) -> float:
    from pydrake.systems.analysis import Simulator

    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.world.pr2 import TOOL_FRAME

    station = MakeObjAttnDiagram(scenario)
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    station.diagram.GetInputPort("pr2.actuation").FixValue(context, np.zeros(7))
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    tool = station.world.pr2.frame(TOOL_FRAME)
    p0 = plant.CalcRelativeTransform(plant_context, plant.world_frame(), tool).translation()
    simulator.AdvanceTo(seconds)
    p1 = plant.CalcRelativeTransform(plant_context, plant.world_frame(), tool).translation()
    return float(1000 * np.linalg.norm(p1 - p0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--json", action="store_true", help="one-line JSON")
    args = parser.parse_args()

    from drake_objattn.scenario import load_scenario

    result = {"benchmark": "arm_drift", "seconds": args.seconds, "drift_mm": {}}
    for mode in ("gravity_off", "compensation", "none"):
        for almonds in (True, False):
            scenario = load_scenario(filename=args.scenario_file)
            scenario.pr2.counterbalance = mode
            if not almonds:
                scenario.held.num_almonds = 0
            key = f"{mode}{'' if almonds else '_no_almonds'}"
            result["drift_mm"][key] = round(drift_mm(scenario, args.seconds), 3)
    result["num_almonds"] = load_scenario(filename=args.scenario_file).held.num_almonds
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
