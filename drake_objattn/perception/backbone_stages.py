"""Intermediate feature maps of the frozen EfficientNet-Lite0
(perception/backbone.py), keyed by stride: the stride-16 map the
meta-attention's proposals are made on and the maps f(o) pools from.

* :data:`FEATURE_STAGE_INFO` -- channels and stride of each stage.
* :func:`feature_stages` -- the maps of chosen stages, stopping after the
  deepest, or resuming after an earlier one.
* :func:`stride16_features` -- the stride-16 map alone, skipping everything
  after it.
"""

from __future__ import annotations

import torch
from torch import nn

from drake_objattn.perception.backbone import HEAD_CHANNELS

__all__ = ["FEATURE_STAGE_INFO", "check_stage_keys", "feature_stages", "stride16_features"]

#: ``feature_stages`` output, key -> (channels, stride w.r.t. the input).
#: Spatial size of a map with stride ``s`` is ``ceil(H / s) x ceil(W / s)``
#: (TF "SAME" padding), e.g. for 240x320: s8 -> 30x40, s16 -> 15x20,
#: s32 -> 8x10.
#:
#: * 2:  output of block 0 (MBConv1 k3, 16 ch); the stem itself is 32 ch.
#: * 4:  output of block 2 (last of the 24-ch stage).
#: * 8:  output of block 4 (last of the 40-ch stage).
#: * 16: output of block 10 (last of the 112-ch stage; the 80-ch stage at
#:   blocks 5-7 is also stride 16 but is superseded).
#: * 32: output of block 15 (the single 320-ch block; the 192-ch stage at
#:   blocks 11-14 is also stride 32).
#: * "head": 1x1 head conv + BN + ReLU6, 1280 ch, stride 32 -- identical to
#:   ``model.extract_features(x)``.
FEATURE_STAGE_INFO: dict[int | str, tuple[int, int]] = {
    2: (16, 2),
    4: (24, 4),
    8: (40, 8),
    16: (112, 16),
    32: (320, 32),
    "head": (HEAD_CHANNELS, 32),
}


def _block_stride(block: nn.Module) -> int:
    s = block._block_args.stride
    return int(s if isinstance(s, int) else s[0])


def _stage_block_ends(model: nn.Module) -> dict[int, int]:
    """stride key -> index of the last MBConv block at that stride."""
    ends: dict[int, int] = {}
    stride = 2
    blocks = model._blocks
    for idx, block in enumerate(blocks):
        stride *= _block_stride(block)
        nxt = _block_stride(blocks[idx + 1]) if idx + 1 < len(blocks) else 2
        if nxt > 1:  # last block before the resolution drops (or the last block)
            ends[stride] = idx
    return ends


def check_stage_keys(keys, what: str) -> tuple:
    if isinstance(keys, (str, int)):
        keys = (keys,)
    try:
        keys = tuple(keys)
    except TypeError:
        raise TypeError(f"{what} must be a sequence of stage keys, got {keys!r}") from None
    bad = [k for k in keys if isinstance(k, bool) or k not in FEATURE_STAGE_INFO]
    if bad or not keys:
        raise ValueError(
            f"{what}={keys!r}: unknown or missing stage key(s) {bad!r}; valid keys are "
            f"{list(FEATURE_STAGE_INFO)}"
        )
    return keys


