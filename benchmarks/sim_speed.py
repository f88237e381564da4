"""Real-time factor of the pour scene with the head camera rendering at 10 Hz.

    python benchmarks/sim_speed.py --json [--duration 3] [--scenario_file diagrams/pour.yaml]

Prints {"realtime_factor": ..., "camera_hz": 10, ...}. The camera's RGB and
label images are evaluated at every 0.1 s so the rendering is really done.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds")
    parser.add_argument("--json", action="store_true", help="print JSON only")
    args = parser.parse_args()

    from pydrake.systems.analysis import Simulator

    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.scenario import load_scenario

    scenario = load_scenario(filename=args.scenario_file)
    t0 = time.perf_counter()
    station = MakeObjAttnDiagram(scenario)
    build_s = time.perf_counter() - t0
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    station.diagram.GetInputPort("pr2.actuation").FixValue(context, np.zeros(7))
    rgb_port = station.diagram.GetOutputPort("camera.rgb_image")
    label_port = station.diagram.GetOutputPort("camera.label_image")
    simulator.Initialize()
    rgb_port.Eval(context)  # first render (VTK warm-up) is not timed
    period = 1.0 / scenario.camera.fps
    steps = int(round(args.duration / period))
    start = time.perf_counter()
    for k in range(1, steps + 1):
        simulator.AdvanceTo(k * period)
        rgb_port.Eval(context)
        label_port.Eval(context)
    wall = time.perf_counter() - start
    result = {
        "benchmark": "sim_speed",
        "scenario": str(args.scenario_file.relative_to(ROOT) if args.scenario_file.is_relative_to(ROOT) else args.scenario_file),
        "simulated_s": steps * period,
        "wall_s": round(wall, 3),
        "realtime_factor": round(steps * period / wall, 3),
        "camera_hz": scenario.camera.fps,
        "image": f"{scenario.camera.width}x{scenario.camera.height}",
        "plant_time_step": scenario.plant_time_step,
        "num_bodies": station.plant.num_bodies(),
        "build_s": round(build_s, 3),
    }
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
