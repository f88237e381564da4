"""The frozen EfficientNet-Lite0 up to its stride-16 map, folded for inference
(torch only, no Drake imports).

`FusedStride16(model)` is :func:`~drake_objattn.perception.backbone_stages.stride16_features`
of `model` with every BatchNorm folded into the convolution before it (eval
mode: ``W' = W * gamma / sqrt(var + eps)``, ``b' = beta - mean * gamma /
sqrt(var + eps)``), ReLU6 in place, and the TF-"SAME" padding passed to the
convolution itself wherever it is symmetric (every stride-1 conv; a stride-2
conv pads its right and bottom edges one more on an even input, which stays
an explicit pad). The same maps within float rounding
(tests/perception/test_fused_backbone.py), in fewer and cheaper calls.

`frozen_stride16(model, (H, W))` is that module traced for one input size
and frozen with ``torch.jit.freeze`` (its pads become constants and the
convolutions are fused with their ReLU6 and prepacked by oneDNN), in
channels-last memory: the fp32 path (``PerceptionConfig.bf16=False``),
within float rounding of the plain fp32 network in less than half its CPU
time (benchmarks/perception.py).

`traced_stride16(model, (H, W), bf16=True)` is the plain network (no
folding) traced for one input size, under bf16 autocast: the same operations
as the eager call, so bit for bit the same map (tested), without the Python
of every module call and "SAME" pad. Freezing that trace would fold the
BatchNorms in bf16 and change the map beyond bf16 rounding of the plain one
(the folded bf16 weights round differently), so it is not frozen.

The folded weights are a copy taken at construction: build it again after
changing the model's weights.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["FusedStride16", "fold_batchnorm", "frozen_stride16", "traced_stride16"]


def fold_batchnorm(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> tuple[torch.Tensor, torch.Tensor]:
    """(weight, bias) of `conv` followed by `bn` in eval mode, as one conv."""
    scale = bn.weight.detach() / torch.sqrt(bn.running_var.detach() + bn.eps)
    weight = conv.weight.detach() * scale.reshape(-1, 1, 1, 1)
    bias = bn.bias.detach() - bn.running_mean.detach() * scale
    if conv.bias is not None:
        bias = bias + conv.bias.detach() * scale
    return weight.contiguous(), bias.contiguous()


class _FoldedConv(nn.Module):
    """One conv + BatchNorm (+ ReLU6) with TF-"SAME" padding for any input size."""

    def __init__(self, conv: nn.Conv2d, bn: nn.BatchNorm2d, *, relu6: bool):
        super().__init__()
        weight, bias = fold_batchnorm(conv, bn)
        self.weight = nn.Parameter(weight, requires_grad=False)
        self.bias = nn.Parameter(bias, requires_grad=False)
        self.stride = tuple(int(s) for s in conv.stride)
        self.groups = int(conv.groups)
        self.kernel = tuple(int(k) for k in weight.shape[-2:])
        self.relu6 = relu6

    def _padding(self, size: int, k: int, s: int) -> tuple[int, int]:
        total = max((math.ceil(size / s) - 1) * s + k - size, 0)
        return total // 2, total - total // 2

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        (top, bottom) = self._padding(x.shape[-2], self.kernel[0], self.stride[0])
        (left, right) = self._padding(x.shape[-1], self.kernel[1], self.stride[1])
        if top == bottom and left == right:
            x = F.conv2d(x, self.weight, self.bias, self.stride, (top, left), 1, self.groups)
        else:
            x = F.conv2d(F.pad(x, [left, right, top, bottom]), self.weight, self.bias,
                         self.stride, 0, 1, self.groups)
        return F.relu6(x, inplace=True) if self.relu6 else x


class _FoldedBlock(nn.Module):
    """An MBConv block (expand, depthwise, project, skip) with folded BatchNorms."""

    def __init__(self, block: nn.Module):
        super().__init__()
        args = block._block_args
        if block.has_se:
            raise ValueError("FusedStride16 folds EfficientNet-Lite blocks (no squeeze-excitation)")
        if not isinstance(block._swish, nn.ReLU6):
            raise ValueError("FusedStride16 folds EfficientNet-Lite blocks (ReLU6 activations)")
        self.expand = (_FoldedConv(block._expand_conv, block._bn0, relu6=True)
                       if args.expand_ratio != 1 else None)
        self.depthwise = _FoldedConv(block._depthwise_conv, block._bn1, relu6=True)
        self.project = _FoldedConv(block._project_conv, block._bn2, relu6=False)
        stride = args.stride if isinstance(args.stride, int) else args.stride[0]
        self.skip = bool(args.id_skip and int(stride) == 1
                         and args.input_filters == args.output_filters)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.expand(x) if self.expand is not None else x
        h = self.project(self.depthwise(h))
        return h + x if self.skip else h


class FusedStride16(nn.Module):
    """EfficientNet-Lite0's stem and blocks up to the last stride-16 block,
    BatchNorm folded; ``forward(x)`` is ``stride16_features(model, x)``."""

    def __init__(self, model: nn.Module):
        super().__init__()
        from drake_objattn.perception.backbone_stages import _block_stride

        if model.training:
            raise ValueError("fold the backbone in eval mode (its BatchNorm running statistics)")
        if not isinstance(model._swish, nn.ReLU6):
            raise ValueError("FusedStride16 folds EfficientNet-Lite (ReLU6 activations)")
        self.stem = _FoldedConv(model._conv_stem, model._bn0, relu6=True)
        blocks, stride = [], 2
        n = len(model._blocks)
        for idx, block in enumerate(model._blocks):
            stride *= _block_stride(block)
            blocks.append(_FoldedBlock(block))
            following = _block_stride(model._blocks[idx + 1]) if idx + 1 < n else 2
            if stride == 16 and following > 1:
                break
        else:
            raise ValueError("model has no stride-16 stage (not an EfficientNet?)")
        self.blocks = nn.ModuleList(blocks)
        self.eval()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.stem(x)
        for block in self.blocks:
            h = block(h)
        return h


def frozen_stride16(model: nn.Module, image_hw: tuple[int, int], *,
                    channels_last: bool = True) -> torch.jit.ScriptModule:
    """`FusedStride16(model)` traced on an (1, 3, H, W) input and frozen:
    call it only with inputs of that size (and memory format)."""
    import warnings

    height, width = (int(v) for v in image_hw)
    fused = FusedStride16(model)
    example = torch.zeros((1, 3, height, width))
    if channels_last:
        fused = fused.to(memory_format=torch.channels_last)
        example = example.contiguous(memory_format=torch.channels_last)
    with torch.inference_mode(), warnings.catch_warnings():
        # The pads are Python ints of this size: constants of the trace, as meant.
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        # torch.jit is deprecated in favour of torch.compile, which measured
        # slower here (37 against 17 ms a frame) after 97 s of compiling.
        warnings.simplefilter("ignore", DeprecationWarning)
        traced = torch.jit.trace(fused, example, check_trace=False)
        return torch.jit.freeze(traced.eval())


class _Stride16(nn.Module):
    """stride16_features of a model (optionally under bf16 autocast), as a
    module to trace; returns float32."""

    def __init__(self, model: nn.Module, bf16: bool):
        super().__init__()
        self.model = model
        self.bf16 = bf16

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        from drake_objattn.perception.backbone_stages import stride16_features

        if self.bf16:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                return stride16_features(self.model, x).float()
        return stride16_features(self.model, x)


def traced_stride16(model: nn.Module, image_hw: tuple[int, int], *, bf16: bool = True,
                    channels_last: bool = True) -> torch.jit.ScriptModule:
    """`stride16_features(model, x)` (under bf16 autocast with `bf16`, as
    float32) traced on an (1, 3, H, W) input, not frozen: the same map as
    the eager call. Call it only with inputs of that size and memory format."""
    import warnings

    height, width = (int(v) for v in image_hw)
    example = torch.zeros((1, 3, height, width))
    if channels_last:
        example = example.contiguous(memory_format=torch.channels_last)
    with torch.inference_mode(), warnings.catch_warnings():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)  # as in frozen_stride16
        return torch.jit.trace(_Stride16(model, bf16).eval(), example, check_trace=False)
