"""`objattn` commands of the scene: simulate it, the robot's facts, the diagram's picture."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from drake_objattn.commands.arguments import (
    add_scenario_args,
    load_scenario_args,
)
from drake_objattn.errors import (
    UserError,
    finite_float,
)


def cmd_simulate(args) -> int:
    from drake_objattn.simulate import simulate_scenario

    scenario = load_scenario_args(args)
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

    info = robot_info(load_scenario_args(args))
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
        raise UserError("draw-diagram needs Graphviz's `dot` (apt-get install graphviz)")
    station = MakeObjAttnDiagram(load_scenario_args(args))
    graph = station.diagram.GetGraphvizString(max_depth=1)
    svg = subprocess.run([dot, "-Tsvg"], input=graph.encode(), capture_output=True, check=True)
    path = atomic_write(args.out, svg.stdout)
    print(f"diagram: {path}")
    return 0


def add_parsers(sub) -> None:
    """This group's subcommands on the `objattn` parser's subparsers `sub`."""
    p = sub.add_parser("simulate", help="simulate a scenario with zero arm torque")
    add_scenario_args(p)
    p.add_argument("--duration", type=finite_float, default=None,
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
    add_scenario_args(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_robot_info)

    p = sub.add_parser("draw-diagram", help="write the diagram's Graphviz picture as SVG")
    add_scenario_args(p)
    p.add_argument("--out", type=Path, required=True, help="SVG path, e.g. diagrams/pour.svg")
    p.set_defaults(func=cmd_draw_diagram)
