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

import re
from collections import defaultdict

import numpy as np

EVAL_SEED_OFFSET = 10_000
IOU = 0.5
#: the name train-attention gives a vector nothing named: paired by position
GENERIC_NAME = re.compile(r"vector\d+")


def _iou(a, b) -> float:
    from drake_objattn.perception.boxes import box_iou_np

    return float(box_iou_np(np.asarray(a, float).reshape(1, 4), np.asarray(b, float).reshape(1, 4))[0, 0])


def scene_frame(scenario, perception):
    """(rgb, label, station, hypotheses) of the scenario's first frame (its
    depth image too, when the perception reads depth)."""
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.simulate import render_depth, render_now

    station = MakeObjAttnDiagram(scenario)
    context = station.diagram.CreateDefaultContext()
    rgb, label = render_now(station, context)
    depth = render_depth(station, context) if getattr(perception, "uses_depth", False) else None
    return rgb, label, station, perception.hypotheses(rgb, depth)


def pair_targets(attention_path, names, scenario, targets, m: int, *, warn=None) -> list[str]:
    """The scenario object each of the m vectors is scored on: --targets, or
    the scenario's role-target objects in order (as many as there are
    vectors). A vector named after another target (swapped order) is an
    error; a generic name (vectorN) is paired by position with a warning; any
    other name that matches neither its target's name, kind nor variants is
    an error unless --targets pairs them explicitly (then a warning)."""
    objects = {o.name: o for o in scenario.objects}
    given = targets is not None
    if targets is None:
        targets = [o.name for o in scenario.objects if o.role == "target"]
    if len(targets) != m:
        source = "--targets" if given else "the scenario's role-target objects"
        raise ValueError(f"{attention_path} has {m} vector(s) {names or ''} but {source} are "
                         f"{len(targets)}: {targets!r}; give --targets with {m} object name(s)")
    unknown = [t for t in targets if t not in objects]
    if unknown:
        raise ValueError(f"--targets {unknown!r} are not objects of the scenario "
                         f"(objects: {sorted(objects)})")
    if names and len(names) == m:
        for j, (name, target) in enumerate(zip(names, targets)):
            obj = objects[target]
            aliases = {obj.name, obj.kind, obj.variant, *obj.variant_choices}
            if name in aliases:
                continue
            if name in targets:
                raise ValueError(f"{attention_path}: vector {j} is named {name!r} but would be "
                                 f"scored on {target!r}; give --targets in the vectors' order "
                                 f"{list(names)}")
            if GENERIC_NAME.fullmatch(name):
                if warn is not None:
                    warn(f"vector {j} of {attention_path} has the generic name {name!r}: scored on "
                         f"{target!r}, target {j} of the scenario (train-attention --names "
                         "names the vectors)")
                continue
            what = f"{target!r} ({obj.kind} {obj.variant or ', '.join(obj.variant_choices)})"
            if not given:
                raise ValueError(f"{attention_path}: vector {j} is named {name!r}, the scenario's "
                                 f"target {j} is {what}: not the object it was trained on? Give "
                                 f"--targets {','.join(targets)} to score it on them anyway")
            if warn is not None:
                warn(f"vector {j} {name!r} of {attention_path} is scored on {what} as --targets "
                     "says (the names differ)")
    return list(targets)


