"""The raw-pixel baseline's vision (perception/raw_pixels.py): spatial softmax
math, the architecture's shapes, the file format, and the shipped pretrained
model regressing the brown mug on fresh renders."""

import numpy as np
import pytest
import torch

from drake_objattn.perception.raw_pixels import (
    RawPixelConfig,
    RawPixelNet,
    downsample_rgb,
    load_rawpixels,
    rawpixel_payload,
    rawpixels_from_payload,
    save_rawpixels,
    spatial_softmax,
)

from conftest import DIAGRAMS, ROOT

SHIPPED = ROOT / "models" / "perception" / "rawpixels_brown.pt"


def test_spatial_softmax_of_a_delta_lands_on_its_pixel():
    H, W = 9, 13
    maps = torch.zeros(2, 3, H, W, dtype=torch.float64)
    spots = [[(0, 0), (4, 6), (8, 12)], [(2, 11), (7, 1), (5, 5)]]
    for b, row in enumerate(spots):
        for c, (j, i) in enumerate(row):
            maps[b, c, j, i] = 60.0  # exp(60) swamps the other H*W - 1 pixels
    points = spatial_softmax(maps)
    assert points.shape == (2, 3, 2)
    for b, row in enumerate(spots):
        for c, (j, i) in enumerate(row):
            expected = [-1 + (2 * i + 1) / W, -1 + (2 * j + 1) / H]
            torch.testing.assert_close(points[b, c], torch.tensor(expected, dtype=torch.float64))


def test_spatial_softmax_of_a_flat_map_is_the_centre_and_temperature_sharpens():
    flat = torch.zeros(1, 1, 6, 8)
    torch.testing.assert_close(spatial_softmax(flat), torch.zeros(1, 1, 2))
    ramp = torch.linspace(0, 1, 8).repeat(6, 1)[None, None]  # brighter to the right
    warm, cold = spatial_softmax(ramp, 1.0)[0, 0, 0], spatial_softmax(ramp, 0.05)[0, 0, 0]
    assert 0 < warm < cold < 1.0


def test_downsample_is_the_block_mean():
    rgb = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    small = downsample_rgb(rgb, 2)
    assert small.shape == (2, 3, 3) and small.dtype == np.uint8
    np.testing.assert_array_equal(small[1, 2], np.rint(rgb[2:4, 4:6].reshape(-1, 3).mean(0)))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        downsample_rgb(rgb[..., 0], 2)


def test_architecture_shapes():
    net = RawPixelNet(generator=torch.Generator().manual_seed(0))
    convs = [m for m in net.conv if isinstance(m, torch.nn.Conv2d)]
    assert [(c.out_channels, c.kernel_size, c.stride) for c in convs] == [
        (64, (7, 7), (2, 2)), (32, (5, 5), (1, 1)), (32, (5, 5), (1, 1))]
    assert all(isinstance(m, torch.nn.ReLU) for m in list(net.conv)[1::2])
    rgb = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    points = net.points_of_frame(rgb)
    assert points.shape == (64,) and points.dtype == np.float32
    assert np.all(np.abs(points) <= 1.0)


def test_save_load_round_trip_and_refusals(tmp_path):
    net = RawPixelNet(RawPixelConfig(downsample=4), generator=torch.Generator().manual_seed(1))
    path = save_rawpixels(net, tmp_path / "r.pt", extra={"note": "x"})
    back = load_rawpixels(path)
    assert back.config == net.config and back.extra == {"note": "x"}
    rgb = np.random.default_rng(1).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    np.testing.assert_array_equal(back.points_of_frame(rgb), net.points_of_frame(rgb))
    payload = rawpixel_payload(net)
    payload["state_dict"]["conv.0.weight"][0, 0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match="conv.0.weight holds non-finite"):
        rawpixels_from_payload(payload, "here")
    with pytest.raises(ValueError, match="not a drake_objattn.rawpixels/1"):
        rawpixels_from_payload({"format": "other"}, "here")
    bad = rawpixel_payload(net)
    bad["config"]["filters"] = [64, 32, 16]
    with pytest.raises(ValueError, match="does not fit its config"):
        rawpixels_from_payload(bad, "here")


def test_shipped_model_regresses_the_brown_mug_on_fresh_renders():
    """Spots the pretraining never drew (another seed stream): the regressed
    (x, y) must be within 12 mm of the truth on average (measured: 5.4 mm;
    the held-out 200 of the pretraining: 4.2 mm; predicting the region's
    mean position errs by 77 mm)."""
    from drake_objattn.scenario import load_scenario
    from drake_objattn.pretraining.mug_renderer import MugRenderer

    net = load_rawpixels(SHIPPED)
    heldout = net.extra["pretrain"]["heldout_error_mm"]
    assert heldout["n"] == net.extra["pretrain"]["heldout_images"] >= 100
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    renderer = MugRenderer(scenario)
    region = scenario.objects[0].region
    rng = np.random.default_rng([12345, 99])
    spots = np.asarray(region.low) + rng.uniform(size=(6, 3)) * (
        np.asarray(region.high) - np.asarray(region.low))
    errors = [1000 * np.linalg.norm(net.position_of_frame(renderer.render(*s)) - s[:2])
              for s in spots]
    assert np.mean(errors) < 12.0, errors


def test_pretraining_is_seeded_and_resumes_to_the_same_weights(tmp_path):
    """Tiny: 12 rendered frames, 4 held out. 1 epoch then a rerun with 2
    (resumed from the checkpoint) equals 2 epochs straight; the held-out
    error is recorded in the file."""
    from drake_objattn.pretraining.pretrain_raw_pixels import (
        RawPretrainConfig,
        checkpoint_path,
        pretrain_raw_pixels,
    )
    from drake_objattn.scenario import load_scenario

    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    tiny = dict(num_images=12, heldout=4, batch_size=4, seed=3)
    logs = []
    run = dict(progress=False, log=logs.append, data_dir=tmp_path / "data")
    pretrain_raw_pixels(scenario, RawPretrainConfig(epochs=1, **tiny), out=tmp_path / "a.pt", **run)
    assert checkpoint_path(tmp_path / "a.pt").exists()
    resumed = pretrain_raw_pixels(scenario, RawPretrainConfig(epochs=2, **tiny),
                                  out=tmp_path / "a.pt", **run)
    assert any("resuming" in m and "after epoch 1" in m for m in logs)
    straight = pretrain_raw_pixels(scenario, RawPretrainConfig(epochs=2, **tiny),
                                   out=tmp_path / "b.pt", **run)
    assert straight["render_s"] < 5.0  # the frames came from the cache
    assert resumed["history"] == straight["history"]
    a, b = load_rawpixels(tmp_path / "a.pt"), load_rawpixels(tmp_path / "b.pt")
    for key, value in a.state_dict().items():
        torch.testing.assert_close(value, b.state_dict()[key])
    assert a.extra["pretrain"]["heldout_error_mm"]["n"] == 4
    with pytest.raises(ValueError, match="checkpoint is for other options"):
        pretrain_raw_pixels(scenario, RawPretrainConfig(epochs=2, lr=1e-2, **tiny),
                            out=tmp_path / "a.pt", **run)
