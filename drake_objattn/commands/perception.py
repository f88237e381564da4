"""`objattn` commands of the meta-attention: the region proposer (and the raw-pixel baseline's conv layers) trained, evaluated and shown."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from drake_objattn.commands.arguments import (
    add_executor_args,
    add_report_args,
    add_scenario_args,
    load_scenario_args,
)
from drake_objattn.errors import (
    int_at_least,
)


def cmd_pretrain_proposals(args) -> int:
    from drake_objattn.pretraining.pretrain_proposals import PretrainConfig, pretrain_proposals

    config = PretrainConfig(seed=args.seed, num_worlds=args.num_worlds,
                            frames_per_world=args.frames_per_world, epochs=args.epochs,
                            num_threads=args.threads, negative_iou=args.negative_iou,
                            part_negatives=args.part_negatives, occluders=args.occluders)
    summary = pretrain_proposals(config, out=args.out, data_dir=args.data_dir,
                                 progress=not args.quiet)
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def cmd_pretrain_rawpixels(args) -> int:
    from drake_objattn.pretraining.pretrain_raw_pixels import RawPretrainConfig, pretrain_raw_pixels
    from drake_objattn.tasks.scenario_checks import check_pour_scenario

    scenario = load_scenario_args(args)
    check_pour_scenario(scenario)
    config = RawPretrainConfig(seed=args.seed, num_images=args.num_images, heldout=args.heldout,
                               epochs=args.epochs, num_threads=args.threads,
                               redraw_clutter_every=args.redraw_clutter_every or 0)
    summary = pretrain_raw_pixels(scenario, config, out=args.out, progress=not args.quiet,
                                  log=lambda m: print(m, file=sys.stderr))
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def cmd_eval_proposals(args) -> int:
    from drake_objattn.pretraining.eval_proposals import evaluate_proposals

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

    path = show_proposals(load_scenario_args(args), out=args.out, weights=args.weights)
    print(f"proposals: {path}")
    return 0


def add_parsers(sub) -> None:
    """This group's subcommands on the `objattn` parser's subparsers `sub`."""
    from drake_objattn.pretraining.pretrain_proposals import (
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
    add_report_args(p)
    p.set_defaults(func=cmd_pretrain_proposals)

    from drake_objattn.pretraining.pretrain_raw_pixels import DEFAULT_WEIGHTS as RAW_WEIGHTS
    from drake_objattn.pretraining.pretrain_raw_pixels import RawPretrainConfig

    raw = RawPretrainConfig()
    p = sub.add_parser("pretrain-rawpixels",
                       help="the raw-pixel baseline's conv layers, pretrained to regress the "
                            "training mug's position from rendered head-camera frames")
    add_scenario_args(p)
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
    add_report_args(p)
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
    add_executor_args(p)
    add_report_args(p)
    p.set_defaults(func=cmd_eval_proposals)

    p = sub.add_parser("show-proposals",
                       help="draw the proposals (blue) on the head-camera image as PNG")
    add_scenario_args(p)
    p.add_argument("--out", type=Path, required=True, help="PNG path")
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    p.set_defaults(func=cmd_show_proposals)
