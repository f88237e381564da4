"""Task-specific attention W (Devin et al. 2018): model, training, persistence."""

import numpy as np
import pytest
import torch

from drake_objattn.attention.config import AttentionConfig
from drake_objattn.attention.model import (
    FORMAT,
    TaskAttentionModel,
    load_attention,
    save_attention,
)
from drake_objattn.attention.dataset import AttentionDataset
from drake_objattn.attention.training import attended_indices, evaluate_attention, train_attention
from drake_objattn.perception.hypotheses import ObjectHypotheses

D = 112
IMAGE = (320, 240)


def _unit(a):
    a = np.asarray(a, dtype=np.float64)
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def _types(seed=1, k=5):
    """k fixed random unit "object type" features; type 0 is the task object."""
    return _unit(np.random.default_rng(seed).standard_normal((k, D)))


def _frames(rng, types, n_frames, *, empty_every=0):
    """Frames with 3..8 boxes: one of type 0 (the target moves towards its
    centre) among distractors of other types. Returns (frames, index of the
    type-0 box per frame, -1 for empty frames)."""
    width, height = IMAGE
    frames, truth = [], []
    for t in range(n_frames):
        state = rng.uniform(-1, 1, 3)
        if empty_every and t % empty_every == 0:
            frames.append((ObjectHypotheses.empty(IMAGE, D), state, np.zeros(3)))
            truth.append(-1)
            continue
        n = int(rng.integers(3, 9))
        kinds = np.concatenate([[0], rng.integers(1, len(types), n - 1)])
        rng.shuffle(kinds)
        feats = _unit(types[kinds] + 0.1 * rng.standard_normal((n, D)) / np.sqrt(D))
        xy = rng.uniform(0, 1, (n, 2)) * [width - 40, height - 40]
        boxes = np.concatenate([xy, xy + 40], axis=1)
        i0 = int(np.flatnonzero(kinds == 0)[0])
        centre = (boxes[i0, :2] + 20) / [width, height]
        target = np.array([centre[0] - 0.3 * state[0], centre[1] - 0.3 * state[1], 0.1 * state[2]])
        frames.append((ObjectHypotheses(boxes, np.ones(n), feats, IMAGE), state, target))
        truth.append(i0)
    return frames, np.array(truth)


def _config(**kw):
    kw.setdefault("num_vectors", 1)
    kw.setdefault("state_dim", 3)
    return AttentionConfig(**kw)


def _batch(seed=0, b=4, n_max=6, m=2, s=3):
    g = torch.Generator().manual_seed(seed)
    f = torch.randn(b, n_max, D, generator=g)
    f = f / f.norm(dim=-1, keepdim=True)
    boxes = torch.rand(b, n_max, 4, generator=g)
    counts = torch.tensor([n_max, 3, 1, 0])[:b]
    mask = torch.arange(n_max)[None] < counts[:, None]
    state = torch.randn(b, s, generator=g)
    return f, boxes, mask, state


