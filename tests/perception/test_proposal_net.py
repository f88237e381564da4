"""Tests for drake_objattn.perception.proposal_net (the meta-attention RPN)."""

import dataclasses

import numpy as np
import pytest
import torch

from drake_objattn.perception.boxes import box_iou
from drake_objattn.perception.proposal_config import ProposalConfig
from drake_objattn.perception.proposal_net import (
    FORMAT,
    RegionProposalNet,
    load_proposal_net,
    save_proposal_net,
)
from drake_objattn.perception.proposal_training import (
    label_anchors,
    load_training_checkpoint,
    train_proposal_head,
)

W, H = 320, 240  # image (width, height) -> 15x20 stride-16 map
#: Synthetic object classes (width, height) in pixels, jittered +-15 %.
SHAPES = [(48, 48), (96, 96), (64, 128), (128, 64)]


@pytest.fixture(autouse=True)
def _one_thread():
    """Single-threaded torch: the machine is shared and 2-thread OpenMP
    barriers get very slow when another process holds a core."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def synthetic_features(n, *, seed):
    """Random 112-ch 15x20 maps with 0-3 objects each.

    Background cells are N(0, 1).  Cells covered by an object are mixed with
    a pattern identifying its shape class, and the object's centre cell with a
    "centre" pattern; mixing keeps the per-cell energy the same, so an
    untrained head cannot find objects by feature magnitude.
    """
    rng = np.random.default_rng(seed)
    patterns = np.random.default_rng(1234).normal(size=(len(SHAPES) + 1, 112)).astype(np.float32)
    feats = rng.normal(size=(n, 112, 15, 20)).astype(np.float32)
    gts = []
    for i in range(n):
        boxes = []
        for _ in range(rng.integers(0, 4)):
            s = rng.integers(len(SHAPES))
            bw, bh = np.array(SHAPES[s]) * rng.uniform(0.85, 1.15, 2)
            x0, y0 = rng.uniform(0, W - bw), rng.uniform(0, H - bh)
            cx0, cy0 = int(np.floor(x0 / 16 + 0.5)), int(np.floor(y0 / 16 + 0.5))
            cx1, cy1 = int(np.ceil((x0 + bw) / 16 - 0.5)), int(np.ceil((y0 + bh) / 16 - 0.5))
            region = feats[i, :, cy0:cy1, cx0:cx1]
            region[...] = 0.6 * patterns[s][:, None, None] + 0.8 * region
            cx, cy = int((x0 + bw / 2) // 16), int((y0 + bh / 2) // 16)
            feats[i, :, cy, cx] = 0.6 * patterns[-1] + 0.8 * feats[i, :, cy, cx]
            boxes.append([x0, y0, x0 + bw, y0 + bh])
        gts.append(np.array(boxes, np.float32).reshape(-1, 4))
    return torch.from_numpy(feats), gts


def recall(net, feats, gts, *, iou=0.5):
    """Fraction of GT boxes matched by some proposal at IoU >= iou."""
    hit = total = 0
    for f, g in zip(feats, gts):
        boxes, _ = net.propose(f[None], (W, H))
        total += len(g)
        if len(g) and len(boxes):
            best = box_iou(torch.from_numpy(g), torch.from_numpy(boxes)).max(dim=1).values
            hit += int((best >= iou).sum())
    return hit / total


def _state_equal(a, b):
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0, msg=f"state_dict[{k!r}] differs")


@pytest.fixture(scope="module")
def small_data():
    return synthetic_features(16, seed=5)


# Config ---------------------------------------------------------------------

def test_config_round_trip_and_validation():
    c = ProposalConfig(anchor_sizes=[32, 64], ratios=[1.0])
    assert c.anchor_sizes == (32.0, 64.0) and c.num_anchors == 2
    d = c.to_dict()
    assert isinstance(d["anchor_sizes"], list)
    assert ProposalConfig.from_dict(d) == c
    with pytest.raises(ValueError, match="unknown keys \\['bogus'\\]"):
        ProposalConfig.from_dict({**d, "bogus": 1})
    with pytest.raises(ValueError, match="negative_iou"):
        ProposalConfig(negative_iou=0.7, positive_iou=0.6)
    with pytest.raises(ValueError, match="min_size"):
        ProposalConfig(min_size=200, max_size=100)


# Inference ------------------------------------------------------------------

def test_propose_contract():
    cfg = ProposalConfig()
    net = RegionProposalNet(cfg, generator=torch.Generator().manual_seed(0))
    feats, _ = synthetic_features(3, seed=0)
    for f in feats:
        boxes, scores = net.propose(f[None], (W, H))
        assert boxes.dtype == np.float32 and scores.dtype == np.float32
        assert boxes.shape == (len(scores), 4)
        assert 0 < len(scores) <= cfg.top_n
        assert np.all(np.diff(scores) <= 0), scores
        assert np.all((scores >= 0) & (scores <= 1))
        assert np.all(boxes[:, :2] >= 0) and np.all(boxes[:, 2] <= W) and np.all(boxes[:, 3] <= H)
        side = np.concatenate([boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]])
        assert np.all(side >= cfg.min_size - 1e-4) and np.all(side <= cfg.max_size + 1e-4)
        iou = box_iou(torch.from_numpy(boxes), torch.from_numpy(boxes))
        assert float((iou - torch.eye(len(boxes))).max()) <= cfg.nms_iou + 1e-6


def test_propose_fast_path_matches_forward():
    net = RegionProposalNet(generator=torch.Generator().manual_seed(3))
    torch.nn.init.normal_(net.head.deltas.weight, std=0.05, generator=torch.Generator().manual_seed(4))
    f = torch.randn(1, 112, 15, 20, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        logits, deltas = net(f)
        fast_logits, fast_deltas = net.head.predict_one(f)
    torch.testing.assert_close(fast_logits, logits[0], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(fast_deltas, deltas[0], rtol=1e-5, atol=1e-6)


def test_propose_returns_empty_when_everything_is_filtered():
    net = RegionProposalNet(ProposalConfig(min_size=400, max_size=500))
    boxes, scores = net.propose(torch.randn(1, 112, 15, 20), (W, H))
    assert boxes.shape == (0, 4) and boxes.dtype == np.float32
    assert scores.shape == (0,) and scores.dtype == np.float32


def test_propose_rejects_mismatched_inputs():
    net = RegionProposalNet()
    with pytest.raises(ValueError, match="15x20"):
        net.propose(torch.randn(1, 112, 8, 10), (W, H))
    with pytest.raises(ValueError, match="112"):
        net.propose(torch.randn(1, 40, 15, 20), (W, H))
    with pytest.raises(ValueError, match="one frame"):
        net.propose(torch.randn(2, 112, 15, 20), (W, H))


# Training -------------------------------------------------------------------

def test_label_anchors_best_anchor_is_positive():
    cfg = ProposalConfig(positive_iou=0.99)
    net = RegionProposalNet(cfg)
    anchors = net.anchors((15, 20))
    gt = torch.tensor([[100.0, 50.0, 137.0, 70.0]])  # matches no anchor at 0.99
    labels, match = label_anchors(anchors, gt, cfg)
    best = int(box_iou(anchors, gt)[:, 0].argmax())
    assert labels[best] == 1 and match[best] == 0
    labels_empty, _ = label_anchors(anchors, torch.zeros(0, 4), cfg)
    assert bool((labels_empty == 0).all())


def test_training_learns_meta_attention():
    train_f, train_gt = synthetic_features(48, seed=0)
    test_f, test_gt = synthetic_features(40, seed=1)
    untrained, _ = train_proposal_head(train_f, train_gt, (W, H), seed=0, epochs=0,
                                       progress=False)
    net, history = train_proposal_head(train_f, train_gt, (W, H), seed=0, epochs=8,
                                       lr=3e-3, progress=False)
    assert [h["epoch"] for h in history] == list(range(1, 9))
    assert history[-1]["loss"] < 0.5 * history[0]["loss"], history
    for h in history:
        np.testing.assert_allclose(h["loss"], h["cls"] + h["reg"], rtol=1e-5)
    before, after = recall(untrained, test_f, test_gt), recall(net, test_f, test_gt)
    assert after >= 0.8, (before, after)
    assert after >= before + 0.3, (before, after)


def test_same_seed_same_weights(small_data):
    feats, gts = small_data
    kw = dict(seed=7, epochs=2, batch_size=8, progress=False)
    a, ha = train_proposal_head(feats, gts, (W, H), **kw)
    b, hb = train_proposal_head(feats, gts, (W, H), **kw)
    c, _ = train_proposal_head(feats, gts, (W, H), **{**kw, "seed": 8})
    _state_equal(a.state_dict(), b.state_dict())
    assert ha == hb
    assert not torch.equal(a.head.conv.weight, c.head.conv.weight)


def test_resume_matches_uninterrupted_run(small_data, tmp_path):
    feats, gts = small_data
    kw = dict(seed=3, batch_size=8, progress=False)
    full, full_hist = train_proposal_head(feats, gts, (W, H), epochs=3, **kw)
    ckpt = tmp_path / "rpn.ckpt"
    _, part_hist = train_proposal_head(feats, gts, (W, H), epochs=1, checkpoint_path=ckpt, **kw)
    state = load_training_checkpoint(ckpt)
    assert state["epoch"] == 1 and len(part_hist) == 1
    resumed, hist = train_proposal_head(feats, gts, (W, H), epochs=3, checkpoint_path=ckpt,
                                        resume_state=ckpt, **kw)
    _state_equal(full.state_dict(), resumed.state_dict())
    assert hist == full_hist
    assert load_training_checkpoint(ckpt)["epoch"] == 3
    with pytest.raises(ValueError, match="seed"):
        train_proposal_head(feats, gts, (W, H), epochs=3, resume_state=ckpt,
                            **{**kw, "seed": 4})


def test_training_validates_gt_boxes(small_data):
    feats, gts = small_data
    bad = [g.copy() for g in gts]
    bad[2] = np.array([[10, 10, 5, 50]], np.float32)
    with pytest.raises(ValueError, match=r"gt_boxes\[2\]\[0\] = \[10.0, 10.0, 5.0, 50.0\]"):
        train_proposal_head(feats, bad, (W, H), seed=0, epochs=1, progress=False)
    with pytest.raises(ValueError, match="16 feature maps"):
        train_proposal_head(feats, gts[:3], (W, H), seed=0, epochs=1, progress=False)


# Persistence ----------------------------------------------------------------

@pytest.fixture(scope="module")
def trained_net(small_data):
    feats, gts = small_data
    net, _ = train_proposal_head(feats, gts, (W, H), ProposalConfig(top_n=12), seed=1,
                                 epochs=1, progress=False)
    return net


def test_save_load_round_trip_exact(trained_net, small_data, tmp_path):
    path = tmp_path / "sub" / "rpn.pt"
    extra = {"trained_on": "synthetic", "epochs": 1, "history": [{"loss": 0.5}], "t": torch.ones(2)}
    save_proposal_net(trained_net, path, extra=extra)
    loaded = load_proposal_net(path)
    assert loaded.config == trained_net.config
    _state_equal(loaded.state_dict(), trained_net.state_dict())
    assert loaded.extra["history"] == extra["history"] and loaded.extra["epochs"] == 1
    torch.testing.assert_close(loaded.extra["t"], torch.ones(2))
    f = small_data[0][:1]
    for got, want in zip(loaded.propose(f, (W, H)), trained_net.propose(f, (W, H))):
        np.testing.assert_array_equal(got, want)
    assert not any(p.name.endswith(".tmp") for p in path.parent.iterdir())


def test_save_rejects_unloadable_extra(trained_net, tmp_path):
    with pytest.raises(TypeError, match=r"extra\['cfg'\]"):
        save_proposal_net(trained_net, tmp_path / "x.pt", extra={"cfg": ProposalConfig()})
    assert not (tmp_path / "x.pt").exists()


def test_load_missing_file(tmp_path):
    path = tmp_path / "nope.pt"
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        load_proposal_net(path)


def test_load_corrupt_files(trained_net, tmp_path):
    good = tmp_path / "good.pt"
    save_proposal_net(trained_net, good, extra={})
    data = good.read_bytes()

    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated.pt.*could not be read"):
        load_proposal_net(truncated)

    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file at all")
    with pytest.raises(ValueError, match="junk.pt"):
        load_proposal_net(junk)

    payload = torch.load(good, weights_only=True)

    def write(name, obj):
        p = tmp_path / name
        torch.save(obj, p)
        return p

    with pytest.raises(ValueError, match="tag.pt.*format 'something/else'"):
        load_proposal_net(write("tag.pt", {**payload, "format": "something/else"}))
    with pytest.raises(ValueError, match="keys.pt.*has keys"):
        load_proposal_net(write("keys.pt", {k: v for k, v in payload.items() if k != "extra"}))
    sd = dict(payload["state_dict"])
    sd["conv.weight"] = torch.zeros(3, 3)
    with pytest.raises(ValueError, match=r"shape.pt.*state_dict\['conv.weight'\] has shape \(3, 3\)"):
        load_proposal_net(write("shape.pt", {**payload, "state_dict": sd}))
    sd = dict(payload["state_dict"])
    del sd["deltas.bias"]
    with pytest.raises(ValueError, match=r"missing.pt.*missing \['deltas.bias'\]"):
        load_proposal_net(write("missing.pt", {**payload, "state_dict": sd}))
    bad_cfg = {**payload["config"], "top_n": 0}
    with pytest.raises(ValueError, match="cfg.pt.*bad config.*top_n"):
        load_proposal_net(write("cfg.pt", {**payload, "config": bad_cfg}))
    # The good file still loads and carries the format tag.
    assert payload["format"] == FORMAT
    assert dataclasses.asdict(load_proposal_net(good).config) == dataclasses.asdict(trained_net.config)


def test_progress_bar_does_not_break_training(small_data, capsys):
    feats, gts = small_data
    net, history = train_proposal_head(feats[:4], gts[:4], (W, H), seed=0, epochs=1, progress=True)
    assert len(history) == 1 and np.isfinite(history[0]["loss"])


# Backbone early exit ----------------------------------------------------------

def test_stride16_features_matches_feature_stages():
    pytest.importorskip("efficientnet_lite_pytorch")
    from drake_objattn.perception.backbone import load_efficientnet_lite0
    from drake_objattn.perception.backbone_stages import feature_stages
    from drake_objattn.perception.backbone_stages import stride16_features

    model = load_efficientnet_lite0()
    x = torch.randn(2, 3, 48, 80, generator=torch.Generator().manual_seed(0))
    with torch.inference_mode():
        want = feature_stages(model, x)[16]
        got = stride16_features(model, x)
    assert got.shape == (2, 112, 3, 5)
    torch.testing.assert_close(got, want, rtol=0, atol=0)
