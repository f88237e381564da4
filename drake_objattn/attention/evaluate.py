"""`objattn eval-attention`: does the argmax of W land on the right object?

For each episode the scenario is built with its own seed (objects at new
spots, variants drawn from `variant_choices`), the head camera's first frame
goes through the real perception (proposals + f(o)), and for every attention
vector j the argmax proposal is compared with the ground-truth box of its
target (the visible pixels of the label image). Accuracy = fraction of
frames with IoU >= 0.5, per target variant. Frames where the argmax lands on
a distractor or clutter object are counted per that object's variant.
Seeds start at EVAL_SEED_OFFSET so they never coincide with demonstrations.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

EVAL_SEED_OFFSET = 10_000
IOU = 0.5


def _iou(a, b) -> float:
    from drake_objattn.perception.boxes import box_iou_np

    return float(box_iou_np(np.asarray(a, float).reshape(1, 4), np.asarray(b, float).reshape(1, 4))[0, 0])


def scene_frame(scenario, perception):
    """(rgb, label, station, hypotheses) of the scenario's first frame."""
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.simulate import render_now

    station = MakeObjAttnDiagram(scenario)
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    return rgb, label, station, perception.hypotheses(rgb)


def evaluate_attention(attention_path, scenario, *, episodes: int = 50, targets=None,
                       perception=None, progress: bool = True) -> dict:
    from tqdm import tqdm

    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.tasks.collect_demos import episode_scenario, gt_boxes_from_label

    if episodes <= 0:
        raise ValueError(f"episodes={episodes!r} must be > 0")
    model = load_attention(attention_path)
    perception = perception or perception_for(model)
    m = model.config.num_vectors
    if targets is None:
        targets = [o.name for o in scenario.objects if o.role == "target"][:m]
    if len(targets) != m:
        raise ValueError(f"{attention_path} has {m} vectors but {len(targets)} targets "
                         f"{targets!r} (give --targets name,...)")
    correct = defaultdict(int)
    total = defaultdict(int)
    confusions = defaultdict(int)
    for k in tqdm(range(episodes), desc="eval attention", disable=not progress):
        episode = episode_scenario(scenario, EVAL_SEED_OFFSET + k)
        rgb, label, station, hypotheses = scene_frame(episode, perception)
        objects = station.world.objects
        gt = gt_boxes_from_label(label, objects)
        _, _, index, _ = model.hard_attention(hypotheses.features, hypotheses.normalized_boxes())
        for j, name in enumerate(targets):
            if name not in objects:
                raise ValueError(f"target {name!r} is not an object of the scenario "
                                 f"(objects: {sorted(objects)})")
            if np.isnan(gt[name]).any():
                continue  # the target is not visible in this frame
            key = f"{name}:{objects[name].variant or objects[name].kind}"
            total[key] += 1
            if index[j] < 0:
                continue
            box = hypotheses.boxes[index[j]]
            correct[key] += int(_iou(box, gt[name]) >= IOU)
            for other, obj in objects.items():
                if other != name and not np.isnan(gt[other]).any() and _iou(box, gt[other]) >= IOU:
                    confusions[f"{name}->{obj.variant or obj.kind}"] += 1
    per_variant = {k: round(correct[k] / total[k], 4) for k in sorted(total)}
    return {
        "benchmark": "eval_attention",
        "attention": str(attention_path),
        "vector_names": model.extra.get("vector_names"),
        "targets": targets,
        "episodes": episodes,
        "accuracy": per_variant,
        "accuracy_all": round(sum(correct.values()) / max(1, sum(total.values())), 4),
        "frames": dict(sorted(total.items())),
        "argmax_on_other_object": {k: round(v / max(1, sum(total.values())), 4)
                                   for k, v in sorted(confusions.items())},
    }
