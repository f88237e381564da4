"""The eager bf16 stride-16 network's arithmetic, op for op, without its
overheads (torch only, no Drake imports).

`Bf16Stride16(model, (H, W))` maps one (H, W, 3) uint8 RGB frame to the
stride-16 map that ``stride16_features(model, preprocess_rgb(rgb))`` gives
under bf16 autocast in channels-last memory, bit for bit
(tests/perception/test_bf16_stride16.py), doing the same roundings in the
same order:

* the frame is normalised in float32 (``(x - 127) / 128``, as
  :func:`~drake_objattn.perception.backbone.preprocess_rgb`) and rounded to
  bf16 once, as autocast rounds the stem's input;
* every convolution runs in bf16 on weights rounded to bf16 once at
  construction (autocast rounds them again at every call), through oneDNN
  with the weights reordered to its layout once (the same kernel as the
  eager call, so the same bits); a "SAME" pad that is symmetric (every
  stride-1 conv) is the convolution's own zero padding, the asymmetric pad
  of a stride-2 conv (one more row and column at the bottom and right of an
  even side) is written by the op before it into a zero-bordered buffer
  kept from call to call, instead of a fresh padded copy;
* every BatchNorm is the same ``batch_norm`` call on the bf16 conv output
  with the float32 statistics;
* ReLU6 clamps the bf16 bit patterns as int16 to [0, bits(6.0)]: for
  non-negative bf16 values the order of the bit patterns is the order of
  the values, and every negative value (sign bit set) is a negative int16,
  so this is ``clamp(x, 0, 6)`` exactly (for finite x; -0.0 becomes +0.0),
  several times cheaper than torch's bf16 clamp here.

Built for one frame size; the buffers make a call not re-entrant (one
caller at a time, as the RegionProposer calls it). The bf16 weights are a
copy taken at construction: build it again after changing the model's
weights.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["Bf16Stride16", "relu6_bits"]

#: The int16 bit pattern of bf16 6.0 (ReLU6's upper bound).
_SIX_BITS = int(torch.tensor(6.0, dtype=torch.bfloat16).view(torch.int16))


def relu6_bits(x: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """clamp(x, 0, 6) of a finite bf16 tensor, as a clamp of its bits (into
    `out` when given, a bf16 tensor of x's shape; else in place)."""
    if x.dtype != torch.bfloat16:
        raise TypeError(f"relu6_bits takes a bfloat16 tensor, got {x.dtype}")
    if out is None:
        x.view(torch.int16).clamp_(0, _SIX_BITS)
        return x
    torch.clamp(x.view(torch.int16), 0, _SIX_BITS, out=out.view(torch.int16))
    return out


def _same_pad(size: int, kernel: int, stride: int) -> tuple[int, int]:
    total = max((math.ceil(size / stride) - 1) * stride + kernel - size, 0)
    return total // 2, total - total // 2


def _packed_conv_available() -> bool:
    return bool(torch.backends.mkldnn.is_available()
                and hasattr(torch.ops.mkldnn, "_convolution_pointwise"))


class _Unit:
    """conv -> BatchNorm (-> ReLU6) of one frame size. ``pad`` (left, right,
    top, bottom) is the asymmetric pad its input comes with (made by the op
    before it), ``padding`` the symmetric pad the conv adds itself."""

    def __init__(self, conv: nn.Conv2d, bn: nn.BatchNorm2d, *, relu6: bool,
                 in_hw: tuple[int, int], packed: bool):
        weight = conv.weight.detach().to(torch.bfloat16).contiguous(
            memory_format=torch.channels_last)
        self.stride = [int(s) for s in conv.stride]
        self.groups = int(conv.groups)
        self.channels_in = int(conv.in_channels)
        kh, kw = (int(k) for k in weight.shape[-2:])
        top, bottom = _same_pad(in_hw[0], kh, self.stride[0])
        left, right = _same_pad(in_hw[1], kw, self.stride[1])
        if top == bottom and left == right:
            self.pad, self.padding = None, [top, left]
        else:
            self.pad, self.padding = (left, right, top, bottom), [0, 0]
        self.in_hw = in_hw
        self.out_hw = (math.ceil(in_hw[0] / self.stride[0]), math.ceil(in_hw[1] / self.stride[1]))
        self.bn = tuple(t.detach().clone() for t in
                        (bn.running_mean, bn.running_var, bn.weight, bn.bias))
        self.eps = float(bn.eps)
        self.relu6 = relu6
        self.weight = weight
        self.packed = None
        if packed:
            padded = (1, self.channels_in, in_hw[0] + top + bottom, in_hw[1] + left + right)
            self.packed = torch._C._nn.mkldnn_reorder_conv2d_weight(
                weight.to_mkldnn(), self.padding, self.stride, [1, 1], self.groups, list(padded))

    def padded_buffer(self) -> torch.Tensor | None:
        """The zero-bordered input buffer of this unit (None: no asymmetric pad)."""
        if self.pad is None:
            return None
        left, right, top, bottom = self.pad
        shape = (1, self.channels_in, self.in_hw[0] + top + bottom, self.in_hw[1] + left + right)
        return torch.zeros(shape, dtype=torch.bfloat16).contiguous(
            memory_format=torch.channels_last)

    def conv_bn(self, x: torch.Tensor) -> torch.Tensor:
        if self.packed is not None:
            h = torch.ops.mkldnn._convolution_pointwise(
                x, self.packed, None, self.padding, self.stride, [1, 1], self.groups,
                "none", [], "")
        else:
            h = F.conv2d(x, self.weight, None, self.stride, self.padding, 1, self.groups)
        mean, var, weight, bias = self.bn
        return F.batch_norm(h, mean, var, weight, bias, False, 0.0, self.eps)


def _interior(buffer: torch.Tensor, pad: tuple[int, int, int, int]) -> torch.Tensor:
    left, right, top, bottom = pad
    return buffer[:, :, top:buffer.shape[2] - bottom, left:buffer.shape[3] - right]


class Bf16Stride16:
    """``stride16_features`` of an EfficientNet-Lite0 under bf16 autocast, for
    (H, W, 3) uint8 frames of one size; ``__call__(rgb)`` returns the
    (1, 112, ceil(H/16), ceil(W/16)) float32 map."""

    def __init__(self, model: nn.Module, image_hw: tuple[int, int], *, packed: bool = True):
        from drake_objattn.perception.backbone_stages import _block_stride

        if model.training:
            raise ValueError("build Bf16Stride16 from the backbone in eval mode")
        if not isinstance(model._swish, nn.ReLU6):
            raise ValueError("Bf16Stride16 runs EfficientNet-Lite (ReLU6 activations)")
        height, width = (int(v) for v in image_hw)
        if height < 1 or width < 1:
            raise ValueError(f"image_hw={tuple(image_hw)!r} must be two positive sides")
        self.image_hw = (height, width)
        packed = packed and _packed_conv_available()
        self.stem = _Unit(model._conv_stem, model._bn0, relu6=True, in_hw=self.image_hw,
                          packed=packed)
        hw = self.stem.out_hw
        self.blocks = []  # (expand or None, depthwise, project, skip)
        stride, n = 2, len(model._blocks)
        for idx, block in enumerate(model._blocks):
            args = block._block_args
            if block.has_se:
                raise ValueError("Bf16Stride16 runs EfficientNet-Lite blocks "
                                 "(no squeeze-excitation)")
            expand = (_Unit(block._expand_conv, block._bn0, relu6=True, in_hw=hw, packed=packed)
                      if args.expand_ratio != 1 else None)
            depthwise = _Unit(block._depthwise_conv, block._bn1, relu6=True, in_hw=hw,
                              packed=packed)
            project = _Unit(block._project_conv, block._bn2, relu6=False,
                            in_hw=depthwise.out_hw, packed=packed)
            block_stride = _block_stride(block)
            skip = bool(args.id_skip and block_stride == 1
                        and args.input_filters == args.output_filters)
            if expand is None and depthwise.pad is not None:
                raise ValueError("Bf16Stride16: a padded depthwise conv without an expansion")
            self.blocks.append((expand, depthwise, project, skip))
            hw = depthwise.out_hw
            stride *= block_stride
            following = _block_stride(model._blocks[idx + 1]) if idx + 1 < n else 2
            if stride == 16 and following > 1:
                break
        else:
            raise ValueError("model has no stride-16 stage (not an EfficientNet?)")
        self.out_hw = hw
        self._stem_in = self.stem.padded_buffer()
        self._buffers = [depthwise.padded_buffer() for _, depthwise, _, _ in self.blocks]

    def _normalised_into(self, rgb: np.ndarray) -> torch.Tensor:
        """The frame as preprocess_rgb normalises it, rounded to bf16 (the
        stem's padded buffer when it has one)."""
        if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 \
                or rgb.shape[2] != 3:
            got = (f"{rgb.dtype} {rgb.shape}" if isinstance(rgb, np.ndarray)
                   else type(rgb).__name__)
            raise ValueError(f"Bf16Stride16 takes an (H, W, 3) uint8 RGB frame, got {got}")
        if tuple(rgb.shape[:2]) != self.image_hw:
            raise ValueError(f"Bf16Stride16 was built for {self.image_hw[0]}x{self.image_hw[1]} "
                             f"frames, got {rgb.shape[0]}x{rgb.shape[1]}")
        x = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None]  # channels-last
        x = (x.to(torch.float32) - 127.0) / 128.0
        if self._stem_in is None:
            return x.to(torch.bfloat16)
        _interior(self._stem_in, self.stem.pad).copy_(x)
        return self._stem_in

    def __call__(self, rgb: np.ndarray) -> torch.Tensor:
        with torch.inference_mode():
            h = relu6_bits(self.stem.conv_bn(self._normalised_into(rgb)))
            for (expand, depthwise, project, skip), buffer in zip(self.blocks, self._buffers):
                x = h
                if expand is not None:
                    e = expand.conv_bn(x)
                    if buffer is not None:
                        h = relu6_bits(e, out=_interior(buffer, depthwise.pad))
                        h = buffer
                    else:
                        h = relu6_bits(e)
                h = project.conv_bn(relu6_bits(depthwise.conv_bn(h)))
                if skip:
                    h = h + x
            return h.float()
