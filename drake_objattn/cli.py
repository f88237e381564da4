"""The `objattn` command.

    objattn simulate --scenario_file diagrams/pour.yaml --duration 2 \\
        --record results/pour.html --save_image results/pour_rgb.png
    objattn robot-info --json
    objattn draw-diagram --scenario_file diagrams/pour.yaml --out diagrams/pour.svg
    objattn pretrain-proposals            # reproduces models/perception/region_proposer.pt
    objattn pretrain-rawpixels            # reproduces models/perception/rawpixels_brown.pt
    objattn eval-proposals --json         # recall@10/30 per family, vs a depth baseline
    objattn show-proposals --scenario_file diagrams/pour_clutter.yaml --out proposals.png

Every command takes the scenario as --scenario_file (YAML path), optionally
--scenario_name (a top-level key in that file) or --scenario_text (inline
YAML, overriding the file).
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from drake_objattn.errors import (
    UserError,
    check_input_file,
    check_output_dir,
    check_output_file,
    finite_float,
    float_in,
    int_at_least,
    layer_widths,
    scale_list,
)


def _add_scenario_args(parser: argparse.ArgumentParser) -> None:
    from drake_objattn.resources import scenario_path

    parser.add_argument("--scenario_file", type=Path, default=scenario_path("pour"),
                        help="scenario YAML file, relative to the working directory "
                             "(default: the shipped diagrams/pour.yaml)")
    parser.add_argument("--scenario_name", default=None,
                        help="top-level key of the scenario inside the file, if it holds several")
    parser.add_argument("--scenario_text", default=None,
                        help="inline YAML scenario; replaces --scenario_file")


def _add_executor_args(parser: argparse.ArgumentParser, *, workers: bool = True) -> None:
    """--workers, --executor, --ray_address of the commands that run rollouts."""
    if workers:
        parser.add_argument("--workers", type=int_at_least(1, 64), default=1,
                            help="run the jobs in this many processes (2 on this machine's "
                                 "2 cores)")
    parser.add_argument("--executor", choices=("inprocess", "spawn", "ray"), default=None,
                        help="how the jobs run: in this process, in spawned processes, or as "
                             "Ray tasks (default: in-process for 1 worker, spawned for more)")
    parser.add_argument("--ray_address", default=None,
                        help="with --executor ray: join this Ray cluster (e.g. HEAD:6379, or "
                             "'auto'); without it a local Ray starts with --workers CPUs")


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
        raise UserError("draw-diagram needs Graphviz's `dot` (apt-get install graphviz)")
    station = MakeObjAttnDiagram(_load(args))
    graph = station.diagram.GetGraphvizString(max_depth=1)
    svg = subprocess.run([dot, "-Tsvg"], input=graph.encode(), capture_output=True, check=True)
    path = atomic_write(args.out, svg.stdout)
    print(f"diagram: {path}")
    return 0


def cmd_pretrain_proposals(args) -> int:
    from drake_objattn.perception.pretrain_proposals import PretrainConfig, pretrain_proposals

    config = PretrainConfig(seed=args.seed, num_worlds=args.num_worlds,
                            frames_per_world=args.frames_per_world, epochs=args.epochs,
                            num_threads=args.threads, negative_iou=args.negative_iou,
                            part_negatives=args.part_negatives, occluders=args.occluders)
    summary = pretrain_proposals(config, out=args.out, data_dir=args.data_dir,
                                 progress=not args.quiet)
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def cmd_pretrain_rawpixels(args) -> int:
    from drake_objattn.perception.pretrain_raw_pixels import RawPretrainConfig, pretrain_raw_pixels
    from drake_objattn.tasks.evaluate_policy import check_pour_scenario

    scenario = _load(args)
    check_pour_scenario(scenario)
    config = RawPretrainConfig(seed=args.seed, num_images=args.num_images, heldout=args.heldout,
                               epochs=args.epochs, num_threads=args.threads,
                               redraw_clutter_every=args.redraw_clutter_every or 0)
    summary = pretrain_raw_pixels(scenario, config, out=args.out, progress=not args.quiet,
                                  command=_command_line(args),
                                  log=lambda m: print(m, file=sys.stderr))
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def cmd_eval_proposals(args) -> int:
    from drake_objattn.perception.eval_proposals import evaluate_proposals

    result = evaluate_proposals(weights=args.weights, data_dir=args.data_dir, seed=args.seed,
                                num_worlds=args.num_worlds,
                                frames_per_world=args.frames_per_world,
                                num_threads=args.threads, progress=not args.quiet,
                                workers=args.workers, occluders=args.occluders,
                                depth_occlusion=args.depth_occlusion)
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def cmd_show_proposals(args) -> int:
    from drake_objattn.overlays import show_proposals

    path = show_proposals(_load(args), out=args.out, weights=args.weights)
    print(f"proposals: {path}")
    return 0


def cmd_collect_demos(args) -> int:
    from drake_objattn.tasks.collect_demos import collect_demos

    scenario = _load(args)
    text = args.scenario_text if args.scenario_text is not None else args.scenario_file.read_text()
    from drake_objattn.systems.perception import Perception

    config = _feature_config(args.features)
    summary = collect_demos(scenario, num=args.num, out=args.out, scenario_text=text,
                            perception=Perception(config), with_rgb=args.rgb,
                            progress=not args.quiet, workers=args.workers)
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def _feature_config(features: str):
    """--features -> PerceptionConfig (UserError naming the option)."""
    mode, _, rest = features.partition(":")
    stage, _, size = rest.partition(":")
    if mode == "shared" and (stage or "16").isdigit() and not size:
        from drake_objattn.systems.perception import PerceptionConfig

        return PerceptionConfig(feature_mode="shared", feature_stages=[int(stage or 16)])
    if mode == "context" and stage in ("head", "logits") and size.isdigit() \
            and 32 <= int(size) <= 512:
        from drake_objattn.systems.perception import PerceptionConfig

        return PerceptionConfig(feature_mode="context", feature_stages=[stage],
                                feature_crop_size=int(size))
    raise UserError(f"--features {features!r} must be shared[:16] or "
                    "context:head|logits:SIZE with SIZE in [32, 512] (e.g. context:head:224)")


def _parse_box(text: str):
    try:
        box = [float(v) for v in text.split(",")]
    except ValueError:
        raise UserError(f"--box {text!r} must be x0,y0,x1,y1 (pixels)") from None
    if len(box) != 4 or box[2] <= box[0] or box[3] <= box[1]:
        raise UserError(f"--box {text!r} must be x0,y0,x1,y1 with x1 > x0 and y1 > y0")
    return box


def _init_features(args, vectors: int):
    """{j: f} from --init_crop/--box or --init_object (first vectors first)."""
    import cv2

    from drake_objattn.attention.pipeline import feature_of_box, perception_for_demos

    features = {}
    perception = None
    if args.init_crop is not None or args.init_object:
        perception = perception_for_demos(args.demos)  # loaded once, f(o) of the demos
    if args.init_crop is not None:
        if args.box is None:
            raise UserError("--init_crop needs --box x0,y0,x1,y1")
        bgr = cv2.imread(str(args.init_crop), cv2.IMREAD_COLOR)
        if bgr is None:
            raise UserError(f"--init_crop {args.init_crop}: not a readable image")
        features[0] = feature_of_box(np.ascontiguousarray(bgr[..., ::-1]), _parse_box(args.box),
                                     perception=perception)
    if args.init_object:
        from drake_objattn.attention.evaluate import scene_frame
        from drake_objattn.tasks.collect_demos import gt_boxes_from_label

        rgb, label, station, _ = scene_frame(_load(args), perception)
        for name in args.init_object:
            if name not in station.world.objects:
                raise UserError(f"--init_object {name!r} is not in the scenario "
                                 f"(objects: {sorted(station.world.objects)})")
            box = gt_boxes_from_label(label, {name: station.world.objects[name]})[name]
            if np.isnan(box).any():
                raise UserError(f"--init_object {name!r} is not visible in the head camera")
            features[len(features)] = feature_of_box(rgb, box, perception=perception)
    if len(features) > vectors:
        raise UserError(f"{len(features)} init crops/objects for --vectors {vectors}")
    return features or None


def cmd_train_attention(args) -> int:
    from drake_objattn.attention.pipeline import train_attention_from_demos

    summary = train_attention_from_demos(
        args.demos, out=args.out, vectors=args.vectors, seed=args.seed, steps=args.steps,
        init=args.init, init_features=_init_features(args, args.vectors),
        vector_names=args.names.split(",") if args.names else None, progress=not args.quiet,
        objectness_prior=args.objectness_prior,
        depth_occlusion=None if args.depth_occlusion is None else bool(args.depth_occlusion))
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def cmd_eval_attention(args) -> int:
    from drake_objattn.attention.evaluate import evaluate_attention

    result = evaluate_attention(args.attention, _load(args), episodes=args.episodes,
                                targets=args.targets.split(",") if args.targets else None,
                                progress=not args.quiet, workers=args.workers,
                                warn=lambda m: print(f"objattn eval-attention: warning: {m}",
                                                     file=sys.stderr))
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def cmd_show_attention(args) -> int:
    from drake_objattn.overlays import show_attention

    meshcat = None
    if args.meshcat or args.record:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    path = show_attention(_load(args), attention=args.attention, out=args.out, meshcat=meshcat)
    print(f"attention: {path}")
    if args.record:
        from drake_objattn.atomic_io import atomic_write

        print(f"meshcat overlay: {atomic_write(args.record, meshcat.StaticHtml())}")
    return 0


def _task_scenario_default(args):
    """train-policy without --scenario_file: the shipped scenario of --task
    (diagrams/pour.yaml or diagrams/sweep.yaml). A --scenario_file given is
    kept as given (a mismatch with --task is refused by the caller)."""
    from drake_objattn.resources import scenario_path

    if args.scenario_file is None:
        args.scenario_file = scenario_path(getattr(args, "task", "pour"))
    return args


#: train-policy's defaults where a flag is not given (None: MdgpsConfig's,
#: or the network's own); the sweep's recipe (tasks/sweep/gps.SWEEP_RECIPE)
#: overrides them for --task sweep.
TRAIN_DEFAULTS = {"conditions": 8, "samples": 5, "iterations": 20, "hidden": None,
                  "train_steps": None, "first_train_steps": None,
                  "dynamics_mean_residual": False}


def cmd_train_policy(args) -> int:
    from drake_objattn.gps.mdgps import MdgpsConfig
    from drake_objattn.tasks.train_policy import train_policy

    _check_policy_inputs(args)
    if args.rawpixels is not None and args.task != "pour":
        raise UserError(f"--rawpixels: the raw-pixel baseline is built for --task pour, not "
                        f"{args.task}")
    if args.redraw_layout and args.task != "pour":
        raise UserError(f"--redraw_layout: the conditions' own layouts are for --task pour, not "
                        f"{args.task}")
    if tuple(args.mug_scales) != (1.0,) and args.task != "pour":
        raise UserError(f"--mug_scales: the scaled training mugs are for --task pour, not "
                        f"{args.task}")
    from drake_objattn.tasks.evaluate_policy import check_task_scenario

    scenario = _load(_task_scenario_default(args))
    if scenario.task != args.task:
        raise UserError(f"--task {args.task}: the scenario is a {scenario.task} scenario "
                        f"(task: {scenario.task!r}); give a {args.task} --scenario_file")
    check_task_scenario(scenario)
    recipe = dict(TRAIN_DEFAULTS)
    if args.task == "sweep":
        from drake_objattn.tasks.sweep.gps import SWEEP_RECIPE

        recipe.update(SWEEP_RECIPE)
    recipe.update({k: getattr(args, k) for k in recipe if getattr(args, k) is not None})
    steps = {k: recipe[k] for k in ("train_steps", "first_train_steps") if recipe[k] is not None}
    config = MdgpsConfig(iterations=recipe["iterations"], samples=recipe["samples"],
                         dynamics_mean_residual=recipe["dynamics_mean_residual"], **steps)
    summary = train_policy(scenario, out=args.out, attention=args.attention,
                           rawpixels=args.rawpixels,
                           conditions=recipe["conditions"], seed=args.seed, config=config,
                           progress=not args.quiet, log=lambda m: print(m, file=sys.stderr),
                           workers=args.workers, mug_scales=args.mug_scales,
                           hidden=recipe["hidden"], keep_iterations=args.keep_iterations,
                           redraw_layout=args.redraw_layout, command=_command_line(args))
    if args.plot:
        from drake_objattn.plots import plot_gps_history

        summary["plot"] = str(plot_gps_history(summary["history"], args.plot,
                                               title=f"MDGPS, {args.out}"))
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def cmd_evaluate(args) -> int:
    from drake_objattn.tasks.evaluate_policy import evaluate_policy

    replay_dir = None if str(args.replay_dir).lower() == "none" else Path(args.replay_dir)
    mugs = [m for m in args.mugs.split(",") if m] if args.mugs else None
    result = evaluate_policy(args.policy, _load(args), mugs=mugs,
                             positions=args.positions, attention=args.attention,
                             replay_dir=replay_dir, overlay=args.overlay,
                             progress=not args.quiet, workers=args.workers,
                             redraw_layout=args.redraw_layout,
                             first_position=args.first_position,
                             training_layouts=args.training_layouts)
    if args.plot:
        from drake_objattn.plots import plot_success

        result["plot"] = str(plot_success(result, args.plot))
    if args.json:
        print(json.dumps(result))
        return 0
    for row in result["rollouts"]:
        if result.get("task") == "sweep":
            print(f"sweep, {row['mug']} at layout {row['position']} "
                  f"(orange x {row['layout'][0]:.3f}, y {row['layout'][1]:.3f}; dustpan x "
                  f"{row['layout'][3]:.3f}, y {row['layout'][4]:.3f}): "
                  f"{'SUCCESS' if row['success'] else 'failure'}: the orange's centre "
                  f"{row['behind_lip_m'] * 100:.1f} cm behind the lip "
                  f"(real-time factor {row['realtime_factor']:.2f})"
                  + (f"; replay {row['replay']}" if "replay" in row else ""))
            continue
        print(f"pour, {row['mug']} mug at position {row['position']} "
              f"(x {row['mug_xy_yaw'][0]:.3f}, y {row['mug_xy_yaw'][1]:.3f}): "
              f"{'SUCCESS' if row['success'] else 'failure'}: {row['in_mug']} almonds in the "
              f"mug, {row['spilled']} spilled, {row['in_bottle']} still in the bottle "
              f"(real-time factor {row['realtime_factor']:.2f})"
              + (f"; replay {row['replay']}" if "replay" in row else ""))
    if result["overlay"]:
        print(f"attention overlay: {result['overlay']}")
    if result.get("plot"):
        print(f"success plot: {result['plot']}")
    print("success: " + ", ".join(f"{mug} {rate:.0%}" for mug, rate in result["success"].items())
          + f" over {result['positions']} position(s)")
    return 0


def cmd_paper_table(args) -> int:
    from drake_objattn.paper_table import ROWS, paper_table

    if args.list:
        for row in ROWS:
            print(f"{row.key}: {row.what}: python {' '.join(row.command)}")
        return 0
    table = paper_table(Path("."), rows=args.rows.split(",") if args.rows else None,
                        force=args.force, progress=not args.quiet,
                        log=lambda m: print(m, file=sys.stderr))
    if args.json:
        print(json.dumps(table))
        return 0
    for row in table["rows"]:
        cells = "; ".join(f"{c['label']} {c['k']}/{c['n']}" for c in row["cells"])
        print(f"{row['row']}: {row['status']}" + (f": {cells}" if cells else "")
              + (f" ({row['reason']})" if row["reason"] else ""))
    print(f"table: docs/results/paper_table.md, docs/results/paper_table.json; figure "
          f"{table['figure']}; this run took {table['this_run_wall_s'] / 60:.1f} min")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="objattn", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="simulate a scenario with zero arm torque")
    _add_scenario_args(p)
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
    _add_scenario_args(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_robot_info)

    p = sub.add_parser("draw-diagram", help="write the diagram's Graphviz picture as SVG")
    _add_scenario_args(p)
    p.add_argument("--out", type=Path, required=True, help="SVG path, e.g. diagrams/pour.svg")
    p.set_defaults(func=cmd_draw_diagram)

    from drake_objattn.perception.pretrain_proposals import (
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
    p.add_argument("--num_worlds", type=int_at_least(1), default=defaults.num_worlds,
                   help="rendered worlds (table, lights, camera, object pool)")
    p.add_argument("--frames_per_world", type=int_at_least(1), default=defaults.frames_per_world)
    p.add_argument("--epochs", type=int_at_least(1), default=defaults.epochs)
    p.add_argument("--threads", type=int_at_least(1, 64), default=defaults.num_threads,
                   help="torch threads")
    p.add_argument("--negative_iou", type=float, default=defaults.negative_iou,
                   help="an anchor whose best IoU is below this is a negative")
    p.add_argument("--part_negatives", type=float, default=defaults.part_negatives,
                   help="an anchor at least this fraction inside an object's box (and not a "
                        "positive) is a negative: parts of objects are trained down (0 = off)")
    p.add_argument("--occluders", action="store_true",
                   help="stand printed cartons in front of objects in half the training frames")
    p.add_argument("--json", action="store_true", help="one-line JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_pretrain_proposals)

    from drake_objattn.perception.pretrain_raw_pixels import DEFAULT_WEIGHTS as RAW_WEIGHTS
    from drake_objattn.perception.pretrain_raw_pixels import RawPretrainConfig

    raw = RawPretrainConfig()
    p = sub.add_parser("pretrain-rawpixels",
                       help="the raw-pixel baseline's conv layers, pretrained to regress the "
                            "training mug's position from rendered head-camera frames")
    _add_scenario_args(p)
    p.add_argument("--out", type=Path, default=RAW_WEIGHTS, help="weights file to write")
    p.add_argument("--seed", type=int_at_least(0), default=raw.seed, help="the one random seed")
    p.add_argument("--num_images", type=int_at_least(2, 100000), default=raw.num_images,
                   help="rendered, labelled frames (the last --heldout are never trained on)")
    p.add_argument("--heldout", type=int_at_least(1), default=raw.heldout,
                   help="held-out frames whose regression error [mm] is recorded")
    p.add_argument("--epochs", type=int_at_least(1, 1000), default=raw.epochs)
    p.add_argument("--threads", type=int_at_least(1, 64), default=raw.num_threads,
                   help="torch threads")
    p.add_argument("--redraw_clutter_every", type=int_at_least(1, why="frames per clutter layout"),
                   default=None, metavar="K",
                   help="a new layout of the scenario's other objects and clutter every K frames, "
                        "drawn from its random_seed and the block index, every other block the "
                        "bare table (default: one world, only the mug moves)")
    p.add_argument("--json", action="store_true", help="one-line JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_pretrain_rawpixels)

    p = sub.add_parser("eval-proposals",
                       help="recall of the proposer (and a depth baseline) on held-out scenes")
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    p.add_argument("--data_dir", type=Path, default=DEFAULT_DATA_DIR)
    p.add_argument("--seed", type=int, default=1000, help="seed of the held-out scenes")
    p.add_argument("--num_worlds", type=int_at_least(1), default=10)
    p.add_argument("--frames_per_world", type=int_at_least(1), default=20)
    p.add_argument("--threads", type=int_at_least(1, 64), default=1, help="torch threads")
    p.add_argument("--occluders", action="store_true",
                   help="in half the frames a printed carton stands in front of a task object "
                        "and hides part of it")
    p.add_argument("--depth_occlusion", action="store_true",
                   help="the proposals of an attention file with depth occlusion on (NMS and "
                        "the part rule with the depth gap)")
    _add_executor_args(p)
    p.add_argument("--json", action="store_true", help="one-line JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_eval_proposals)

    p = sub.add_parser("show-proposals",
                       help="draw the proposals (blue) on the head-camera image as PNG")
    _add_scenario_args(p)
    p.add_argument("--out", type=Path, required=True, help="PNG path")
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    p.set_defaults(func=cmd_show_proposals)

    p = sub.add_parser("collect-demos", help="record scripted demonstrations (HDF5, robomimic layout)")
    _add_scenario_args(p)
    p.add_argument("--num", type=int_at_least(1, 1000), default=10,
                   help="number of demonstrations")
    p.add_argument("--out", type=Path, required=True, help="HDF5 file, e.g. demos/pour_brown.hdf5")
    p.add_argument("--rgb", action="store_true", help="also store the RGB frames (PNG)")
    p.add_argument("--features", default="context:head:224",
                   help="f(o) recorded with the demos (the attention trained on them, and "
                        "everything that runs it, uses the same): context:head:SIZE / "
                        "context:logits:SIZE (square crops of 1.3x the box through the whole "
                        "network; the default context:head:224 carries the category, see "
                        "benchmarks/category.py) or shared:16 (the stride-16 map pooled over "
                        "the box: cheap, but it encodes colour more than category)")
    _add_executor_args(p)
    p.add_argument("--json", action="store_true", help="one-line JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_collect_demos)

    p = sub.add_parser("train-attention", help="learn the task-specific attention W from demos")
    _add_scenario_args(p)
    p.add_argument("--demos", type=Path, nargs="+", required=True, help="HDF5 demo file(s)")
    p.add_argument("--out", type=Path, required=True, help="attention file, e.g. attention/pour_brown.pt")
    p.add_argument("--vectors", type=int_at_least(1, 16), default=1, help="M, one per object the task needs")
    p.add_argument("--names", default=None, help="comma-separated names of the vectors")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="the one random seed")
    p.add_argument("--steps", type=int_at_least(1, 10**6, "0 steps would write an untrained file"),
                   default=None, help="optimisation steps (default 3000)")
    p.add_argument("--objectness_prior", type=float_in(0.0, 10.0), default=None,
                   help="beta: the run-time argmax takes log p(o_i | w) + beta log objectness_i "
                        "(default 1 for a new file, the --init file's when finetuning; 0 is the "
                        "paper's plain argmax)")
    p.add_argument("--depth_occlusion", type=int, choices=(0, 1), default=None,
                   help="1: the run-time proposals and f(o) read the head camera's depth, so a "
                        "mug behind a box is neither merged with it nor featurised with it "
                        "(default 1 for a new file, the --init file's when finetuning)")
    p.add_argument("--init", type=Path, default=None, help="finetune from this attention file")
    p.add_argument("--init_crop", type=Path, default=None, help="image whose --box initialises w_0")
    p.add_argument("--box", default=None, help="x0,y0,x1,y1 pixel box in --init_crop")
    p.add_argument("--init_object", action="append", default=None,
                   help="initialise the next vector from this object of the scenario's render")
    p.add_argument("--json", action="store_true", help="one-line JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train_attention)

    p = sub.add_parser("eval-attention", help="argmax accuracy of an attention file per variant")
    _add_scenario_args(p)
    p.add_argument("--attention", type=Path, required=True)
    p.add_argument("--episodes", type=int_at_least(1, 10_000), default=50)
    p.add_argument("--targets", default=None,
                   help="object names for the vectors (default: the scenario's targets in order)")
    _add_executor_args(p)
    p.add_argument("--json", action="store_true", help="one-line JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_eval_attention)

    p = sub.add_parser("show-attention",
                       help="proposals (blue) and soft attention (red) on the head camera")
    _add_scenario_args(p)
    p.add_argument("--attention", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True, help="PNG path")
    p.add_argument("--meshcat", action="store_true", help="also draw the overlay in Meshcat")
    p.add_argument("--record", type=Path, default=None, help="save the Meshcat overlay as HTML")
    p.set_defaults(func=cmd_show_attention)
    p = sub.add_parser("train-policy", help="guided policy search (MDGPS) for the torque policy")
    _add_scenario_args(p)
    p.add_argument("--task", default="pour",
                   help="pour or sweep (sweep: default --scenario_file diagrams/sweep.yaml)")
    p.set_defaults(scenario_file=None)  # the task's own scenario (_task_scenario_default)
    p.add_argument("--attention", type=Path, default=None,
                   help="frozen attention file whose hard-argmax box nu the policy sees")
    p.add_argument("--no_vision", action="store_true", help="the baseline: nu left out")
    p.add_argument("--rawpixels", type=Path, default=None,
                   help="the raw-pixel baseline (Levine et al. 2016): this pretrain-rawpixels "
                        "file's frozen conv feature points in place of nu, a 2x40 network")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--conditions", type=int_at_least(1, 64), default=None,
                   help="mug positions (sweep: layouts) to train on (default 8; the sweep 40)")
    p.add_argument("--mug_scales", type=scale_list, default=(1.0,),
                   help="comma-separated uniform scales of the training mug, given to the "
                        "conditions in turn (e.g. 0.75,1,1.3: three rim heights)")
    p.add_argument("--iterations", type=int_at_least(1, 1000), default=None,
                   help="MDGPS iterations (default 20; the sweep 4)")
    p.add_argument("--samples", type=int_at_least(1, 100), default=None,
                   help="rollouts per condition and iteration (default 5; the sweep 2)")
    p.add_argument("--train_steps", type=int_at_least(1, 1000000), default=None,
                   help="S-step minibatch steps per iteration after the first (default 1000; "
                        "the sweep 5000)")
    p.add_argument("--first_train_steps", type=int_at_least(1, 1000000), default=None,
                   help="S-step minibatch steps of iteration 0 (default 3000; the sweep 20000)")
    p.add_argument("--hidden", type=layer_widths, default=None,
                   help="the policy's hidden-layer widths, comma-separated (default 80,80,80,80, "
                        "the paper's; the sweep 160,160,160,160; the raw-pixel baseline 40,40)")
    p.add_argument("--dynamics_mean_residual", action="store_true", default=None,
                   help="shift each C-step's local dynamics through the samples' mean "
                        "transition (what contact adds to the arm-only linearisation; "
                        "MdgpsConfig.dynamics_mean_residual)")
    p.add_argument("--plot", type=Path, default=None,
                   help="write cost, KL and step multiplier per iteration as a PNG here")
    p.add_argument("--redraw_layout", action="store_true",
                   help="pour: each condition's other objects and clutter drawn from a seed of "
                        "its own (the scenario's random_seed and the condition index), the odd "
                        "conditions the bare table (default: all share the scenario's layout)")
    p.add_argument("--keep_iterations", action="store_true",
                   help="also write the policy after every iteration (OUT's stem.itN.pt), to "
                        "rank the checkpoints with evaluate on layouts of their own")
    p.add_argument("--seed", type=int_at_least(0), default=None,
                   help="default: the scenario's random_seed")
    _add_executor_args(p)
    p.add_argument("--json", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_train_policy)

    p = sub.add_parser("evaluate", help="pour success of a policy in the closed loop, per mug")
    _add_scenario_args(p)
    p.add_argument("--policy", type=Path, required=True)
    p.add_argument("--attention", type=Path, default=None,
                   help="default: the attention file the policy was trained with")
    p.add_argument("--mugs", default=None,
                   help="comma-separated mug presets that replace the target mug in turn "
                        "(default: the scenario's own target, a mug or a container mesh)")
    p.add_argument("--positions", type=int_at_least(1, 1000), default=8,
                   help="held-out mug positions per mug")
    p.add_argument("--first_position", type=int_at_least(0, 100000), default=0,
                   help="start at this held-out position of the same draw (e.g. 16 with "
                        "--positions 32: layouts the paper table's 16 do not include)")
    p.add_argument("--redraw_layout", action="store_true",
                   help="draw the other objects (distractor mugs, clutter) afresh at each "
                        "position, from the position's own seed (default: one layout)")
    p.add_argument("--training_layouts", action="store_true",
                   help="sweep: evaluate on the policy's own GPS training layouts (from "
                        "--first_position on) instead of held-out ones")
    p.add_argument("--replay_dir", default="results/eval",
                   help="write a Meshcat replay of one rollout per mug here "
                        "(default results/eval; 'none' for no replays)")
    p.add_argument("--overlay", type=Path, default=None,
                   help="write the first rollout's attention overlay (PNG) here")
    p.add_argument("--plot", type=Path, default=None,
                   help="write the success per mug as a bar chart (PNG) here")
    _add_executor_args(p)
    p.add_argument("--json", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("paper-table",
                       help="run the paper's experiments (training what is missing) and write "
                            "docs/results/paper_table.md/.json and pouring.png")
    p.add_argument("--rows", default=None, help="comma-separated row keys (default: all; "
                                                "see --list)")
    p.add_argument("--force", action="store_true", help="rerun rows that are cached")
    p.add_argument("--list", action="store_true", help="list the rows and their commands")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper_table)

    for p in sub.choices.values():
        p.add_argument("--debug", action="store_true",
                       help="show the Python traceback of an error (for bug reports)")
    return parser


#: (option attribute, "file" | "dir") of each command's outputs: checked
#: before any work starts, so that a bad location loses no results.
OUTPUTS = {
    "simulate": [("record", "file"), ("save_image", "file")],
    "draw-diagram": [("out", "file")],
    "pretrain-proposals": [("out", "file"), ("data_dir", "dir")],
    "pretrain-rawpixels": [("out", "file")],
    "show-proposals": [("out", "file")],
    "collect-demos": [("out", "file")],
    "train-attention": [("out", "file")],  # and its checkpoint <out>.checkpoint beside it
    "show-attention": [("out", "file"), ("record", "file")],
    "train-policy": [("out", "file"), ("plot", "file")],
    "evaluate": [("replay_dir", "dir"), ("overlay", "file"), ("plot", "file")],
}
#: Input files of each command (must exist and be files).
INPUTS = {
    "eval-proposals": ["weights"],
    "show-proposals": ["weights"],
    "train-attention": ["demos", "init", "init_crop"],
    "eval-attention": ["attention"],
    "show-attention": ["attention"],
    "train-policy": ["attention", "rawpixels"],
    "evaluate": ["policy", "attention"],
}


def _interrupted_note(args) -> str:
    """What a Ctrl-C kept, and how to go on (from what is on disk now)."""
    cmd = args.command
    if cmd == "train-attention":
        checkpoint = Path(f"{args.out}.checkpoint")
        if checkpoint.is_file():
            return (f"the training checkpoint {checkpoint} (saved every 500 steps) is kept; run "
                    "the same command again to resume from it")
        return (f"{args.out} was not written and no checkpoint was saved yet (one is saved "
                "every 500 steps); running the command again starts afresh")
    if cmd == "train-policy":
        state = Path(f"{args.out}.gps_state.pt")
        if state.is_file():
            return (f"the finished MDGPS iterations are kept in {state}; run the same command "
                    "again to continue")
        return f"{args.out} was not written and no iteration had finished; nothing to resume"
    if cmd == "pretrain-proposals":
        return (f"the rendered shards and the last epoch's checkpoint in {args.data_dir} (if any) "
                "are kept; run the same command again to resume")
    if cmd == "pretrain-rawpixels":
        return (f"the rendered images (in the cache) and the last epoch's checkpoint "
                f"{args.out}.checkpoint (if any) are kept; run the same command again to resume")
    if cmd == "collect-demos":
        return f"{args.out} was not written (the demos are written when all are recorded)"
    return "no output was written; run the command again to start over"


def _check_policy_inputs(args) -> None:
    """train-policy sees exactly one of --attention, --no_vision, --rawpixels."""
    given = [name for name, on in (("--attention", args.attention is not None),
                                   ("--no_vision", args.no_vision),
                                   ("--rawpixels", args.rawpixels is not None)) if on]
    if len(given) != 1:
        raise UserError("give --attention FILE, --rawpixels FILE (the raw-pixel baseline) or "
                        "--no_vision (the baseline without nu)"
                        + (f", not {' and '.join(given)} together" if given else ""))


def precheck(args) -> None:
    """Checks that need no scenario and no model: option combinations, and
    that inputs exist and outputs can be written (before any work starts)."""
    cmd = args.command
    if cmd == "evaluate" and str(args.replay_dir).lower() == "none":
        args.replay_dir = None
    if cmd == "simulate" and args.duration is not None:
        from drake_objattn.scenario import MAX_DURATION

        if not 0 <= args.duration <= MAX_DURATION:
            raise UserError(f"--duration {args.duration:g} must be in [0, {MAX_DURATION:g}] s")
    if cmd == "collect-demos":
        _feature_config(args.features)
    if cmd == "pretrain-rawpixels" and not args.heldout < args.num_images:
        raise UserError(f"--heldout {args.heldout} must be below --num_images {args.num_images}")
    if cmd == "train-attention":
        if args.names is not None:
            names = args.names.split(",")
            if len(names) != args.vectors or not all(names) or len(set(names)) != len(names):
                raise UserError(f"--names {args.names!r} must be {args.vectors} distinct non-empty "
                                f"name(s), one per vector (--vectors {args.vectors})")
        if args.init_crop is not None:
            if args.box is None:
                raise UserError("--init_crop needs --box x0,y0,x1,y1")
            _parse_box(args.box)
        elif args.box is not None:
            raise UserError(f"--box {args.box!r} is used with --init_crop only")
        wanted = (args.init_crop is not None) + len(args.init_object or [])
        if wanted > args.vectors:
            raise UserError(f"{wanted} init crops/objects for --vectors {args.vectors}")
    if cmd == "train-policy":
        from drake_objattn.tasks.train_policy import PROBLEMS

        if args.task not in PROBLEMS:
            raise UserError(f"--task {args.task!r} is not supported ({', '.join(PROBLEMS)})")
        _check_policy_inputs(args)
    if cmd in ("eval-attention", "evaluate") and getattr(args, "targets", None) is not None:
        targets = args.targets.split(",")
        if not all(targets) or len(set(targets)) != len(targets):
            raise UserError(f"--targets {args.targets!r} must be distinct non-empty object names")
    if cmd == "paper-table" and args.rows is not None:
        from drake_objattn.paper_table import ROWS

        known = [row.key for row in ROWS]
        unknown = [k for k in args.rows.split(",") if k not in known]
        if unknown:
            raise UserError(f"--rows {args.rows!r}: unknown row(s) {', '.join(unknown)}; choose "
                            f"from {', '.join(known)}")
    if hasattr(args, "executor"):
        from drake_objattn import executor

        executor.configure(args.executor, args.ray_address)  # no Ray: one line, exit 2
    for attr in INPUTS.get(cmd, []):
        value = getattr(args, attr, None)
        for path in value if isinstance(value, list) else [value]:
            if path is not None:
                check_input_file(path, f"--{attr}")
    for attr, kind in OUTPUTS.get(cmd, []):
        value = getattr(args, attr, None)
        if value is not None:
            (check_output_file if kind == "file" else check_output_dir)(value, f"--{attr}")


def main(argv: list[str] | None = None) -> int:
    from drake_objattn.scenario import ScenarioError

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    args = build_parser().parse_args(argv)
    args.argv = argv
    if debug:  # tracebacks shown: nothing is caught
        precheck(args)
        return args.func(args)
    try:
        precheck(args)
        return args.func(args)
    except KeyboardInterrupt:
        print(f"\nobjattn {args.command}: interrupted: {_interrupted_note(args)}", file=sys.stderr)
        return 130
    except (ScenarioError, UserError, FileNotFoundError, ValueError) as e:
        print(f"objattn {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:  # permission, disk full, ... while writing or reading a file
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"objattn {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


def _command_line(args) -> str:
    """The command as given (recorded in the files it writes)."""
    return "objattn " + shlex.join(getattr(args, "argv", [args.command]))


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


if __name__ == "__main__":
    sys.exit(main())
