"""Real-time factor of the closed loop: camera + perception at 10 Hz,
attention + policy at 20 Hz, the pour scene.

    python benchmarks/closed_loop_speed.py --json [--duration 3] [--policy FILE]

Without --policy an untrained 4x80 network (seeded) drives the arm with
small torques (--torque_scale): the cost of perception, attention and policy
does not depend on the weights; large random torques would add contact work. The attention is
attention/pour_brown.pt.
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
    parser.add_argument("--attention", type=Path, default=ROOT / "attention" / "pour_brown.pt")
    parser.add_argument("--policy", type=Path, default=None)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--torque_scale", type=float, default=0.05,
                        help="output scale [N m] of the untrained network (keeps the arm near rest)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import torch
    from pydrake.systems.analysis import Simulator

    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet, load_policy
    from drake_objattn.scenario import load_scenario

    scenario = load_scenario(filename=args.scenario_file)
    if args.policy:
        policy = load_policy(args.policy)
    else:
        policy = PolicyNet(PolicyConfig(num_vectors=1), generator=torch.Generator().manual_seed(0))
        policy.set_normalization(np.zeros(24), np.ones(24), np.full(7, args.torque_scale))
    attention = load_attention(args.attention)
    loop = MakeClosedLoopDiagram(scenario, perception=perception_for(attention),
                                 attention_model=attention, policy=policy)
    simulator = Simulator(loop.diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.1)  # warm-up: first renders and backbone passes
    start = time.perf_counter()
    simulator.AdvanceTo(0.1 + args.duration)
    wall = time.perf_counter() - start
    context = simulator.get_context()
    result = {
        "benchmark": "closed_loop_speed",
        "scenario": str(args.scenario_file.name),
        "simulated_s": args.duration,
        "wall_s": round(wall, 3),
        "realtime_factor": round(args.duration / wall, 3),
        "camera_hz": scenario.camera.fps,
        "policy_hz": 20.0,
        "terminated": bool(loop.diagram.GetOutputPort("policy.terminated").Eval(context)[0]),
        "goal_realtime_factor": 2.0,
    }
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
