"""`objattn eval-proposals`: recall of the meta-attention on held-out scenes.

The scenes hold task objects (every mug preset, cups, each fruit, the
standing bottle, the dustpan) among clutter, none of which the proposer saw
in training (its training set is clutter only, from other seeds). A task
object counts as found at K when one of the top-K proposals has IoU >= 0.5
with its ground-truth box (the visible pixels' bounding box). The same
figures are given for the non-learned depth-segmentation baseline.
"""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from drake_objattn.perception.boxes import box_iou_np
from drake_objattn.perception.scene_shards import read_shard

IOU_THRESHOLD = 0.5


class RecallCounter:
    """Found / total per key at several K."""

    def __init__(self, ks=(10, 30)):
        self.ks = tuple(ks)
        self.found = {k: defaultdict(int) for k in self.ks}
        self.total = defaultdict(int)
        self.boxes_per_frame = []
        self.ms_per_frame = []

    def add(self, proposals: np.ndarray, gt: np.ndarray, keys_per_gt: list[list[str]], ms: float):
        self.boxes_per_frame.append(len(proposals))
        self.ms_per_frame.append(ms)
        for k in self.ks:
            iou = box_iou_np(gt, proposals[:k])
            hit = iou.max(axis=1) >= IOU_THRESHOLD if iou.size else np.zeros(len(gt), bool)
            for h, keys in zip(hit, keys_per_gt):
                for key in keys:
                    self.found[k][key] += int(h)
        for keys in keys_per_gt:
            for key in keys:
                self.total[key] += 1

    def summary(self) -> dict:
        out = {f"recall@{k}": {key: round(self.found[k][key] / n, 4)
                               for key, n in sorted(self.total.items())} for k in self.ks}
        out["objects"] = dict(sorted(self.total.items()))
        out["mean_boxes_per_frame"] = round(float(np.mean(self.boxes_per_frame)), 2)
        out["ms_per_frame"] = round(float(np.median(self.ms_per_frame)), 2)
        return out

    def merge(self, other: RecallCounter) -> None:
        for k in self.ks:
            for key, v in other.found[k].items():
                self.found[k][key] += v
        for key, v in other.total.items():
            self.total[key] += v
        self.boxes_per_frame += other.boxes_per_frame
        self.ms_per_frame += other.ms_per_frame


_PERCEPTIONS: dict = {}  # PerceptionConfig repr -> Perception, once per process


def evaluate_world(job) -> tuple:
    """(shard directory, SceneSetConfig, world, PerceptionConfig) -> (learned,
    baseline) RecallCounters of that world's frames, rendering its shard if
    it is not there yet. Runs in any worker (executor.map_jobs)."""
    from drake_objattn.perception.depth_segmentation import propose_from_depth
    from drake_objattn.perception.loaded_models import Perception
    from drake_objattn.pretraining.scene_renderer import render_shard

    directory, scenes, world, config = job
    key = repr(config)
    if key not in _PERCEPTIONS:
        _PERCEPTIONS[key] = Perception(config)
    perception = _PERCEPTIONS[key]
    shard = read_shard(render_shard(directory, scenes, world, with_depth=True))
    learned, baseline = RecallCounter(), RecallCounter()
    for i in range(len(shard)):
        keep = [j for j, fam in enumerate(shard.families[i]) if fam != "clutter"]
        gt = shard.boxes[i][keep]
        keys = [[shard.families[i][j], "all"] + ([f"mug:{shard.variants[i][j]}"]
                                                 if shard.families[i][j] == "mug" else [])
                for j in keep]
        rgb = shard.rgb[i]
        start = time.perf_counter()
        depth = shard.depth[i] if perception.uses_depth else None
        boxes, _ = perception.propose(perception.backbone_maps(rgb),
                                      (rgb.shape[1], rgb.shape[0]), depth)
        learned.add(boxes, gt, keys, 1000 * (time.perf_counter() - start))
        start = time.perf_counter()
        base_boxes, _ = propose_from_depth(shard.depth[i], shard.intrinsics,
                                           shard.camera_pose, top_n=30)
        baseline.add(base_boxes, gt, keys, 1000 * (time.perf_counter() - start))
    return learned, baseline


def evaluate_proposals(
    *,
    weights: Path,
    data_dir: Path,
    seed: int = 1000,
    num_worlds: int = 10,
    frames_per_world: int = 20,
    num_threads: int = 2,
    min_score: float | None = None,
    bf16: bool | None = None,
    progress: bool = True,
    workers: int = 1,
    occluders: bool = False,
    depth_occlusion: bool = False,
) -> dict:
    """Recall@10/30 per family of the learned proposer (run as the systems run
    it: PerceptionConfig's min_score unless given) and of the depth baseline.
    `occluders`: in half the frames a printed carton stands in front of a
    task object (random_scenes.SceneSetConfig.occluder_pool), a case the
    proposer's training scenes hold only by chance. `depth_occlusion`: the
    proposals of an attention file with depth occlusion on (NMS and the
    part rule with the depth gap, perception.loaded_models.DEPTH_OCCLUSION).
    One job per world (render if not cached, then score) through
    executor.map_jobs (`workers`); the recall does not depend on it."""
    from tqdm import tqdm

    from drake_objattn import executor
    from drake_objattn.perception.loaded_models import DEPTH_OCCLUSION, PerceptionConfig
    from drake_objattn.perception.proposal_net import load_proposal_net
    from drake_objattn.world.random_scenes import SceneSetConfig, scene_set_key

    load_proposal_net(weights)  # a wrong or broken file fails before any rendering
    scenes = SceneSetConfig(seed=seed, num_worlds=num_worlds, frames_per_world=frames_per_world,
                            task_objects=True, occluder_pool=3 if occluders else 0)
    directory = Path(data_dir) / f"eval_{scene_set_key(scenes)}"
    directory.mkdir(parents=True, exist_ok=True)
    # Run the proposer exactly as the RegionProposer system does.
    config = PerceptionConfig(proposer_weights=str(weights), num_threads=num_threads)
    if min_score is not None:
        config.min_score = min_score
    if bf16 is not None:
        config.bf16 = bf16
    if depth_occlusion:
        for name, value in DEPTH_OCCLUSION.items():
            setattr(config, name, value)
    learned, baseline = RecallCounter(), RecallCounter()
    bar = tqdm(total=num_worlds, desc="evaluate", unit="world", disable=not progress)
    jobs = [(directory, scenes, world, config) for world in range(num_worlds)]
    results = executor.map_jobs(evaluate_world, jobs, workers=workers,
                                on_done=lambda _: bar.update(1))
    bar.close()
    frames = 0
    for result in results:
        if isinstance(result, executor.JobFailure):
            continue
        learned.merge(result[0])
        baseline.merge(result[1])
        frames += len(result[0].ms_per_frame)
    return {
        "benchmark": "eval_proposals",
        "weights": str(weights),
        "frames": frames,
        "iou_threshold": IOU_THRESHOLD,
        "scene_seed": seed,
        "occluders": bool(occluders),
        "depth_occlusion": bool(depth_occlusion),
        "nms_iou": config.nms_iou,
        "depth_gap": config.depth_gap,
        "min_score": config.min_score,
        "bf16": config.bf16,
        "num_threads": config.num_threads,
        "learned_rpn": learned.summary(),
        "depth_segmentation_baseline": baseline.summary(),
        **executor.describe(workers),
        "failed_jobs": executor.failures(results),
    }
