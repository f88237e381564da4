"""The stride-16 networks traced for inference (perception/fused_backbone.py):
the plain network traced under bf16 gives the eager map bit for bit, the
folded fp32 network the eager fp32 map within float rounding; and the
Perception built on its fast stride-16 networks (bf16, the default:
perception/bf16_stride16.py; fp32: the folded, frozen trace) the eager
perception's hypotheses on a rendered pour frame (the same bits in bf16)."""

import dataclasses

import numpy as np
import pytest
import torch

from drake_objattn.perception.backbone import load_efficientnet_lite0, preprocess_rgb
from drake_objattn.perception.backbone_stages import stride16_features
from drake_objattn.perception.fused_backbone import (
    FusedStride16,
    fold_batchnorm,
    frozen_stride16,
    traced_stride16,
)

# |fp32 folded - fp32 plain| on maps reaching |32|: the folding's rounding.
TOL = dict(rtol=1e-4, atol=2e-4)


@pytest.fixture(scope="module")
def model():
    torch.set_num_threads(1)
    return load_efficientnet_lite0()


@pytest.fixture(scope="module")
def coffee():
    cv2 = pytest.importorskip("cv2")
    data = pytest.importorskip("skimage.data")
    return cv2.resize(data.coffee(), (320, 240), interpolation=cv2.INTER_AREA)


def test_fold_batchnorm_is_conv_then_batchnorm():
    g = torch.Generator().manual_seed(0)
    conv = torch.nn.Conv2d(4, 6, 3, bias=True)
    bn = torch.nn.BatchNorm2d(6).eval()
    for t in (conv.weight, conv.bias, bn.weight, bn.bias, bn.running_mean):
        t.data = torch.randn(t.shape, generator=g)
    bn.running_var.data = torch.rand(6, generator=g) + 0.5
    x = torch.randn(2, 4, 9, 7, generator=g)
    weight, bias = fold_batchnorm(conv, bn)
    with torch.inference_mode():
        torch.testing.assert_close(torch.nn.functional.conv2d(x, weight, bias), bn(conv(x)),
                                   rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("hw", [(240, 320), (239, 321)])  # even and odd sides: the pads
def test_fused_and_frozen_maps_are_the_plain_map(model, coffee, hw):
    import cv2

    rgb = cv2.resize(coffee, (hw[1], hw[0]), interpolation=cv2.INTER_AREA)
    x = preprocess_rgb(rgb)
    with torch.inference_mode():
        plain = stride16_features(model, x)
        fused = FusedStride16(model)(x)
        frozen = frozen_stride16(model, hw)(x.contiguous(memory_format=torch.channels_last))
    assert plain.shape == (1, 112, -(-hw[0] // 16), -(-hw[1] // 16))
    torch.testing.assert_close(fused, plain, **TOL)
    torch.testing.assert_close(frozen, plain, **TOL)


@pytest.mark.parametrize("hw", [(240, 320), (239, 321)])
def test_traced_bf16_map_is_the_eager_map_bit_for_bit(model, coffee, hw):
    import copy

    import cv2

    rgb = cv2.resize(coffee, (hw[1], hw[0]), interpolation=cv2.INTER_AREA)
    x = preprocess_rgb(rgb).contiguous(memory_format=torch.channels_last)
    channels_last = copy.deepcopy(model).to(memory_format=torch.channels_last)
    with torch.inference_mode():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            eager = stride16_features(channels_last, x).float()
        traced = traced_stride16(channels_last, hw)
        assert torch.equal(traced(x), eager)
        assert torch.equal(traced(x), eager)  # and again (a trace may re-optimise on run 2)


def test_fusing_needs_eval_mode(model):
    model.train()
    try:
        with pytest.raises(ValueError, match="eval mode"):
            FusedStride16(model)
    finally:
        model.eval()


@pytest.fixture(scope="module")
def pour_frame():
    from conftest import DIAGRAMS
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.scenario import load_scenario
    from drake_objattn.simulate import render_now

    station = MakeObjAttnDiagram(load_scenario(filename=DIAGRAMS / "pour.yaml"))
    rgb, _ = render_now(station, station.diagram.CreateDefaultContext())
    return rgb


def test_perception_on_the_fast_map_gives_the_eager_hypotheses(pour_frame):
    from drake_objattn.perception.loaded_models import Perception, PerceptionConfig

    torch.set_num_threads(1)
    config = PerceptionConfig()
    assert config.fast_stride16 and config.bf16  # the default
    for _ in range(2):  # bf16 (the default): the same bits, run after run
        fast = Perception(config).hypotheses(pour_frame)
        eager = Perception(dataclasses.replace(config, fast_stride16=False)).hypotheses(pour_frame)
        assert len(fast.boxes) == len(eager.boxes) > 0
        for a, b in ((fast.boxes, eager.boxes), (fast.scores, eager.scores),
                     (fast.features, eager.features)):
            np.testing.assert_array_equal(a, b)
    fp32 = dataclasses.replace(config, bf16=False)
    fast = Perception(fp32).hypotheses(pour_frame)
    eager = Perception(dataclasses.replace(fp32, fast_stride16=False)).hypotheses(pour_frame)
    assert len(fast.boxes) == len(eager.boxes) > 0
    np.testing.assert_allclose(fast.boxes, eager.boxes, atol=1e-3)
    np.testing.assert_allclose(fast.scores, eager.scores, atol=1e-5)
    np.testing.assert_allclose(fast.features, eager.features, atol=1e-5)
