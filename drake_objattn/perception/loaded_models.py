"""The one adapter where the Drake systems meet torch: loaded perception models.

`Perception` holds the frozen EfficientNet-Lite0, the trained region proposal
head and the featurizer, all loaded once (by the builder or the CLI, never
inside a LeafSystem), and offers the three numpy-in/numpy-out calls the
RegionProposer and ObjectFeaturizer systems make.
"""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path

import numpy as np


@dataclasses.dataclass
class PerceptionConfig:
    """How the meta-attention and f(o) run."""

    # Trained proposal head; empty = models/perception/region_proposer.pt.
    proposer_weights: str = ""
    # Keep the top N proposals per frame (the paper used 30 at run time).
    top_n: int = 30
    # Objectness below this is not an object (an empty table gives N = 0).
    min_score: float = 0.05
    # NMS IoU at run time: low enough that an object keeps one box, not a
    # cluster of shifted copies for the attention to choose among; each kept
    # box is refined by box voting over the boxes it suppressed.
    nms_iou: float = 0.3
    # Drop proposals that are parts of a better-scoring object box (a mug's
    # handle): our clutter-trained proposer scores a handle like a torus.
    suppress_parts: bool = True
    # f(o): EfficientNet-Lite0 stages pooled (16 = the 112-channel stride-16
    # map the proposer already computes; see perception/featurizer.py).
    feature_stages: list = dataclasses.field(default_factory=lambda: [16])
    # shared (pool the frame's map), crop (one backbone pass per box) or
    # context (square context crops of every box through the whole network:
    # f(o) that carries the category, see benchmarks/category.py).
    feature_mode: str = "shared"
    # context mode: crops resized to this many pixels ...
    feature_crop_size: int = 128
    # ... around a square of this many times the box's longer side.
    feature_context: float = 1.3
    # torch threads for the backbone (2 gave no gain over 1 with bf16 here).
    num_threads: int = 1
    # Depth (perception/occlusion.py), 0 = unused. Boxes whose near surfaces
    # lie at least depth_gap [m] apart are not merged by NMS, and a box that
    # far behind a bigger, better one is not its part ...
    depth_gap: float = 0.0
    # ... and the pixels of a box's f(o) crop nearer than its near surface by
    # occluder_margin [m] are greyed out (crop and context f(o) only).
    occluder_margin: float = 0.0
    # Run the backbone in bfloat16 with channels-last tensors: about 2x faster
    # here (a CPU with AMX; bf16 alone, without channels-last, is slower);
    # features agree with fp32 to cos >= 0.998 (benchmarks/perception.py).
    bf16: bool = True
    # The stride-16 map (the proposals and shared f(o)) from a network built
    # for the frame size: with bf16 the eager network's arithmetic op for op
    # without its overheads (perception/bf16_stride16.py), bit for bit the
    # eager map; in fp32 the network with BatchNorm folded, traced and frozen
    # (perception/fused_backbone.py), within float rounding of the eager map
    # in less than half its CPU time (benchmarks/perception.py). False: the
    # eager network (the reference those are tested against).
    fast_stride16: bool = True


#: The run-time perception of an attention file with depth occlusion on
#: (AttentionConfig.depth_occlusion): the depth gap of NMS and the part
#: rule, and the occluder margin of f(o); NMS stays at IoU 0.3. Chosen on
#: first frames of diagrams/pour_foreign_clutter.yaml (the cell they were
#: made for, 16 held-out positions x brown, pink, white): the attention's
#: argmax missed the target mug (IoU < 0.5) in 8 of 48 colour-only, 7 with
#: the gap one-sided in NMS and the margin, 4 with the gap symmetric (this);
#: 3 with NMS at 0.5, which on the plain table (7 mugs x 16) let a box on
#: the tall mug's upper half win (2 pours lost). Plain table 3 -> 1, our
#: clutter 0 -> 0. Validated on the attention cells and the pours
#: (docs/generalisation.md).
DEPTH_OCCLUSION = {"nms_iou": 0.3, "depth_gap": 0.05, "occluder_margin": 0.05}


def featurizer_spec(config: PerceptionConfig) -> dict:
    """The fields of `config` that define f(o) (plain types, for JSON and torch files)."""
    spec = {"mode": config.feature_mode, "stages": list(config.feature_stages)}
    if config.feature_mode == "context":
        spec.update(crop_size=int(config.feature_crop_size), context=float(config.feature_context))
    return spec


#: f(o) of the files written before the spec was recorded (stride-16 map, shared mode).
LEGACY_FEATURIZER_SPEC = {"mode": "shared", "stages": [16]}


