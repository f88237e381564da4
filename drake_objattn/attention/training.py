"""Learning the task-specific attention W from a few demonstrations.

* :class:`~drake_objattn.attention.dataset.AttentionDataset` (attention/dataset.py)
  -- the demonstration frames padded to ``Nmax`` proposals.
* :func:`train_attention` -- Adam on MSE + lambda * entropy (soft attention),
  deterministic for a seed, optionally finetuning a loaded model, freezing W
  or the MLP, checkpointing and resuming.
* :func:`attended_indices` -- the hard (argmax) choice of every frame.

The state and target are standardised with the training data's mean/std; the
statistics are stored in the model's buffers (and so in its file), so the
run-time policy normalises exactly as training did.  Torch/numpy only.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from drake_objattn.atomic_io import atomic_write
from drake_objattn.attention.config import AttentionConfig
from drake_objattn.attention.dataset import AttentionDataset
from drake_objattn.attention.model import TaskAttentionModel, load_state_checked
from drake_objattn.torch_io import torch_load

PathLike = str | os.PathLike

CHECKPOINT_FORMAT = "drake_objattn.attention_checkpoint/1"
FREEZABLE = ("W", "mlp")


# --------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------


def _normalize_freeze(freeze) -> list[str]:
    if freeze is None:
        return []
    items = [freeze] if isinstance(freeze, str) else list(freeze)
    bad = [x for x in items if x not in FREEZABLE]
    if bad:
        raise ValueError(f"freeze entries must be among {FREEZABLE!r}, got {bad!r}")
    return sorted(set(items))


def _write_checkpoint(path: PathLike, state: dict[str, Any]) -> None:
    buf = io.BytesIO()
    torch.save(state, buf)
    atomic_write(path, buf.getvalue())


def load_training_checkpoint(path: PathLike) -> dict[str, Any]:
    """Read a :func:`train_attention` checkpoint (FileNotFoundError /
    ValueError naming the path)."""
    obj = torch_load(path, what="attention training checkpoint")
    if not isinstance(obj, dict) or obj.get("format") != CHECKPOINT_FORMAT:
        tag = obj.get("format") if isinstance(obj, dict) else type(obj).__name__
        raise ValueError(f"{os.fspath(path)!r} is not an attention training checkpoint: "
                         f"format {tag!r}, expected {CHECKPOINT_FORMAT!r}")
    need = {"config", "state_dict", "optimizer", "step", "history", "generator_state",
            "order", "pos", "seed", "data", "freeze"}
    missing = sorted(need - set(obj))
    if missing:
        raise ValueError(f"attention training checkpoint {os.fspath(path)!r} lacks keys {missing!r}")
    return obj


def train_attention(
    dataset: AttentionDataset,
    config: AttentionConfig | None = None,
    *,
    seed: int,
    steps: int | None = None,
    epochs: int | None = None,
    init_model: TaskAttentionModel | None = None,
    init_vectors: Sequence[Any] | Mapping[int, Any] | None = None,
    freeze: str | Iterable[str] | None = None,
    progress: bool = True,
    checkpoint_path: PathLike | None = None,
    checkpoint_every: int = 500,
    resume: bool = False,
    num_threads: int | None = 1,
) -> tuple[TaskAttentionModel, list[dict[str, float]]]:
    """Train W and the movement MLP on demonstration frames.

    Args:
        dataset: the frames (see :class:`AttentionDataset`).
        config: shapes and settings; default: ``init_model.config`` or an
            :class:`AttentionConfig` with the dataset's dims.  Its
            feature/state/target dims must fit the dataset; when finetuning,
            its structural fields (:data:`STRUCTURAL_FIELDS`) must equal
            ``init_model``'s (lr, batch_size, entropy_weight may differ).
        seed: seeds the ONE ``torch.Generator`` that draws the initial W/MLP
            and every batch: same seed + data (+ thread count) => the same W.
        steps / epochs: training length, at most one of them (an epoch is
            ceil(T / batch_size) steps); default ``config.steps``.
        init_model: finetune: start from this model's W, MLP and
            normalisation (kept, so its MLP's input/output scaling stays
            valid); it is not modified.
        init_vectors: initialise w_j from example features (the paper's
            init-from-one-crop): a sequence of M features (None to keep the
            random w_j) or a ``{j: feature}`` mapping; applied after
            ``init_model``.
        freeze: ``"W"`` (train the MLP only, e.g. the policy with w fixed),
            ``"mlp"``, or a list of them.
        progress: tqdm bar (stderr) showing loss and entropy.
        checkpoint_path: write a resumable checkpoint there atomically every
            ``checkpoint_every`` steps and at the end.
        resume: continue from ``checkpoint_path`` if it exists (bit-identical
            to an uninterrupted run; the config, seed, data and freeze must
            match).  A missing checkpoint starts afresh.
        num_threads: torch intra-op threads while training (restored after);
            None keeps the caller's setting.  The default 1 is the fastest
            for these tiny batches (measured on 2 cores, 3000 steps on 1001
            frames with Nmax = 30: 6.4 s at 1 thread, 30 s at 2 threads, and
            311 s at 2 threads while another job loaded the cores) and makes the result independent of the
            machine's core count.

    Returns:
        ``(model, history)``: the trained model (eval mode; ``model.extra``
        describes the run) and one ``{"step", "loss", "mse", "entropy"}``
        dict per step (mse in normalised target units; entropy is the mean
        over frames with proposals).
    """
    if not isinstance(dataset, AttentionDataset):
        raise TypeError(f"dataset must be an AttentionDataset, got {type(dataset).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an int, got {seed!r}")
    if init_model is not None and not isinstance(init_model, TaskAttentionModel):
        raise TypeError(f"init_model must be a TaskAttentionModel, got {type(init_model).__name__}")
    if config is None:
        config = (init_model.config if init_model is not None else
                  AttentionConfig(feature_dim=dataset.feature_dim, state_dim=dataset.state_dim,
                                  target_dim=dataset.target_dim))
    for name in ("feature_dim", "state_dim", "target_dim"):
        if getattr(config, name) != getattr(dataset, name):
            raise ValueError(f"config.{name}={getattr(config, name)} does not match the dataset's "
                             f"{getattr(dataset, name)}")
    if init_model is not None and init_model.config.structure() != config.structure():
        diff = {k: (v, config.structure()[k]) for k, v in init_model.config.structure().items()
                if config.structure()[k] != v}
        raise ValueError(f"init_model's config differs from config in structural fields "
                         f"(init_model, config): {diff!r}")
    if steps is not None and epochs is not None:
        raise ValueError("give steps or epochs, not both")
    for name, value in (("steps", steps), ("epochs", epochs)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 0):
            raise ValueError(f"{name} must be a non-negative int, got {value!r}")
    if isinstance(checkpoint_every, bool) or not isinstance(checkpoint_every, int) or checkpoint_every < 1:
        raise ValueError(f"checkpoint_every must be a positive int, got {checkpoint_every!r}")
    if resume and checkpoint_path is None:
        raise ValueError("resume=True needs a checkpoint_path")
    frozen = _normalize_freeze(freeze)
    if set(frozen) == set(FREEZABLE):
        raise ValueError("freeze covers W and the MLP: nothing left to train")

    n_frames = len(dataset)
    batch_size = min(config.batch_size, n_frames)
    total_steps = (steps if steps is not None else
                   epochs * math.ceil(n_frames / batch_size) if epochs is not None else config.steps)

    generator = torch.Generator().manual_seed(seed)
    model = TaskAttentionModel(config, generator=generator)
    if init_model is not None:
        model.load_state_dict(init_model.state_dict())
    else:
        model.set_normalization(**dataset.normalization())
    if init_vectors is not None:
        items = (init_vectors.items() if isinstance(init_vectors, Mapping)
                 else enumerate(init_vectors))
        for j, f in items:
            if f is not None:
                model.init_vector_from_feature(int(j), f)
    model.W.requires_grad_("W" not in frozen)
    for p in model.mlp.parameters():
        p.requires_grad_("mlp" not in frozen)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=config.lr)

    features, boxes, mask, state, target = dataset.tensors()
    fingerprint = dataset.fingerprint()
    history: list[dict[str, float]] = []
    step = 0
    order = torch.randperm(n_frames, generator=generator)
    pos = 0

    def checkpoint():
        _write_checkpoint(checkpoint_path, {
            "format": CHECKPOINT_FORMAT, "config": config.to_dict(),
            "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
            "optimizer": optimizer.state_dict(), "step": step, "history": history,
            "generator_state": generator.get_state(), "order": order.clone(), "pos": pos,
            "seed": seed, "data": fingerprint, "freeze": frozen, "total_steps": total_steps,
        })

    if resume and os.path.isfile(os.fspath(checkpoint_path)):
        where = f"attention training checkpoint {os.fspath(checkpoint_path)!r}"
        ck = load_training_checkpoint(checkpoint_path)
        if ck["config"] != config.to_dict():
            raise ValueError(f"{where} was made with config {ck['config']!r}, not {config.to_dict()!r}")
        if ck["seed"] != seed or ck["data"] != fingerprint or list(ck["freeze"]) != frozen:
            raise ValueError(f"{where} was made with seed {ck['seed']!r}, freeze {ck['freeze']!r} on "
                             f"data {ck['data']!r}; this run has seed {seed!r}, freeze {frozen!r}, "
                             f"data {fingerprint!r}")
        if int(ck["step"]) > total_steps:  # resuming it would return more steps than asked
            made_for = ck.get("total_steps")  # older checkpoints did not record it
            raise ValueError(f"{where} is at step {int(ck['step'])}"
                             + (f" of a {int(made_for)}-step run" if made_for is not None else "")
                             + f", beyond the {total_steps} steps asked for: give --steps "
                             f"{int(made_for or ck['step'])} to resume it, or delete it to start "
                             "afresh")
        load_state_checked(model, ck["state_dict"], where)
        optimizer.load_state_dict(ck["optimizer"])
        generator.set_state(ck["generator_state"])
        order, pos, step = ck["order"].clone(), int(ck["pos"]), int(ck["step"])
        history = [dict(h) for h in ck["history"]]

    old_threads = torch.get_num_threads()
    if num_threads is not None:
        if isinstance(num_threads, bool) or not isinstance(num_threads, int) or num_threads < 1:
            raise ValueError(f"num_threads must be a positive int or None, got {num_threads!r}")
        torch.set_num_threads(num_threads)
    bar = tqdm(total=total_steps, initial=min(step, total_steps), disable=not progress,
               desc="task attention", unit="step", leave=False)
    model.train()
    try:
        while step < total_steps:
            if pos >= n_frames:
                order = torch.randperm(n_frames, generator=generator)
                pos = 0
            idx = order[pos:pos + batch_size]
            pos += batch_size
            loss, mse, ent = model.loss(features[idx], boxes[idx], mask[idx], state[idx],
                                        target[idx])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            step += 1
            record = {"step": step, "loss": float(loss.detach()), "mse": float(mse.detach()),
                      "entropy": float(ent.detach())}
            history.append(record)
            bar.update(1)
            if progress and (step % 25 == 0 or step == total_steps):
                bar.set_postfix(loss=f"{record['loss']:.4f}", entropy=f"{record['entropy']:.3f}")
            if checkpoint_path is not None and step % checkpoint_every == 0:
                checkpoint()
        if checkpoint_path is not None:
            checkpoint()
    finally:
        bar.close()
        model.eval()
        torch.set_num_threads(old_threads)
    for p in model.parameters():
        p.requires_grad_(True)
    model.extra = {
        "trained_by": "drake_objattn.attention.training",
        "seed": seed, "steps": step, "num_frames": n_frames, "freeze": frozen,
        "finetuned": init_model is not None, "data": fingerprint,
        "final": dict(history[-1]) if history else None,
    }
    return model, history


@torch.no_grad()
def attended_indices(model: TaskAttentionModel, dataset: AttentionDataset) -> np.ndarray:
    """(T, M) int64: the argmax proposal of every w_j in every frame (-1 for
    frames without proposals), i.e. the run-time hard attention."""
    features, _, mask, _, _ = dataset.tensors()
    probs = model.probabilities(features, mask)
    index = probs.argmax(dim=-1)
    index[~mask.any(dim=1)] = -1
    return index.numpy().astype(np.int64)


@torch.no_grad()
def evaluate_attention(model: TaskAttentionModel, dataset: AttentionDataset) -> dict[str, float]:
    """Soft-attention ``loss``/``mse``/``entropy`` (as in training) and the
    hard-box ``hard_mse`` (normalised target units) over the whole dataset."""
    features, boxes, mask, state, target = dataset.tensors()
    loss, mse, ent = model.loss(features, boxes, mask, state, target)
    probs = model.probabilities(features, mask)
    hard = torch.zeros_like(probs)
    hard.scatter_(-1, probs.argmax(dim=-1, keepdim=True), 1.0)
    hard = hard * mask.unsqueeze(1)
    nu = model.soft_boxes(features, boxes, mask, hard)
    pred = model.predict_from_boxes(nu, state, normalized=True)
    hard_mse = torch.mean((pred - model.normalize_target(target)) ** 2)
    return {"loss": float(loss), "mse": float(mse), "entropy": float(ent),
            "hard_mse": float(hard_mse)}


__all__ = ["train_attention", "attended_indices", "evaluate_attention",
           "load_training_checkpoint", "CHECKPOINT_FORMAT"]
