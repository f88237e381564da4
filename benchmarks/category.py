"""Does f(o) carry the object's category (mug vs cup vs fruit vs clutter), not its colour?

    python benchmarks/category.py --json [--scenes 40] [--seed 0]

Renders the first head-camera frame of cluttered pouring scenes
(`diagrams/pour_clutter.yaml`: a mug, a fruit, a cup and 4-7 random clutter
objects, each scene from its own seed). Per scene the mug is drawn from all 7
mug presets, the cup from the 3 cup presets and the fruit from the 5 fruit
kinds, so every variant appears several times. Each visible object's box is
the tight box of its label pixels (>= 20 px); the features are computed on
those ground-truth boxes, so the featurizer is judged apart from the proposer.

For every candidate f(o) it reports

* ``lovo``: leave-one-variant-out nearest-centroid accuracy over the 4
  categories mug / cup / fruit / clutter, balanced over the categories. The
  held-out variant (a mug colour, a cup colour, a fruit kind; clutter: one
  scene's clutter) is never among the centroids' members;
* ``unseen_mug_top1``: the attention's own question. With w = the mean f(o)
  of the brown mug (the training mug) and every scene whose mug is NOT brown,
  the fraction of scenes where the unseen mug has the largest w . f(o) of all
  objects in the scene (the apple, the cup and the clutter compete);
* ``apple_wins``: in those scenes, the fraction where the fruit wins;
* ``ms_per_frame``: featurizing one frame's 30 (and 10) boxes, median.

Candidates: ``shared16`` (today's f(o): the stride-16 map mean-pooled over
the box), ``shared_head`` (the 1280-channel head map pooled over the box),
and context crops: a square of ``1.3 x`` the box's longer side around its
centre (zero padded at the border), resized to S px and run through the
whole network, taking the pooled 1280-d head (``crop{S}_head``) or the 1000
ImageNet logits (``crop{S}_logits``); see the featurizer's context mode
(`drake_objattn/perception/featurizer.py`). Every vector is L2-normalised.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

MUGS = ("brown", "pink", "white", "blue", "black_and_white", "tall_green", "short_red")
CUPS = ("orange_cup", "green_cup", "purple_cup")
FRUITS = ("apple", "orange", "lemon", "lime", "apricot")
CATEGORIES = ("mug", "cup", "fruit", "clutter")


def scene_texts(num: int, seed: int) -> list[tuple[str, dict]]:
    """(scenario YAML, {object name: (category, group)}) per scene."""
    base = (ROOT / "diagrams" / "pour_clutter.yaml").read_text()
    out = []
    rng = np.random.default_rng(seed)
    for i in range(num):
        mug, cup, fruit = MUGS[i % len(MUGS)], CUPS[i % len(CUPS)], FRUITS[i % len(FRUITS)]
        text = (base.replace("random_seed: 2", f"random_seed: {int(rng.integers(2**31))}")
                .replace("variant: brown", f"variant: {mug}")
                .replace("variant: purple_cup", f"variant: {cup}")
                .replace("variant: apple", f"variant: {fruit}"))
        out.append((text, {"mug": ("mug", mug), "purple_cup": ("cup", cup),
                           "apple": ("fruit", fruit)}))
    return out


def render_scene(text: str, names: dict):
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.perception.boxes import label_box
    from drake_objattn.scenario import load_scenario
    from drake_objattn.simulate import render_now

    station = MakeObjAttnDiagram(load_scenario(text=text))
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    objs = []
    for name, obj in station.world.objects.items():
        if obj.role == "held":
            continue
        box = label_box(label, int(obj.body.index()), min_pixels=20)
        if box is None:
            continue
        cat, group = names.get(name, ("clutter", None))
        objs.append(dict(name=name, category=cat, group=group, box=box))
    return rgb, objs


def lovo_accuracy(feats, cats, groups) -> float:
    cats, groups = np.asarray(cats), np.asarray(groups)
    correct = {c: [] for c in CATEGORIES}
    for i in range(len(feats)):
        keep = groups != groups[i]
        cents = []
        for c in CATEGORIES:
            m = keep & (cats == c)
            v = feats[m].mean(0) if m.any() else np.zeros(feats.shape[1])
            cents.append(v / max(np.linalg.norm(v), 1e-12))
        correct[cats[i]].append(CATEGORIES[int(np.argmax(np.stack(cents) @ feats[i]))] == cats[i])
    return float(np.mean([np.mean(v) for v in correct.values() if v]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print only the JSON result")
    parser.add_argument("--scenes", type=int, default=42, help="number of cluttered scenes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the scene seeds")
    parser.add_argument("--sizes", default="96,128,160", help="context-crop sizes to try")
    args = parser.parse_args()

    import torch
    from tqdm import tqdm

    from drake_objattn.perception.backbone import load_efficientnet_lite0
    from drake_objattn.perception.featurizer import FeatureExtractor
    from drake_objattn.perception.featurizer_config import FeaturizerConfig

    torch.manual_seed(args.seed)
    model = load_efficientnet_lite0(num_threads=2).to(memory_format=torch.channels_last)
    extractors = {
        "shared16": FeatureExtractor(model, FeaturizerConfig(stages=(16,), bf16=True,
                                                             channels_last=True)),
        "shared_head": FeatureExtractor(model, FeaturizerConfig(stages=("head",), bf16=True,
                                                                channels_last=True)),
    }
    sizes = [int(s) for s in args.sizes.split(",")]
    candidates = ["shared16", "shared_head"] + [f"crop{s}_{k}" for s in sizes
                                                for k in ("head", "logits")]

    for s in sizes:
        for kind in ("head", "logits"):
            extractors[f"crop{s}_{kind}"] = FeatureExtractor(model, FeaturizerConfig(
                mode="context", stages=(kind,), crop_size=s, bf16=True, channels_last=True))

    def featurize(name, rgb, boxes):
        return extractors[name].features(rgb, boxes).astype(np.float64)

    feats = {c: [] for c in candidates}
    rows = []
    for s, (text, names) in enumerate(tqdm(scene_texts(args.scenes, args.seed), disable=args.json,
                                           desc="scenes")):
        rgb, objs = render_scene(text, names)
        boxes = np.stack([o["box"] for o in objs]).astype(np.float32)
        for c in candidates:
            feats[c].append(featurize(c, rgb, boxes))
        for o in objs:
            rows.append(dict(scene=s, category=o["category"],
                             group=o["group"] or f"clutter_scene{s}", variant=o["group"]))
        last = (rgb, boxes)

    cats = [r["category"] for r in rows]
    groups = [r["group"] for r in rows]
    scene_of = np.array([r["scene"] for r in rows])
    variant = np.array([str(r["variant"]) for r in rows])
    cat_arr = np.array(cats)
    result = {"scenes": args.scenes, "objects": len(rows),
              "per_category": {c: int((cat_arr == c).sum()) for c in CATEGORIES},
              "candidates": {}}
    rgb, boxes = last
    reps = np.resize(boxes, (30, 4))
    for c in candidates:
        f = np.concatenate(feats[c])
        brown = (cat_arr == "mug") & (variant == "brown")
        w = f[brown].mean(0)
        top1, apple = [], []
        for s in np.unique(scene_of):
            m = np.flatnonzero(scene_of == s)
            mug = m[cat_arr[m] == "mug"]
            if len(mug) == 0 or variant[mug[0]] == "brown":
                continue
            win = m[int(np.argmax(f[m] @ w))]
            top1.append(win == mug[0])
            apple.append(cat_arr[win] == "fruit")
        times = {}
        for n in (10, 30):
            t = []
            for _ in range(4):
                t0 = time.perf_counter()
                featurize(c, rgb, reps[:n])
                t.append(time.perf_counter() - t0)
            times[n] = round(1e3 * float(np.median(t[1:])), 1)
        result["candidates"][c] = {
            "dim": int(f.shape[1]),
            "lovo": round(lovo_accuracy(f, cats, groups), 3),
            "unseen_mug_top1": round(float(np.mean(top1)), 3),
            "unseen_mug_scenes": len(top1),
            "fruit_wins": round(float(np.mean(apple)), 3),
            "ms_10_boxes": times[10], "ms_30_boxes": times[30],
        }
        if not args.json:
            print(c, result["candidates"][c], file=sys.stderr)
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
