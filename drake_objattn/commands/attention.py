"""`objattn` commands of the task-specific attention W: demonstrations, training, evaluation, overlays."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from drake_objattn.commands.arguments import (
    add_executor_args,
    add_report_args,
    add_scenario_args,
    load_scenario_args,
)
from drake_objattn.errors import (
    UserError,
    float_in,
    int_at_least,
)


def cmd_collect_demos(args) -> int:
    from drake_objattn.tasks.collect_demos import collect_demos

    scenario = load_scenario_args(args)
    text = args.scenario_text if args.scenario_text is not None else args.scenario_file.read_text()
    from drake_objattn.perception.loaded_models import Perception

    config = feature_config(args.features)
    summary = collect_demos(scenario, num=args.num, out=args.out, scenario_text=text,
                            perception=Perception(config), with_rgb=args.rgb,
                            progress=not args.quiet, workers=args.workers)
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def feature_config(features: str):
    """--features -> PerceptionConfig (UserError naming the option)."""
    mode, _, rest = features.partition(":")
    stage, _, size = rest.partition(":")
    if mode == "shared" and (stage or "16").isdigit() and not size:
        from drake_objattn.perception.loaded_models import PerceptionConfig

        return PerceptionConfig(feature_mode="shared", feature_stages=[int(stage or 16)])
    if mode == "context" and stage in ("head", "logits") and size.isdigit() \
            and 32 <= int(size) <= 512:
        from drake_objattn.perception.loaded_models import PerceptionConfig

        return PerceptionConfig(feature_mode="context", feature_stages=[stage],
                                feature_crop_size=int(size))
    raise UserError(f"--features {features!r} must be shared[:16] or "
                    "context:head|logits:SIZE with SIZE in [32, 512] (e.g. context:head:224)")


def parse_box(text: str):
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
        features[0] = feature_of_box(np.ascontiguousarray(bgr[..., ::-1]), parse_box(args.box),
                                     perception=perception)
    if args.init_object:
        from drake_objattn.perception.boxes import gt_boxes_from_label
        from drake_objattn.tasks.evaluate_attention import scene_frame

        rgb, label, station, _ = scene_frame(load_scenario_args(args), perception)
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


def _vector_names(args) -> list[str] | None:
    """--names; else each vector --init_object initialises is named after its
    object (the --init_crop vector and the rest vectorN); else None (a
    finetuned file keeps its --init's names, a new one gets vectorN)."""
    if args.names:
        return args.names.split(",")
    if not args.init_object:
        return None
    names = [f"vector{j}" for j in range(args.vectors)]
    for j, name in enumerate(args.init_object, start=int(args.init_crop is not None)):
        names[j] = name
    return names


def cmd_train_attention(args) -> int:
    from drake_objattn.attention.pipeline import train_attention_from_demos

    summary = train_attention_from_demos(
        args.demos, out=args.out, vectors=args.vectors, seed=args.seed, steps=args.steps,
        init=args.init, init_features=_init_features(args, args.vectors),
        vector_names=_vector_names(args), progress=not args.quiet,
        objectness_prior=args.objectness_prior,
        depth_occlusion=None if args.depth_occlusion is None else bool(args.depth_occlusion))
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def cmd_eval_attention(args) -> int:
    from drake_objattn.tasks.evaluate_attention import evaluate_attention

    scenario = load_scenario_args(args)
    if args.along_policy is not None and scenario.task != "sweep":
        raise UserError(f"--along_policy {args.along_policy}: the attention along a policy's "
                        f"rollouts is judged for a sweep scenario (the pour latches nu on its "
                        f"first frame, which the figure without it judges); the scenario is "
                        f"a {scenario.task} scenario")
    result = evaluate_attention(args.attention, scenario, episodes=args.episodes,
                                targets=args.targets.split(",") if args.targets else None,
                                progress=not args.quiet, workers=args.workers,
                                warn=lambda m: print(f"objattn eval-attention: warning: {m}",
                                                     file=sys.stderr))
    if args.along_policy is not None:
        from drake_objattn.tasks.evaluate_sweep import evaluate_sweep

        swept = evaluate_sweep(args.along_policy, scenario, positions=args.episodes,
                               attention=args.attention, progress=not args.quiet,
                               workers=args.workers)
        (cell,) = swept["cells"].values()
        result["along_policy"] = {
            "policy": str(args.along_policy), "layouts": swept["positions"],
            "split": swept["split"], "attention_frames": cell.get("attention_frames"),
            "swept": {k: cell[k] for k in ("k", "n", "ci95")}}
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def cmd_show_attention(args) -> int:
    from drake_objattn.overlays import show_attention

    meshcat = None
    if args.meshcat or args.record:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    path = show_attention(load_scenario_args(args), attention=args.attention, out=args.out, meshcat=meshcat)
    print(f"attention: {path}")
    if args.record:
        from drake_objattn.atomic_io import atomic_write

        print(f"meshcat overlay: {atomic_write(args.record, meshcat.StaticHtml())}")
    return 0


def add_parsers(sub) -> None:
    """This group's subcommands on the `objattn` parser's subparsers `sub`."""
    p = sub.add_parser("collect-demos", help="record scripted demonstrations (HDF5, robomimic layout)")
    add_scenario_args(p)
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
    add_executor_args(p)
    add_report_args(p)
    p.set_defaults(func=cmd_collect_demos)

    p = sub.add_parser("train-attention", help="learn the task-specific attention W from demos")
    add_scenario_args(p)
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
    add_report_args(p)
    p.set_defaults(func=cmd_train_attention)

    p = sub.add_parser("eval-attention", help="argmax accuracy of an attention file per variant")
    add_scenario_args(p)
    p.add_argument("--attention", type=Path, required=True)
    p.add_argument("--episodes", type=int_at_least(1, 10_000), default=50)
    p.add_argument("--targets", default=None,
                   help="object names for the vectors (default: the scenario's targets in order)")
    p.add_argument("--along_policy", type=Path, default=None,
                   help="sweep: also judge the attention at every control step along this "
                        "policy's own closed-loop rollouts (--episodes held-out layouts): the "
                        "share of frames whose attended box is on the orange and on the dustpan")
    add_executor_args(p)
    add_report_args(p)
    p.set_defaults(func=cmd_eval_attention)

    p = sub.add_parser("show-attention",
                       help="proposals (blue) and soft attention (red) on the head camera")
    add_scenario_args(p)
    p.add_argument("--attention", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True, help="PNG path")
    p.add_argument("--meshcat", action="store_true", help="also draw the overlay in Meshcat")
    p.add_argument("--record", type=Path, default=None, help="save the Meshcat overlay as HTML")
    p.set_defaults(func=cmd_show_attention)
