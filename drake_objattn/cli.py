"""The `objattn` command.

    objattn simulate --scenario_file diagrams/pour.yaml --duration 2 \\
        --record results/pour.html --save_image results/pour_rgb.png
    objattn robot-info --json
    objattn draw-diagram --scenario_file diagrams/pour.yaml --out diagrams/pour.svg
    objattn pretrain-proposals            # reproduces models/perception/region_proposer.pt
    objattn eval-proposals --json         # recall@10/30 per family, vs a depth baseline
    objattn show-proposals --scenario_file diagrams/pour_clutter.yaml --out proposals.png

Every command takes the scenario as --scenario_file (YAML path), optionally
--scenario_name (a top-level key in that file) or --scenario_text (inline
YAML, overriding the file).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "pour.yaml"


def _add_scenario_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario_file", type=Path, default=DEFAULT_SCENARIO,
                        help="scenario YAML file (default: diagrams/pour.yaml)")
    parser.add_argument("--scenario_name", default=None,
                        help="top-level key of the scenario inside the file, if it holds several")
    parser.add_argument("--scenario_text", default=None,
                        help="inline YAML scenario; replaces --scenario_file")


def _load(args):
    from drake_objattn.scenario import load_scenario

    if args.scenario_text is not None:
        return load_scenario(text=args.scenario_text, name=args.scenario_name)
    return load_scenario(filename=args.scenario_file, name=args.scenario_name)


def cmd_simulate(args) -> int:
    from drake_objattn.simulate import simulate_scenario

    scenario = _load(args)
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
        print(f"meshcat: {meshcat.web_url()}")
    result = simulate_scenario(scenario, duration=args.duration, meshcat=meshcat,
                               record_path=args.record, image_path=args.save_image,
                               progress=not args.quiet)
    summary = {
        "scenario": str(args.scenario_file if args.scenario_text is None else "<text>"),
        "simulated_s": result.duration,
        "wall_s": round(result.wall_time, 3),
        "realtime_factor": round(result.realtime_factor, 3),
        "meshcat_html": str(result.html_path) if result.html_path else None,
        "rgb_image": str(result.image_path) if result.image_path else None,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"simulated {result.duration:.2f} s in {result.wall_time:.2f} s "
              f"(real-time factor {result.realtime_factor:.2f})")
        if result.html_path:
            print(f"meshcat replay: {result.html_path}")
        if result.image_path:
            print(f"head camera image: {result.image_path}")
    if args.meshcat and not args.quiet and sys.stdin.isatty():
        input("Meshcat is serving; press Enter to quit.")
    return 0


def cmd_robot_info(args) -> int:
    from drake_objattn.robot_info import robot_info

    info = robot_info(_load(args))
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for joint in info["actuated_joints"]:
            print(f"{joint['name']:<24} effort {joint['effort_limit']:>5} N m  "
                  f"limits {joint['lower']}, {joint['upper']}")
        print(f"r_gripper_tool_frame in torso_lift_link at q=0: "
              f"{info['tool_frame_in_torso_at_q0']['xyz']}")
        print(f"head camera in world: {info['head_camera']['X_WC']}")
    return 0


def cmd_draw_diagram(args) -> int:
    from drake_objattn.atomic_io import atomic_write
    from drake_objattn.diagram import MakeObjAttnDiagram

    dot = shutil.which("dot")
    if dot is None:
        raise SystemExit("draw-diagram needs Graphviz's `dot` (apt-get install graphviz)")
    station = MakeObjAttnDiagram(_load(args))
    graph = station.diagram.GetGraphvizString(max_depth=1)
    svg = subprocess.run([dot, "-Tsvg"], input=graph.encode(), capture_output=True, check=True)
    path = atomic_write(args.out, svg.stdout)
    print(f"diagram: {path}")
    return 0


def cmd_pretrain_proposals(args) -> int:
    from drake_objattn.learning.pretrain_proposals import PretrainConfig, pretrain_proposals

    config = PretrainConfig(seed=args.seed, num_worlds=args.num_worlds,
                            frames_per_world=args.frames_per_world, epochs=args.epochs,
                            num_threads=args.threads)
    summary = pretrain_proposals(config, out=args.out, data_dir=args.data_dir,
                                 progress=not args.quiet)
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def cmd_eval_proposals(args) -> int:
    from drake_objattn.learning.eval_proposals import evaluate_proposals

    result = evaluate_proposals(weights=args.weights, data_dir=args.data_dir, seed=args.seed,
                                num_worlds=args.num_worlds,
                                frames_per_world=args.frames_per_world,
                                num_threads=args.threads, progress=not args.quiet)
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def cmd_show_proposals(args) -> int:
    from drake_objattn.overlays import show_proposals

    path = show_proposals(_load(args), out=args.out, weights=args.weights)
    print(f"proposals: {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="objattn", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="simulate a scenario with zero arm torque")
    _add_scenario_args(p)
    p.add_argument("--duration", type=float, default=None,
                   help="simulated seconds (default: the scenario's simulation_duration)")
    p.add_argument("--meshcat", action="store_true", help="serve the scene in Meshcat live")
    p.add_argument("--record", type=Path, default=None,
                   help="write a self-contained Meshcat HTML replay to this path")
    p.add_argument("--save_image", type=Path, default=None,
                   help="write the final head-camera RGB image (PNG) to this path")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no prompt")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("robot-info", help="the PR2 model's joints, tool frame and head camera")
    _add_scenario_args(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_robot_info)

    p = sub.add_parser("draw-diagram", help="write the diagram's Graphviz picture as SVG")
    _add_scenario_args(p)
    p.add_argument("--out", type=Path, required=True, help="SVG path, e.g. diagrams/pour.svg")
    p.set_defaults(func=cmd_draw_diagram)

    from drake_objattn.learning.pretrain_proposals import (
        DEFAULT_DATA_DIR,
        DEFAULT_WEIGHTS,
        PretrainConfig,
    )

    defaults = PretrainConfig()
    p = sub.add_parser("pretrain-proposals",
                       help="render clutter-only scenes and train the region proposer")
    p.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS, help="weights file to write")
    p.add_argument("--data_dir", type=Path, default=DEFAULT_DATA_DIR,
                   help="where rendered scene shards are cached (a rerun resumes)")
    p.add_argument("--seed", type=int, default=defaults.seed, help="the one random seed")
    p.add_argument("--num_worlds", type=int, default=defaults.num_worlds,
                   help="rendered worlds (table, lights, camera, object pool)")
    p.add_argument("--frames_per_world", type=int, default=defaults.frames_per_world)
    p.add_argument("--epochs", type=int, default=defaults.epochs)
    p.add_argument("--threads", type=int, default=defaults.num_threads, help="torch threads")
    p.add_argument("--json", action="store_true", help="one-line JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_pretrain_proposals)

    p = sub.add_parser("eval-proposals",
                       help="recall of the proposer (and a depth baseline) on held-out scenes")
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    p.add_argument("--data_dir", type=Path, default=DEFAULT_DATA_DIR)
    p.add_argument("--seed", type=int, default=1000, help="seed of the held-out scenes")
    p.add_argument("--num_worlds", type=int, default=10)
    p.add_argument("--frames_per_world", type=int, default=20)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--json", action="store_true", help="one-line JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_eval_proposals)

    p = sub.add_parser("show-proposals",
                       help="draw the proposals (blue) on the head-camera image as PNG")
    _add_scenario_args(p)
    p.add_argument("--out", type=Path, required=True, help="PNG path")
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    p.set_defaults(func=cmd_show_proposals)
    return parser


def main(argv: list[str] | None = None) -> int:
    from drake_objattn.scenario import ScenarioError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, FileNotFoundError, ValueError) as e:
        print(f"objattn {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