def score_episode(job) -> dict:
    """One eval-attention episode (attention path, scenario, k, targets) ->
    {'total', 'correct', 'confusions'} counts of its first frame. Runs in
    any worker (executor.map_jobs); the episode's seed is in the job."""
    import torch

    from drake_objattn.attention.pipeline import attention_and_perception
    from drake_objattn.perception.boxes import gt_boxes_from_label
    from drake_objattn.tasks.collect_demos import episode_scenario

    attention_path, scenario, k, targets = job
    torch.set_num_threads(1)
    model, perception = attention_and_perception(attention_path)
    episode = episode_scenario(scenario, EVAL_SEED_OFFSET + k)
    rgb, label, station, hypotheses = scene_frame(episode, perception)
    objects = station.world.objects
    gt = gt_boxes_from_label(label, objects)
    _, _, index, _ = model.hard_attention(hypotheses.features, hypotheses.normalized_boxes(),
                                          hypotheses.scores)
    out = {"total": {}, "correct": {}, "confusions": {}}
    for j, name in enumerate(targets):
        if name not in objects:
            raise ValueError(f"target {name!r} is not an object of the scenario "
                             f"(objects: {sorted(objects)})")
        if np.isnan(gt[name]).any():
            continue  # the target is not visible in this frame
        key = f"{name}:{objects[name].variant or objects[name].kind}"
        out["total"][key] = out["total"].get(key, 0) + 1
        if index[j] < 0:
            continue
        box = hypotheses.boxes[index[j]]
        hit = _iou(box, gt[name]) >= IOU
        out["correct"][key] = out["correct"].get(key, 0) + int(hit)
        others = [obj for other, obj in objects.items()
                  if other != name and not np.isnan(gt[other]).any()
                  and _iou(box, gt[other]) >= IOU]
        # a user mesh by its name (it has no variant); a box that matches no
        # object (a part of one, or several merged) as "no object"
        whats = [obj.name if obj.kind == "mesh" else (obj.variant or obj.kind) for obj in others]
        for what in whats if others or hit else ["no object"]:
            c = f"{name}->{what}"
            out["confusions"][c] = out["confusions"].get(c, 0) + 1
    return out


def evaluate_attention(attention_path, scenario, *, episodes: int = 50, targets=None,
                       perception=None, progress: bool = True, warn=None,
                       workers: int = 1) -> dict:
    """Argmax accuracy per target variant over `episodes` first frames; the
    episodes run through executor.map_jobs (`workers`), the figures do not
    depend on how."""
    from tqdm import tqdm

    from drake_objattn import executor
    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import attention_and_perception

    if episodes <= 0:
        raise ValueError(f"episodes={episodes!r} must be > 0")
    model = load_attention(attention_path)
    m = model.config.num_vectors
    targets = pair_targets(attention_path, model.extra.get("vector_names"), scenario, targets, m,
                           warn=warn)
    attention_and_perception(attention_path, model=model, perception=perception)
    correct = defaultdict(int)
    total = defaultdict(int)
    confusions = defaultdict(int)
    bar = tqdm(total=episodes, desc="eval attention", disable=not progress)
    jobs = [(str(attention_path), scenario, k, list(targets)) for k in range(episodes)]
    rows = executor.map_jobs(score_episode, jobs, workers=workers,
                             on_done=lambda _: bar.update(1))
    bar.close()
    failed = executor.failures(rows)
    for row in rows:
        if isinstance(row, executor.JobFailure):
            continue
        for key, v in row["total"].items():
            total[key] += v
        for key, v in row["correct"].items():
            correct[key] += v
        for key, v in row["confusions"].items():
            confusions[key] += v
    if not total:
        raise ValueError(f"no target ({', '.join(targets)}) was visible in the head camera's first "
                         f"frame of any of the {episodes} episode(s): nothing to score (is the "
                         "target on the part of the table the camera sees?)")
    per_variant = {k: round(correct[k] / total[k], 4) for k in sorted(total)}
    from drake_objattn.tasks.success_cells import wilson_interval

    cells = {k: {"k": int(correct[k]), "n": int(total[k]),
                 "ci95": wilson_interval(int(correct[k]), int(total[k]))} for k in sorted(total)}
    return {
        "benchmark": "eval_attention",
        "attention": str(attention_path),
        "vector_names": model.extra.get("vector_names"),
        "targets": targets,
        "episodes": episodes,
        "accuracy": per_variant,
        "accuracy_all": round(sum(correct.values()) / max(1, sum(total.values())), 4),
        "cells": cells,  # k/n argmaxes on the target per variant, Wilson 95 %
        "frames": dict(sorted(total.items())),
        "argmax_on_other_object": {k: round(v / max(1, sum(total.values())), 4)
                                   for k, v in sorted(confusions.items())},
        **executor.describe(workers),
        "failed_jobs": failed,
    }
