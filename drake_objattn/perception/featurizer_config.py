"""How f(o) is computed (perception/featurizer.py): the mode (shared
feature map, per-box crops, or context crops through the whole classifier),
the backbone stages pooled, and crop and input sizes."""

from __future__ import annotations

import dataclasses
import math

from drake_objattn.perception.backbone import HEAD_CHANNELS, NUM_CLASSES
from drake_objattn.perception.backbone_stages import (
    FEATURE_STAGE_INFO,
    check_stage_keys,
)

__all__ = ["CONTEXT_OUTPUTS", "MODES", "FeaturizerConfig"]

MODES = ("crop", "shared", "context")
#: Context mode outputs: the pooled 1280-d head ("head") or the 1000 ImageNet logits.
CONTEXT_OUTPUTS = {"head": HEAD_CHANNELS, "logits": NUM_CLASSES}


@dataclasses.dataclass(frozen=True)
class FeaturizerConfig:
    """How :class:`~drake_objattn.perception.featurizer.FeatureExtractor` computes f(o).

    Attributes:
        stages: keys of :data:`~drake_objattn.perception.backbone_stages.FEATURE_STAGE_INFO`
            to pool (2, 4, 8, 16, 32, "head"); several -> per-stage L2 norm,
            concatenation, L2 norm.  Default (16,): see perception/featurizer.py.
        mode: "shared" (one pass per frame + ROI mean pool), "crop" (one
            pass per box crop) or "context" (square context crops through the
            whole network, batched; ``stages`` is ("head",) for the pooled
            1280-d head or ("logits",) for the 1000 ImageNet logits).
        min_crop_side: crop mode grows each box to at least this many pixels
            per side (centred, shifted/clipped to stay in the image).
        input_scale: shared mode resizes the frame by this factor before the
            backbone (boxes are pooled in the scaled map; 1.0 = no resize).
            Must be 1.0 when ``feature_maps`` are passed in.
        crop_size: crop mode only: resize every (grown) crop to
            ``crop_size x crop_size`` (aspect not preserved, like
            :func:`~drake_objattn.perception.backbone.classify`) before the
            backbone; None (default) runs each crop at its own size.
        channels_last: run the backbone on channels-last tensors.  The
            caller must also convert the model
            (``model.to(memory_format=torch.channels_last)``) for a speed-up.
        bf16: run the backbone under ``torch.autocast("cpu", torch.bfloat16)``.
        context: context mode only: the square crop's side over the box's
            longer side (the crop is centred on the box, zero outside the image).
    """

    stages: tuple = (16,)
    mode: str = "shared"
    min_crop_side: int = 28
    input_scale: float = 1.0
    crop_size: int | None = None
    channels_last: bool = False
    bf16: bool = False
    context: float = 1.3

    def __post_init__(self):
        if self.mode == "context":
            stages = tuple(self.stages) if not isinstance(self.stages, str) else (self.stages,)
            if len(stages) != 1 or stages[0] not in CONTEXT_OUTPUTS:
                raise ValueError(f"stages={self.stages!r}: context mode takes one of "
                                 f"{[(k,) for k in CONTEXT_OUTPUTS]}")
            object.__setattr__(self, "stages", stages)
            if self.crop_size is None:
                object.__setattr__(self, "crop_size", 128)
            if not (isinstance(self.context, (int, float)) and not isinstance(self.context, bool)
                    and math.isfinite(self.context) and 1.0 <= self.context <= 4.0):
                raise ValueError(f"context={self.context!r} must be a number in [1, 4]")
        else:
            object.__setattr__(self, "stages", check_stage_keys(self.stages, "stages"))
        if len(set(self.stages)) != len(self.stages):
            raise ValueError(f"stages={self.stages!r} contains duplicates")
        if self.mode not in MODES:
            raise ValueError(f"mode={self.mode!r} must be one of {MODES}")
        if (isinstance(self.min_crop_side, bool) or not isinstance(self.min_crop_side, int)
                or self.min_crop_side < 1):
            raise ValueError(f"min_crop_side={self.min_crop_side!r} must be a positive int")
        scale = self.input_scale
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (
                math.isfinite(scale) and 0.1 <= scale <= 4.0):
            raise ValueError(f"input_scale={scale!r} must be a number in [0.1, 4]")
        object.__setattr__(self, "input_scale", float(scale))
        if self.crop_size is not None and (
                isinstance(self.crop_size, bool) or not isinstance(self.crop_size, int)
                or self.crop_size < 8):
            raise ValueError(f"crop_size={self.crop_size!r} must be None or an int >= 8")

    @property
    def feature_dim(self) -> int:
        if self.mode == "context":
            return CONTEXT_OUTPUTS[self.stages[0]]
        return int(sum(FEATURE_STAGE_INFO[k][0] for k in self.stages))
