"""Which EfficientNet-Lite0 stage(s) keep mug apart from cup and orange apart from lemon?

    python benchmarks/feature_stages.py --json

Renders single-object scenes (320x240 head camera): every mug variant x 3
poses, every cup variant x 3, orange x 6, lemon x 6, lime x 3, apple x 3
(poses: x in [0.6, 0.88], y in [-0.33, 0.08], random yaw).  Each object's
box is the tight box of its label pixels.  For every stage option and both
featurizer modes (crop / shared) it reports

* ``mug_cup_lovo``: leave-one-variant-out nearest-centroid accuracy, mug vs
  cup, balanced over the two classes (the held-out variant is unseen);
* ``mug_cup_loo``: leave-one-sample-out nearest-centroid accuracy (balanced);
* ``orange_lemon_loo``: leave-one-out nearest-centroid accuracy;
* ``fruit4_loo``: leave-one-out nearest-centroid accuracy over orange / lemon
  / lime / apple;
* ``*_margin``: mean within-class cosine minus mean between-class cosine;
* ``backbone_ms``: one 320x240 frame up to the option's deepest stage.

Nearest centroid: class centroid = normalised mean of unit rows, predict the
class with the largest cosine.  Results JSON goes to stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

MUGS = ("brown", "pink", "white", "blue", "black_and_white", "tall_green", "short_red")
CUPS = ("orange_cup", "green_cup", "purple_cup")
STAGE_OPTIONS = [(8,), (16,), (32,), ("head",), (16, 32), (32, "head"), (16, "head"),
                 (16, 32, "head")]
#: "crop@S": crop mode with every crop resized to SxS (study only; far too slow
#: for 30 boxes per frame, it shows whether input resolution is what limits).
MODES = ("crop", "shared", "crop@112", "crop@224")


def sample_specs(rng: np.random.Generator) -> list[dict]:
    specs = []
    for v in MUGS:
        specs += [dict(kind="mug", variant=v, cls="mug", group=v) for _ in range(3)]
    for v in CUPS:
        specs += [dict(kind="cup", variant=v, cls="cup", group=v) for _ in range(3)]
    for v, n in (("orange", 6), ("lemon", 6), ("lime", 3), ("apple", 3)):
        specs += [dict(kind="fruit", variant=v, cls=v, group=v) for _ in range(n)]
    for s in specs:
        s["xy_yaw"] = [round(float(rng.uniform(0.60, 0.88)), 3),
                       round(float(rng.uniform(-0.33, 0.08)), 3),
                       round(float(rng.uniform(0, 360)), 1)]
    return specs


def render(spec: dict, seed: int):
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.scenario import load_scenario
    from drake_objattn.simulate import render_now

    x, y, yaw = spec["xy_yaw"]
    text = (f"held: {{kind: none}}\nrandom_seed: {seed}\nobjects: [{{name: o, kind: "
            f"{spec['kind']}, variant: {spec['variant']}, xy_yaw: [{x}, {y}, {yaw}]}}]")
    station = MakeObjAttnDiagram(load_scenario(text=text))
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    mask = label == int(station.world.objects["o"].body.index())
    if mask.sum() < 20:
        return rgb, None
    ys, xs = np.nonzero(mask)
    return rgb, np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], np.float64)


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def nearest_centroid_acc(feats, labels, groups, held_out: str, classes) -> float:
    """Balanced accuracy; held_out 'sample' or 'group' (leave-one-variant-out)."""
    labels, groups = np.asarray(labels), np.asarray(groups)
    idx = np.flatnonzero(np.isin(labels, classes))
    correct = {c: [] for c in classes}
    for i in idx:
        keep = idx[idx != i] if held_out == "sample" else idx[groups[idx] != groups[i]]
        cents = []
        for c in classes:
            members = keep[labels[keep] == c]
            cents.append(unit(feats[members].mean(0)) if len(members) else np.zeros(feats.shape[1]))
        pred = classes[int(np.argmax(np.stack(cents) @ feats[i]))]
        correct[labels[i]].append(pred == labels[i])
    return float(np.mean([np.mean(v) for v in correct.values()]))


def cosine_margin(feats, labels, classes) -> tuple[float, float, float]:
    labels = np.asarray(labels)
    idx = np.flatnonzero(np.isin(labels, classes))
    f, lab = feats[idx], labels[idx]
    cos = f @ f.T
    same = lab[:, None] == lab[None, :]
    off = ~np.eye(len(idx), dtype=bool)
    within, between = float(cos[same & off].mean()), float(cos[~same].mean())
    return within, between, within - between


def combine(per_stage: dict, option: tuple) -> np.ndarray:
    parts = [per_stage[k] for k in option]
    return parts[0] if len(parts) == 1 else unit(np.concatenate(parts, axis=1))


def backbone_ms(model, option, reps: int = 15) -> float:
    import torch

    from drake_objattn.perception.backbone import preprocess_rgb
    from drake_objattn.perception.backbone_stages import feature_stages
    x = preprocess_rgb(np.random.default_rng(0).integers(0, 256, (240, 320, 3), np.uint8))
    times = []
    with torch.inference_mode():
        for i in range(reps + 3):
            t = time.perf_counter()
            feature_stages(model, x, stages=option)
            if i >= 3:
                times.append(time.perf_counter() - t)
    return round(1e3 * float(np.median(times)), 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print JSON only")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()

    from drake_objattn.perception.backbone import load_efficientnet_lite0
    from drake_objattn.perception.featurizer import FeatureExtractor
    from drake_objattn.perception.featurizer_config import FeaturizerConfig

    log = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
    model = load_efficientnet_lite0(num_threads=args.threads)
    rng = np.random.default_rng(args.seed)
    specs = sample_specs(rng)
    stages = sorted({k for o in STAGE_OPTIONS for k in o}, key=lambda k: list(
        (2, 4, 8, 16, 32, "head")).index(k))
    def config(m, k):
        if m.startswith("crop@"):
            return FeaturizerConfig(stages=(k,), mode="crop", crop_size=int(m[5:]))
        return FeaturizerConfig(stages=(k,), mode=m)

    featurizers = {(m, k): FeatureExtractor(model, config(m, k)) for m in MODES for k in stages}
    per = {(m, k): [] for m in MODES for k in stages}
    labels, groups, sides, skipped = [], [], [], []
    t0 = time.perf_counter()
    for i, spec in enumerate(specs):
        rgb, box = render(spec, seed=100 + i)
        if box is None:
            skipped.append(spec)
            continue
        labels.append(spec["cls"])
        groups.append(spec["group"])
        sides.append(float(np.sqrt((box[2] - box[0]) * (box[3] - box[1]))))
        for (m, k), f in featurizers.items():
            per[(m, k)].append(f.features(rgb, box[None])[0])
    log(f"rendered + featurised {len(labels)} objects in {time.perf_counter() - t0:.1f} s")
    per = {key: np.stack(v) for key, v in per.items()}

    rows = []
    for option in STAGE_OPTIONS:
        ms = backbone_ms(model, option)
        for m in MODES:
            f = combine({k: per[(m, k)] for k in option}, option)
            row = {"stages": "+".join(str(k) for k in option), "mode": m,
                   "dim": int(f.shape[1]), "backbone_ms": ms}
            row["mug_cup_lovo"] = round(nearest_centroid_acc(f, labels, groups, "group",
                                                             ["mug", "cup"]), 3)
            row["mug_cup_loo"] = round(nearest_centroid_acc(f, labels, groups, "sample",
                                                            ["mug", "cup"]), 3)
            row["orange_lemon_loo"] = round(nearest_centroid_acc(
                f, labels, groups, "sample", ["orange", "lemon"]), 3)
            row["fruit4_loo"] = round(nearest_centroid_acc(
                f, labels, groups, "sample", ["orange", "lemon", "lime", "apple"]), 3)
            w, b, mg = cosine_margin(f, labels, ["mug", "cup"])
            row.update(mug_cup_within=round(w, 3), mug_cup_between=round(b, 3),
                       mug_cup_margin=round(mg, 3))
            w, b, mg = cosine_margin(f, labels, ["orange", "lemon"])
            row.update(orange_lemon_within=round(w, 3), orange_lemon_between=round(b, 3),
                       orange_lemon_margin=round(mg, 3))
            rows.append(row)
            log(f"{row['stages']:>12} {m:>8} lovo={row['mug_cup_lovo']:.3f} "
                f"loo={row['mug_cup_loo']:.3f} o/l={row['orange_lemon_loo']:.3f} "
                f"f4={row['fruit4_loo']:.3f} mc_margin={row['mug_cup_margin']:.3f} "
                f"ol_margin={row['orange_lemon_margin']:.3f} ms={ms}")
    result = {
        "benchmark": "feature_stages",
        "num_objects": len(labels),
        "counts": {c: labels.count(c) for c in sorted(set(labels))},
        "skipped": [f"{s['variant']}@{s['xy_yaw']}" for s in skipped],
        "box_side_px": {"min": round(min(sides), 1), "median": round(float(np.median(sides)), 1),
                        "max": round(max(sides), 1)},
        "threads": args.threads,
        "rows": rows,
    }
    print(json.dumps(result, indent=1 if not args.json else None))


if __name__ == "__main__":
    main()