def config_for_spec(spec: dict | None, base: PerceptionConfig | None = None) -> PerceptionConfig:
    """A PerceptionConfig whose f(o) is `spec` (None: the legacy stride-16 f(o))."""
    spec = dict(LEGACY_FEATURIZER_SPEC if spec is None else spec)
    base = base or PerceptionConfig()
    fields = {"feature_mode": spec.pop("mode"), "feature_stages": list(spec.pop("stages"))}
    if "crop_size" in spec:
        fields["feature_crop_size"] = int(spec.pop("crop_size"))
    if "context" in spec:
        fields["feature_context"] = float(spec.pop("context"))
    if spec:
        raise ValueError(f"featurizer spec has unknown keys {sorted(spec)}")
    return dataclasses.replace(base, **fields)


class Perception:
    """Backbone + proposal head + featurizer, loaded once."""

    def __init__(self, config: PerceptionConfig | None = None):
        import torch

        from drake_objattn.perception.backbone import load_efficientnet_lite0
        from drake_objattn.perception.featurizer import FeatureExtractor
        from drake_objattn.perception.featurizer_config import FeaturizerConfig
        from drake_objattn.perception.freed_memory import keep_freed_memory
        from drake_objattn.perception.proposal_net import load_proposal_net
        from drake_objattn.resources import region_proposer_path

        self.config = config = config or PerceptionConfig()
        weights = (Path(config.proposer_weights) if config.proposer_weights
                   else region_proposer_path())
        self._torch = torch
        self._fast: dict = {}  # (H, W) -> the fast stride-16 network of that frame size
        keep_freed_memory()  # every frame's activations reuse the last frame's memory
        self.backbone = load_efficientnet_lite0(num_threads=config.num_threads)
        if config.bf16:
            self.backbone = self.backbone.to(memory_format=torch.channels_last)
        self.proposal_net = load_proposal_net(weights)
        self.proposal_net.config = dataclasses.replace(
            self.proposal_net.config, top_n=300, min_score=config.min_score, nms_iou=0.95)
        context = config.feature_mode == "context"
        self.featurizer = FeatureExtractor(self.backbone, FeaturizerConfig(
            stages=tuple(config.feature_stages), mode=config.feature_mode,
            crop_size=config.feature_crop_size if context else None,
            context=config.feature_context, channels_last=config.bf16, bf16=config.bf16))

    def featurizer_spec(self) -> dict:
        """What f(o) is, as recorded in demonstrations and attention files."""
        return featurizer_spec(self.config)

    @property
    def feature_dim(self) -> int:
        return self.featurizer.feature_dim

    def _precision(self):
        if self.config.bf16:
            return self._torch.autocast("cpu", dtype=self._torch.bfloat16)
        return contextlib.nullcontext()

    def backbone_maps(self, rgb: np.ndarray) -> dict:
        """{16: (1, 112, h, w)} float32 map of one (H, W, 3) uint8 frame."""
        from drake_objattn.perception.backbone import preprocess_rgb
        from drake_objattn.perception.backbone_stages import stride16_features

        if self.config.fast_stride16:
            return {16: self._fast_stride16(rgb)}
        x = preprocess_rgb(rgb)
        if self.config.bf16:
            x = x.contiguous(memory_format=self._torch.channels_last)
        with self._torch.inference_mode(), self._precision():
            return {16: stride16_features(self.backbone, x).float()}

    def _fast_stride16(self, rgb):
        from drake_objattn.perception.backbone import preprocess_rgb
        from drake_objattn.perception.bf16_stride16 import Bf16Stride16
        from drake_objattn.perception.fused_backbone import frozen_stride16

        if self.config.bf16:
            size = (tuple(int(v) for v in rgb.shape[:2])
                    if isinstance(rgb, np.ndarray) and rgb.ndim == 3 else None)
            if size not in self._fast:
                preprocess_rgb(rgb)  # its one-line errors for a bad frame
                if size is None:
                    raise ValueError(f"backbone_maps takes one (H, W, 3) frame, got shape "
                                     f"{rgb.shape}")
                self._fast[size] = Bf16Stride16(self.backbone, size)
            return self._fast[size](rgb)
        x = preprocess_rgb(rgb)
        size = (int(x.shape[2]), int(x.shape[3]))
        if size not in self._fast:
            self._fast[size] = frozen_stride16(self.backbone, size)
        with self._torch.inference_mode():
            return self._fast[size](x.contiguous(memory_format=self._torch.channels_last))

    @property
    def uses_depth(self) -> bool:
        """The proposals or f(o) need the frame's depth image."""
        return self.config.depth_gap > 0 or self.config.occluder_margin > 0

    def _depth(self, depth, image_size):
        from drake_objattn.perception.occlusion import check_depth

        if depth is None:
            if self.uses_depth:
                raise ValueError("this perception uses depth (depth_gap "
                                 f"{self.config.depth_gap:g} m, occluder_margin "
                                 f"{self.config.occluder_margin:g} m) but no depth image was given")
            return None
        return check_depth(depth, image_size)

    def propose(self, maps: dict, image_size: tuple[int, int], depth=None):
        """(boxes (N, 4) float32 pixel xyxy, scores (N,)) for one frame;
        `depth` (H, W) metres, needed when the perception uses depth."""
        from drake_objattn.perception.occlusion import behind, near_surface_depth
        from drake_objattn.perception.proposal_filters import nms_with_voting, suppress_parts

        depth = self._depth(depth, image_size)
        gap = self.config.depth_gap if depth is not None else 0.0
        boxes, scores = self.proposal_net.propose(maps[16], image_size)
        near = near_surface_depth(boxes, depth) if gap > 0 else None
        boxes, scores = nms_with_voting(boxes, scores, iou=self.config.nms_iou,
                                        top_n=self.config.top_n, near=near, depth_gap=gap)
        if self.config.suppress_parts:
            layered = behind(near_surface_depth(boxes, depth), gap) if gap > 0 else None
            keep = suppress_parts(boxes, scores, behind=layered)
            boxes, scores = boxes[keep], scores[keep]
        return boxes, scores

    def featurize(self, rgb: np.ndarray, boxes: np.ndarray, maps: dict, depth=None) -> np.ndarray:
        """(N, D) unit rows f(o_i); shared mode reuses `maps` (same frame).
        With an occluder margin each box whose crop holds nearer pixels (its
        occluders) is featurised from a copy of the frame with them greyed
        out (perception/occlusion.py)."""
        if self.config.feature_mode == "shared":
            return self.featurizer.features(rgb, boxes, feature_maps=maps)
        size = (rgb.shape[1], rgb.shape[0])
        depth = self._depth(depth, size)
        if depth is None or self.config.occluder_margin <= 0 or len(boxes) == 0:
            return self.featurizer.features(rgb, boxes)
        from drake_objattn.perception.occlusion import (
            crop_region,
            mask_occluders,
            near_surface_depth,
        )

        boxes = np.asarray(boxes, dtype=np.float32).reshape(-1, 4)
        context = self.config.feature_context if self.config.feature_mode == "context" else 1.0
        masked = [mask_occluders(rgb, depth, near, self.config.occluder_margin,
                                 crop_region(box, context, size))
                  for box, near in zip(boxes, near_surface_depth(boxes, depth))]
        plain = [i for i, m in enumerate(masked) if m is None]
        out = np.zeros((len(boxes), self.feature_dim), np.float32)
        if plain:
            out[plain] = self.featurizer.features(rgb, boxes[plain])
        for i, image in enumerate(masked):
            if image is not None:
                out[i] = self.featurizer.features(image, boxes[i:i + 1])[0]
        return out

    def hypotheses(self, rgb: np.ndarray, depth=None):
        """ObjectHypotheses (boxes, scores, f(o_i)) of one (H, W, 3) uint8 frame
        (and its (H, W) depth [m] when the perception uses depth): the
        RegionProposer and ObjectFeaturizer of one camera tick."""
        from drake_objattn.perception.hypotheses import ObjectHypotheses

        maps = self.backbone_maps(rgb)
        size = (rgb.shape[1], rgb.shape[0])
        boxes, scores = self.propose(maps, size, depth)
        return ObjectHypotheses(boxes, scores, self.featurize(rgb, boxes, maps, depth), size)


class RawPixelPerception:
    """The raw-pixel baseline's frozen conv layers + spatial softmax
    (perception/raw_pixels.py), loaded once, offering the one numpy call the
    FeaturePoints system makes. Built from a weights file
    (`objattn pretrain-rawpixels`) or from the copy a raw-pixel policy file
    carries (`from_payload`)."""

    def __init__(self, net):
        self.net = net.eval()

    @classmethod
    def from_file(cls, path) -> RawPixelPerception:
        from drake_objattn.perception.raw_pixels import load_rawpixels

        return cls(load_rawpixels(path))

    @classmethod
    def from_payload(cls, payload, where: str) -> RawPixelPerception:
        from drake_objattn.perception.raw_pixels import rawpixels_from_payload

        return cls(rawpixels_from_payload(payload, where))

    @property
    def feature_dim(self) -> int:
        return self.net.config.feature_dim

    def feature_points(self, rgb: np.ndarray) -> np.ndarray:
        """(feature_dim,) float32 expected (x, y) per point of one (H, W, 3) uint8 frame."""
        return self.net.points_of_frame(rgb)