def feature_stages(
    model: nn.Module,
    x: torch.Tensor,
    *,
    stages=None,
    from_stage: int | None = None,
) -> dict[int | str, torch.Tensor]:
    """Run stem + MBConv blocks + head conv, returning maps keyed by stride.

    Args:
        model: from :func:`load_efficientnet_lite0`.
        x: ``(N, 3, H, W)`` float tensor from :func:`preprocess_rgb`; any H, W
            (TF-"SAME" padding, map size ``ceil(H/s) x ceil(W/s)``).  With
            ``from_stage`` it is instead that stage's output map
            ``(N, C_s, h, w)`` (e.g. the stride-16 map computed earlier).
        stages: optional iterable of keys of :data:`FEATURE_STAGE_INFO`; only
            these maps are returned and the network stops right after the
            deepest one (e.g. ``stages=(16,)`` skips blocks 11-15 and the
            head: about half the cost of the full net at 240x320).
        from_stage: optional int stride key; resume the network after that
            stage, with ``x`` its output.  Requested ``stages`` must then be
            deeper than ``from_stage``.  Running ``stages=(16,)`` and then
            ``from_stage=16`` gives bit-identical maps to one full pass.

    Returns:
        ``{2: (N,16,.,.), 4: (N,24,.,.), 8: (N,40,.,.), 16: (N,112,.,.),
        32: (N,320,.,.), "head": (N,1280,.,.)}`` (restricted to ``stages``
        when given) -- see :data:`FEATURE_STAGE_INFO`.  Each int key holds
        the output of the last block at that stride; ``"head"`` (stride 32)
        equals ``model.extract_features(x)``.  Gradients are not disabled
        here; wrap in ``torch.inference_mode()`` for inference.
    """
    if not isinstance(x, torch.Tensor) or x.ndim != 4:
        raise ValueError(
            "feature_stages expects an (N, C, H, W) tensor, got "
            f"{tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__}"
        )
    if not x.is_floating_point():
        raise TypeError(f"feature_stages expects a float tensor, got dtype {x.dtype}")
    order = list(FEATURE_STAGE_INFO)  # shallow -> deep
    wanted = set(order) if stages is None else set(check_stage_keys(stages, "stages"))
    ends = _stage_block_ends(model)
    first_block = 0
    if from_stage is None:
        if x.shape[1] != 3:
            raise ValueError(
                f"feature_stages expects an (N, 3, H, W) image tensor, got {tuple(x.shape)}"
            )
    else:
        if isinstance(from_stage, bool) or from_stage not in ends:
            raise ValueError(
                f"from_stage={from_stage!r} must be one of the int stage keys {sorted(ends)}"
            )
        want_c = FEATURE_STAGE_INFO[from_stage][0]
        if x.shape[1] != want_c:
            raise ValueError(
                f"from_stage={from_stage}: expected the stride-{from_stage} map with "
                f"{want_c} channels, got shape {tuple(x.shape)}"
            )
        shallow = [k for k in wanted if order.index(k) <= order.index(from_stage)]
        if shallow:
            raise ValueError(
                f"stages {sorted(shallow, key=order.index)!r} are not deeper than "
                f"from_stage={from_stage}"
            )
        first_block = ends[from_stage] + 1
    deepest = max(order.index(k) for k in wanted)

    out: dict[int | str, torch.Tensor] = {}
    if from_stage is None:
        # Stem (stride 2, 32 ch).
        h = model._swish(model._bn0(model._conv_stem(x)))
    else:
        h = x
    end_to_key = {i: k for k, i in ends.items()}
    blocks = model._blocks
    n_blocks = len(blocks)
    drop_rate = model._global_params.drop_connect_rate
    for idx in range(first_block, n_blocks):
        # Same drop-connect schedule as extract_features (no-op in eval mode).
        rate = drop_rate * float(idx) / n_blocks if drop_rate else drop_rate
        h = blocks[idx](h, drop_connect_rate=rate)
        key = end_to_key.get(idx)
        if key is not None:
            if key in wanted:
                out[key] = h
            if order.index(key) >= deepest:
                return out
    out["head"] = model._swish(model._bn1(model._conv_head(h)))
    return out


def stride16_features(model: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """EfficientNet-Lite0 stride-16 map (112 ch), skipping everything after it.

    Runs the stem and the MBConv blocks up to the last block at stride 16 --
    the same tensor as ``feature_stages(model, x)[16]`` without the
    stride-32 blocks and the 1280-ch head (about 10-15% of the forward time at
    240x320; the high-resolution early blocks dominate).  Drop-connect rates follow ``model.extract_features`` (a no-op in
    eval mode, which is how the frozen backbone is used).  Gradients are not
    disabled here; wrap in ``torch.inference_mode()``.
    """
    if not isinstance(x, torch.Tensor) or x.ndim != 4 or x.shape[1] != 3:
        raise ValueError(
            "stride16_features expects an (N, 3, H, W) tensor, got "
            f"{tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__}"
        )
    if not x.is_floating_point():
        raise TypeError(f"stride16_features expects a float tensor, got dtype {x.dtype}")
    h = model._swish(model._bn0(model._conv_stem(x)))
    stride = 2
    blocks = model._blocks
    n_blocks = len(blocks)
    drop_rate = model._global_params.drop_connect_rate
    for idx, block in enumerate(blocks):
        stride *= _block_stride(block)
        rate = drop_rate * float(idx) / n_blocks if drop_rate else drop_rate
        h = block(h, drop_connect_rate=rate)
        next_stride = _block_stride(blocks[idx + 1]) if idx + 1 < n_blocks else 2
        if stride == 16 and next_stride > 1:
            return h
    raise ValueError("model has no stride-16 stage (not an EfficientNet?)")
