"""Bf16Stride16 (perception/bf16_stride16.py) gives the eager bf16 stride-16
map bit for bit: on a photo and on noise, at even and odd frame sizes (the
pads), with and without oneDNN's reordered weights, call after call (its pad
buffers are reused)."""

import numpy as np
import pytest
import torch

from drake_objattn.perception.backbone import load_efficientnet_lite0, preprocess_rgb
from drake_objattn.perception.backbone_stages import stride16_features
from drake_objattn.perception.bf16_stride16 import Bf16Stride16, relu6_bits


@pytest.fixture(scope="module")
def model():
    torch.set_num_threads(1)
    return load_efficientnet_lite0().to(memory_format=torch.channels_last)


@pytest.fixture(scope="module")
def coffee():
    cv2 = pytest.importorskip("cv2")
    data = pytest.importorskip("skimage.data")
    return cv2.resize(data.coffee(), (320, 240), interpolation=cv2.INTER_AREA)


def eager_bf16(model, rgb):
    x = preprocess_rgb(rgb).contiguous(memory_format=torch.channels_last)
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        return stride16_features(model, x).float()


def same_bits(a, b):
    return a.shape == b.shape and torch.equal(a.view(torch.int32), b.view(torch.int32))


def test_relu6_bits_is_clamp_0_6():
    x = torch.tensor([-1e30, -7.0, -1.0, -1e-30, 0.0, 1e-30, 0.5, 5.96875, 6.0, 6.0625, 1e30],
                     dtype=torch.bfloat16)
    x = torch.cat([x, torch.randn(10000, generator=torch.Generator().manual_seed(0)).mul(4)
                   .to(torch.bfloat16)])
    want = torch.clamp(x, 0, 6)
    assert same_bits(relu6_bits(x.clone()).float(), want.float())
    out = torch.empty_like(x)
    assert relu6_bits(x, out=out) is out and same_bits(out.float(), want.float())
    with pytest.raises(TypeError, match="bfloat16"):
        relu6_bits(x.float())


@pytest.mark.parametrize("hw", [(240, 320), (239, 321), (224, 224)])
@pytest.mark.parametrize("packed", [True, False])
def test_map_is_the_eager_bf16_map_bit_for_bit(model, coffee, hw, packed):
    import cv2

    rgb = cv2.resize(coffee, (hw[1], hw[0]), interpolation=cv2.INTER_AREA)
    noise = np.random.default_rng(1).integers(0, 256, (*hw, 3), dtype=np.uint8)
    fast = Bf16Stride16(model, hw, packed=packed)
    for frame in (rgb, noise, rgb):  # the buffers of one frame do not leak into the next
        got = fast(frame)
        assert got.dtype == torch.float32 and got.shape == (1, 112, -(-hw[0] // 16),
                                                           -(-hw[1] // 16))
        assert same_bits(got, eager_bf16(model, frame))


def test_a_non_contiguous_frame_is_the_same_frame(model, coffee):
    fast = Bf16Stride16(model, (240, 320))
    flipped = np.ascontiguousarray(coffee[:, ::-1])
    assert same_bits(fast(flipped[:, ::-1]), fast(coffee))


def test_bad_inputs_are_one_line_errors(model, coffee):
    fast = Bf16Stride16(model, (240, 320))
    with pytest.raises(ValueError, match="built for 240x320 frames, got 120x160"):
        fast(coffee[::2, ::2].copy())
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8 RGB frame, got float32"):
        fast(coffee.astype(np.float32))
    with pytest.raises(ValueError, match="positive sides"):
        Bf16Stride16(model, (0, 320))
    model.train()
    try:
        with pytest.raises(ValueError, match="eval mode"):
            Bf16Stride16(model, (240, 320))
    finally:
        model.eval()


def test_perception_backbone_maps_bad_frames_are_one_line_errors(coffee):
    from drake_objattn.perception.loaded_models import Perception

    perception = Perception()
    with pytest.raises(ValueError, match=r"one \(H, W, 3\) frame, got shape \(2, 240, 320, 3\)"):
        perception.backbone_maps(np.stack([coffee, coffee]))
    with pytest.raises(TypeError, match="dtype uint8"):
        perception.backbone_maps(coffee.astype(np.float32))
    with pytest.raises(ValueError, match="3 RGB channels"):
        perception.backbone_maps(coffee[..., :2].copy())
    maps = perception.backbone_maps(coffee)
    assert set(maps) == {16} and maps[16].shape == (1, 112, 15, 20)