@pytest.fixture
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def trained():
    """A short training run on the synthetic one-object task (~0.5 s)."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        rng = np.random.default_rng(1)
        types = _types()
        train_frames, _ = _frames(rng, types, 150)
        test_frames, test_truth = _frames(rng, types, 100)
        dataset = AttentionDataset.from_frames(train_frames)
        model, history = train_attention(dataset, _config(lr=5e-3), seed=0, steps=300,
                                         progress=False)
    finally:
        torch.set_num_threads(old)
    return types, dataset, AttentionDataset.from_frames(test_frames), test_truth, model, history


# --------------------------------------------------------------------------
# Model
# --------------------------------------------------------------------------


def test_gradients_reach_w():
    model = TaskAttentionModel(_config(num_vectors=2), generator=torch.Generator().manual_seed(0))
    f, boxes, mask, state = _batch()
    loss, _, _ = model.loss(f, boxes, mask, state, torch.randn(4, 3))
    loss.backward()
    assert model.W.grad is not None
    assert torch.isfinite(model.W.grad).all()
    assert model.W.grad.abs().sum() > 0
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in model.mlp.parameters())


def test_probabilities_sum_to_one_on_real_boxes_and_are_exactly_zero_on_padding():
    model = TaskAttentionModel(_config(num_vectors=2), generator=torch.Generator().manual_seed(0))
    f, boxes, mask, state = _batch()
    p = model.probabilities(f, mask)
    assert p.shape == (4, 2, 6)
    assert torch.all(p[~mask.unsqueeze(1).expand_as(p)] == 0)
    torch.testing.assert_close(p.sum(-1)[:3], torch.ones(3, 2))
    # The softmax over the real boxes is the paper's Boltzmann distribution.
    expected = torch.softmax(model.W @ f[1, :3].T, dim=-1)
    torch.testing.assert_close(p[1, :, :3], expected)


def test_changing_padded_features_and_boxes_does_not_change_outputs():
    model = TaskAttentionModel(_config(num_vectors=2), generator=torch.Generator().manual_seed(0))
    f, boxes, mask, state = _batch()
    f2, boxes2 = f.clone(), boxes.clone()
    pad = ~mask
    f2[pad] = 50.0 * torch.randn(int(pad.sum()), D)  # huge, not unit: would dominate if seen
    boxes2[pad] = torch.full((int(pad.sum()), 4), 7.0)
    exact = {"rtol": 0.0, "atol": 0.0}
    torch.testing.assert_close(model.probabilities(f2, mask), model.probabilities(f, mask), **exact)
    torch.testing.assert_close(model.soft_boxes(f2, boxes2, mask), model.soft_boxes(f, boxes, mask),
                               **exact)
    torch.testing.assert_close(model(f2, boxes2, mask, state), model(f, boxes, mask, state), **exact)


def test_frame_without_boxes_gives_zero_probabilities_zero_boxes_and_finite_gradients():
    model = TaskAttentionModel(_config(num_vectors=2, use_box_centre=True),
                               generator=torch.Generator().manual_seed(0))
    f, boxes, mask, state = _batch()  # frame 3 has no real box
    assert not mask[3].any()
    p = model.probabilities(f, mask)
    torch.testing.assert_close(p[3], torch.zeros(2, 6), rtol=0, atol=0)
    nu = model.soft_boxes(f, boxes, mask)
    assert nu.shape == (4, 2, 6)  # (x0, y0, x1, y1, cx, cy)
    torch.testing.assert_close(nu[3], torch.zeros(2, 6), rtol=0, atol=0)
    torch.testing.assert_close(model.entropy(p, mask)[3], torch.zeros(2), rtol=0, atol=0)
    # An all-empty batch: finite loss, zero entropy, finite (zero) W gradient.
    empty = torch.zeros_like(mask)
    loss, mse, ent = model.loss(f, boxes, empty, state, torch.randn(4, 3))
    assert torch.isfinite(loss) and float(ent.detach()) == 0.0
    loss.backward()
    assert torch.isfinite(model.W.grad).all()
    torch.testing.assert_close(model.W.grad, torch.zeros_like(model.W), rtol=0, atol=0)
    # A mixed batch: gradients finite everywhere.
    model.zero_grad()
    model.loss(f, boxes, mask, state, torch.randn(4, 3))[0].backward()
    assert all(torch.isfinite(p_.grad).all() for p_ in model.parameters())


def test_entropy_has_no_nan_gradient_where_probabilities_underflow():
    model = TaskAttentionModel(_config(init_scale=1e4), generator=torch.Generator().manual_seed(0))
    f, boxes, mask, state = _batch()
    model.init_vector_from_feature(0, f[0, 0])
    p = model.probabilities(f, mask)
    assert (p[0, 0, 1:] == 0).any()  # underflow to exactly 0
    model.mean_entropy(p, mask).backward()
    assert torch.isfinite(model.W.grad).all()


def test_hard_attention_single_frame_and_empty_frame():
    model = TaskAttentionModel(_config(num_vectors=2), generator=torch.Generator().manual_seed(0))
    types = _types()
    model.init_vector_from_feature(0, types[0])
    model.init_vector_from_feature(1, types[2])
    feats = types[[3, 2, 0, 1]].astype(np.float32)
    boxes = np.array([[0.1, 0.1, 0.2, 0.2], [0.3, 0.3, 0.4, 0.5], [0.6, 0.6, 0.9, 0.8],
                      [0.0, 0.5, 0.1, 0.6]], np.float32)
    nu, prob, index, probs = model.hard_attention(feats, boxes)
    np.testing.assert_array_equal(index, [2, 1])
    np.testing.assert_allclose(nu, boxes[[2, 1]])
    assert probs.shape == (2, 4) and prob.shape == (2,)
    np.testing.assert_allclose(prob, probs.max(axis=1))
    np.testing.assert_allclose(probs.sum(axis=1), [1.0, 1.0], rtol=1e-6)
    assert prob.min() > 0.99  # |w| = 10 on near-orthogonal features is peaked
    nu, prob, index, probs = model.hard_attention(np.zeros((0, D)), np.zeros((0, 4)))
    np.testing.assert_array_equal(nu, np.zeros((2, 4)))
    np.testing.assert_array_equal(prob, [0.0, 0.0])
    np.testing.assert_array_equal(index, [-1, -1])
    assert probs.shape == (2, 0)
    out = model.predict_hard(feats, boxes, np.zeros(3))
    assert out.shape == (3,) and np.all(np.isfinite(out))


def test_init_vector_from_feature_makes_that_object_the_argmax():
    rng = np.random.default_rng(3)
    types = _types()
    frames, truth = _frames(rng, types, 40)
    dataset = AttentionDataset.from_frames(frames)
    model = TaskAttentionModel(_config(), generator=torch.Generator().manual_seed(0))
    # Random init: the type-0 object is picked only by chance.
    assert np.mean(attended_indices(model, dataset)[:, 0] == truth) < 0.6
    example = frames[0][0].features[truth[0]]  # one example "crop" of the object
    model.init_vector_from_feature(0, 3.0 * example)
    torch.testing.assert_close(model.W[0].norm(), torch.tensor(10.0))
    np.testing.assert_array_equal(attended_indices(model, dataset)[:, 0], truth)


def test_abs_logits_option_makes_anti_aligned_features_attractive():
    f = torch.tensor(_types()[:2], dtype=torch.float32)
    feats = torch.stack([-f[0], f[1]])[None]  # anti-aligned with w, and unrelated
    mask = torch.ones(1, 2, dtype=torch.bool)
    for abs_logits, expected in ((False, 1), (True, 0)):
        model = TaskAttentionModel(_config(abs_logits=abs_logits))
        model.init_vector_from_feature(0, f[0])
        assert int(model.probabilities(feats, mask)[0, 0].argmax()) == expected


def test_config_validation():
    with pytest.raises(ValueError, match="num_vectors"):
        AttentionConfig(num_vectors=0)
    with pytest.raises(ValueError, match="entropy_weight"):
        AttentionConfig(entropy_weight=-1.0)
    assert AttentionConfig.from_dict(AttentionConfig(hidden=[80, 80]).to_dict()) == AttentionConfig()
    assert AttentionConfig().entropy_weight == 0.005 and AttentionConfig().hidden == (80, 80)


# --------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------


def test_training_lowers_entropy_and_the_argmax_finds_the_task_object(trained):
    _, dataset, test_set, test_truth, model, history = trained
    assert len(history) == 300 and set(history[0]) == {"step", "loss", "mse", "entropy"}
    first = np.mean([h["entropy"] for h in history[:10]])
    last = np.mean([h["entropy"] for h in history[-10:]])
    assert first > 1.4  # near uniform over 3..8 boxes at the start
    assert last < 0.5 * first
    assert history[-1]["mse"] < 0.1 * history[0]["mse"]
    accuracy = np.mean(attended_indices(model, test_set)[:, 0] == test_truth)
    assert accuracy > 0.9
    metrics = evaluate_attention(model, test_set)
    assert metrics["hard_mse"] < 0.05
    # Normalisation comes from the training data and is stored in the model.
    stats = dataset.normalization()
    np.testing.assert_allclose(model.state_mean.numpy(), stats["state_mean"], rtol=1e-6)
    np.testing.assert_allclose(model.target_std.numpy(), stats["target_std"], rtol=1e-6)


def test_same_seed_gives_identical_w_and_other_seed_does_not(one_thread):
    rng = np.random.default_rng(5)
    dataset = AttentionDataset.from_frames(_frames(rng, _types(), 40, empty_every=7)[0])
    cfg = _config(batch_size=8)
    a, hist_a = train_attention(dataset, cfg, seed=3, steps=25, progress=False)
    b, hist_b = train_attention(dataset, cfg, seed=3, steps=25, progress=False)
    c, _ = train_attention(dataset, cfg, seed=4, steps=25, progress=False, num_threads=None)
    assert torch.get_num_threads() == 1  # the caller's setting is restored
    torch.testing.assert_close(a.W, b.W, rtol=0, atol=0)
    for key, value in a.state_dict().items():
        torch.testing.assert_close(b.state_dict()[key], value, rtol=0, atol=0)
    assert hist_a == hist_b
    assert not torch.equal(a.W, c.W)


def test_resume_from_checkpoint_is_bit_identical(tmp_path, one_thread):
    rng = np.random.default_rng(6)
    dataset = AttentionDataset.from_frames(_frames(rng, _types(), 30)[0])
    cfg = _config(batch_size=8)
    full, full_hist = train_attention(dataset, cfg, seed=1, steps=20, progress=False)
    ck = tmp_path / "ck.pt"
    train_attention(dataset, cfg, seed=1, steps=9, progress=False, checkpoint_path=ck)
    resumed, hist = train_attention(dataset, cfg, seed=1, steps=20, progress=False,
                                    checkpoint_path=ck, resume=True)
    torch.testing.assert_close(resumed.W, full.W, rtol=0, atol=0)
    assert hist == full_hist
    with pytest.raises(ValueError, match="seed"):
        train_attention(dataset, cfg, seed=2, steps=20, progress=False, checkpoint_path=ck,
                        resume=True)


def test_freeze_and_finetune_from_a_loaded_model(trained, tmp_path):
    types, dataset, _, _, model, _ = trained
    path = save_attention(model, tmp_path / "attn.pt", extra={"note": "base"})
    base = load_attention(path)
    # Policy training: W held fixed, MLP trained.
    fixed, _ = train_attention(dataset, seed=0, steps=5, init_model=base, freeze="W",
                               progress=False)
    torch.testing.assert_close(fixed.W, base.W, rtol=0, atol=0)
    assert not torch.equal(fixed.mlp[0].weight, base.mlp[0].weight)
    # Finetuning W only; normalisation of the loaded model is kept.
    other = AttentionDataset.from_frames(_frames(np.random.default_rng(9), types, 20)[0])
    tuned, _ = train_attention(other, seed=0, steps=5, init_model=base, freeze=["mlp"],
                               progress=False)
    assert not torch.equal(tuned.W, base.W)
    torch.testing.assert_close(tuned.mlp[0].weight, base.mlp[0].weight, rtol=0, atol=0)
    torch.testing.assert_close(tuned.state_mean, base.state_mean, rtol=0, atol=0)
    torch.testing.assert_close(base.W, load_attention(path).W, rtol=0, atol=0)  # not modified
    with pytest.raises(ValueError, match="structural"):
        train_attention(dataset, _config(num_vectors=2), seed=0, steps=1, init_model=base,
                        progress=False)
    with pytest.raises(ValueError, match="freeze"):
        train_attention(dataset, seed=0, steps=1, freeze="everything", progress=False)


def test_init_vectors_argument_starts_on_the_example_object():
    rng = np.random.default_rng(4)
    types = _types()
    frames, truth = _frames(rng, types, 30)
    dataset = AttentionDataset.from_frames(frames)
    model, _ = train_attention(dataset, _config(), seed=0, steps=0, progress=False,
                               init_vectors=[types[0]])
    np.testing.assert_array_equal(attended_indices(model, dataset)[:, 0], truth)


# --------------------------------------------------------------------------
# Persistence
# --------------------------------------------------------------------------


def test_save_load_round_trip_is_exact(trained, tmp_path):
    _, _, test_set, _, model, history = trained
    path = save_attention(model, tmp_path / "sub" / "attn.pt",
                          extra={"history": history[-3:], "task": "pour"})
    loaded = load_attention(path)
    assert loaded.config == model.config
    assert loaded.extra == {"history": history[-3:], "task": "pour"}
    assert set(loaded.state_dict()) == set(model.state_dict())
    for key, value in model.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[key], value, rtol=0, atol=0)
    f, b, m, s, _ = test_set.tensors()
    with torch.no_grad():
        torch.testing.assert_close(loaded(f, b, m, s), model(f, b, m, s), rtol=0, atol=0)
    assert not list(path.parent.glob(".*.tmp"))  # atomic write left no temp file


def test_load_errors_name_the_path_and_problem(tmp_path):
    missing = tmp_path / "nope.pt"
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        load_attention(missing)
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="corrupt.pt.*could not be read"):
        load_attention(corrupt)
    model = TaskAttentionModel(_config())
    good = save_attention(model, tmp_path / "good.pt", extra={})
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[:100])
    with pytest.raises(ValueError, match="truncated.pt"):
        load_attention(truncated)
    payload = torch.load(good, weights_only=True)
    wrong = tmp_path / "wrong_format.pt"
    torch.save({**payload, "format": "something/else"}, wrong)
    with pytest.raises(ValueError, match="wrong_format.pt.*format"):
        load_attention(wrong)
    shapes = tmp_path / "shapes.pt"
    torch.save({**payload, "state_dict": {**payload["state_dict"], "W": torch.zeros(2, D)}}, shapes)
    with pytest.raises(ValueError, match=r"shapes.pt.*'W'.*shape \(2, 112\)"):
        load_attention(shapes)
    keys = tmp_path / "keys.pt"
    sd = dict(payload["state_dict"])
    del sd["state_mean"]
    torch.save({**payload, "state_dict": sd}, keys)
    with pytest.raises(ValueError, match="keys.pt.*missing.*state_mean"):
        load_attention(keys)
    with pytest.raises(TypeError, match="extra"):
        save_attention(model, tmp_path / "bad_extra.pt", extra={"x": object()})
    assert payload["format"] == FORMAT


# --------------------------------------------------------------------------
# Dataset
# --------------------------------------------------------------------------


def test_from_frames_pads_normalises_and_keeps_empty_frames():
    rng = np.random.default_rng(2)
    frames, truth = _frames(rng, _types(), 10, empty_every=4)
    ds = AttentionDataset.from_frames(frames)
    counts = [len(h) for h, _, _ in frames]
    assert ds.features.shape == (10, max(counts), D) and ds.features.dtype == np.float32
    assert ds.boxes_norm.shape == (10, max(counts), 4)
    assert ds.state.shape == (10, 3) and ds.target.shape == (10, 3)
    np.testing.assert_array_equal(ds.mask.sum(axis=1), counts)
    assert not ds.mask[0].any() and not ds.mask[4].any()
    np.testing.assert_allclose(ds.boxes_norm[1, :counts[1]], frames[1][0].normalized_boxes())
    np.testing.assert_array_equal(ds.features[~ds.mask], 0.0)
    idx = attended_indices(TaskAttentionModel(_config()), ds)
    np.testing.assert_array_equal(idx[[0, 4, 8], 0], [-1, -1, -1])
    assert truth[0] == -1


def test_bad_datasets_raise_clear_errors():
    rng = np.random.default_rng(2)
    frames, _ = _frames(rng, _types(), 6)
    good = AttentionDataset.from_frames(frames)
    arrays = {k: getattr(good, k) for k in ("features", "boxes_norm", "mask", "state", "target")}
    with pytest.raises(ValueError, match="zero frames"):
        AttentionDataset.from_frames([])
    with pytest.raises(ValueError, match="zero frames"):
        AttentionDataset(**{k: v[:0] for k, v in arrays.items()})
    with pytest.raises(ValueError, match=r"lack field.*'target'"):
        AttentionDataset.from_arrays({k: v for k, v in arrays.items() if k != "target"})
    with pytest.raises(ValueError, match="AttentionDataset.state is missing"):
        AttentionDataset(**{**arrays, "state": None})
    with pytest.raises(ValueError, match=r"boxes_norm must have shape \(6, \d+, 4\).*got \(6, \d+, 3\)"):
        AttentionDataset(**{**arrays, "boxes_norm": arrays["boxes_norm"][..., :3]})
    with pytest.raises(ValueError, match=r"mask must have shape"):
        AttentionDataset(**{**arrays, "mask": arrays["mask"][:5]})
    with pytest.raises(ValueError, match=r"target must be \(6, k\).*got shape \(5, 3\)"):
        AttentionDataset(**{**arrays, "target": arrays["target"][:5]})
    with pytest.raises(ValueError, match=r"features must be \(T, Nmax, D\)"):
        AttentionDataset(**{**arrays, "features": arrays["features"][0]})
    with pytest.raises(ValueError, match="unit rows"):
        AttentionDataset(**{**arrays, "features": 2.0 * arrays["features"]})
    with pytest.raises(ValueError, match="non-finite"):
        AttentionDataset(**{**arrays, "state": np.full((6, 3), np.nan)})
    with pytest.raises(ValueError, match=r"frame 2 must be \(hypotheses, state, target\), got 2 items"):
        AttentionDataset.from_frames(frames[:2] + [frames[2][:2]])
    with pytest.raises(ValueError, match=r"frame 1: state has shape \(2,\), frame 0 has \(3,\)"):
        AttentionDataset.from_frames([frames[0], (frames[1][0], np.zeros(2), frames[1][2])])
    with pytest.raises(ValueError, match="frame 1: target is missing"):
        AttentionDataset.from_frames([frames[0], (frames[1][0], frames[1][1], None)])
    short = frames[1][0]
    short = ObjectHypotheses(short.boxes, short.scores, short.features[:, :50] * 0 + 1 / np.sqrt(50),
                             IMAGE)
    with pytest.raises(ValueError, match=r"frame 1: features have shape \(\d+, 50\)"):
        AttentionDataset.from_frames([frames[0], (short, frames[1][1], frames[1][2])])
    with pytest.raises(ValueError, match="state_dim=4 does not match the dataset's 3"):
        train_attention(good, _config(state_dim=4), seed=0, steps=1, progress=False)


def test_objectness_prior_breaks_an_unsure_attention_towards_the_object():
    import dataclasses

    model = TaskAttentionModel(_config(num_vectors=1), generator=torch.Generator().manual_seed(0))
    types = _types()
    model.init_vector_from_feature(0, types[0])
    # two boxes of one object: the attention leans 0.57 / 0.43 to the part,
    # whose objectness is 0.06 against the whole's 1.0
    w = model.W.detach().numpy()[0] / np.linalg.norm(model.W.detach().numpy()[0])
    other = types[1] - (types[1] @ w) * w
    other /= np.linalg.norm(other)
    a, b = 0.30, 0.28  # cosines with w: logits 3.0 and 2.8
    feats = np.stack([a * w + np.sqrt(1 - a * a) * other,
                      b * w + np.sqrt(1 - b * b) * other]).astype(np.float32)
    boxes = np.array([[0.5, 0.2, 0.6, 0.3], [0.45, 0.2, 0.6, 0.45]], np.float32)
    scores = np.array([0.06, 1.0], np.float32)
    _, prob, index, _ = model.hard_attention(feats, boxes, scores)
    assert index[0] == 0 and 0.5 < prob[0] < 0.6  # beta 0: the paper's argmax
    model.config = dataclasses.replace(model.config, objectness_prior=1.0)
    _, prob, index, probs = model.hard_attention(feats, boxes, scores)
    assert index[0] == 1
    np.testing.assert_allclose(probs.sum(axis=1), [1.0], rtol=1e-6)
    # p_i s_i renormalised
    p0 = 1 / (1 + np.exp(-0.2))  # logits 10 cos: 3.0 and 2.8
    np.testing.assert_allclose(prob[0], (1 - p0) / ((1 - p0) + p0 * 0.06), rtol=1e-3)
    _, _, index, _ = model.hard_attention(feats, boxes)  # no scores: plain argmax
    assert index[0] == 0
    with pytest.raises(ValueError, match="scores has 3 entries for 2 features"):
        model.hard_attention(feats, boxes, np.ones(3))
    with pytest.raises(ValueError, match="objectness_prior"):
        AttentionConfig(objectness_prior=-1.0)
    assert AttentionConfig.from_dict({"num_vectors": 1}).objectness_prior == 0.0


def test_depth_occlusion_is_off_for_legacy_files_and_sets_the_run_time_perception():
    from drake_objattn.attention.pipeline import perception_config_for
    from drake_objattn.perception.loaded_models import DEPTH_OCCLUSION, PerceptionConfig

    assert AttentionConfig.from_dict({"num_vectors": 1}).depth_occlusion is False
    with pytest.raises(ValueError, match="depth_occlusion must be a bool"):
        AttentionConfig(depth_occlusion=1)
    for flag in (False, True):
        model = TaskAttentionModel(AttentionConfig(depth_occlusion=flag))
        config = perception_config_for(model)
        got = {k: getattr(config, k) for k in DEPTH_OCCLUSION}
        assert got == (DEPTH_OCCLUSION if flag
                       else {k: getattr(PerceptionConfig(), k) for k in DEPTH_OCCLUSION})
        assert (config.depth_gap > 0) is flag
