"""`objattn pretrain-rawpixels`: the raw-pixel baseline's conv layers,
pretrained to regress the brown training mug's position (Levine et al. 2016).

Data: the head camera's first frame of the pour (the arm at its start pose,
as the policy sees it) with the target mug at uniform random spots (x, y,
yaw) of its region in the scenario (diagrams/pour.yaml), labelled with the
mug's (x, y) on the table [m]. One world is built and the mug's free body
moved between renders. With `redraw_clutter_every` K >= 1 the frames come
in blocks of K, each block a world of its own drawn from the scenario's
seed and the block index, the odd blocks bare
(world/cluttered_mug_renderer.py). The rendered set is cached in
$DRAKE_OBJATTN_CACHE/rawpixels/ (keyed by scenario, count, seed, size and K), so
a rerun does not render again.

Training: RawPixelNet (conv x3 + spatial softmax + a linear layer to (x, y)),
Adam on the mean squared normalised error, seeded shuffles; a checkpoint
`<out>.checkpoint` after every epoch, from which the same command resumes
(kept when done: a rerun with more --epochs continues the run).
The last `heldout` images are never trained on: their error in mm is
recorded in the weights file and the JSON summary.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import time
from pathlib import Path

import numpy as np

DEFAULT_WEIGHTS = Path("models/perception/rawpixels_brown.pt")
#: Third entry of the image positions' seed (the GPS grid uses 5, held-out pours 17).
POSITION_STREAM = 23


@dataclasses.dataclass(frozen=True)
class RawPretrainConfig:
    seed: int = 0
    num_images: int = 2000
    heldout: int = 200  # the last images, never trained on
    epochs: int = 2  # held-out error 26 mm after 1, 4.2 mm after 2 (the shipped file)
    batch_size: int = 32
    lr: float = 3e-3
    num_threads: int = 1
    # 0: one world, only the mug moves (the shipped rawpixels_brown.pt); K >= 1:
    # a new clutter layout every K frames, every other block bare.
    redraw_clutter_every: int = 0

    def __post_init__(self):
        if self.num_images < 2 or not 1 <= self.heldout < self.num_images:
            raise ValueError(f"--num_images {self.num_images} and --heldout {self.heldout}: "
                             "need 1 <= heldout < num_images")
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise ValueError(f"bad RawPretrainConfig {self!r}")
        if self.redraw_clutter_every != 0:
            from drake_objattn.world.cluttered_mug_renderer import check_redraw_every

            check_redraw_every(self.redraw_clutter_every)


def mug_spots(scenario, num: int, seed: int) -> np.ndarray:
    """(num, 3) uniform (x, y, yaw_deg) over the target mug's region."""
    from drake_objattn.tasks.pour.conditions import target_container

    target = target_container(scenario)
    if target.region is None:
        raise ValueError(f"object {target.name!r} has a fixed xy_yaw: the raw-pixel pretraining "
                         "needs a region to draw mug positions from")
    low, high = np.asarray(target.region.low, float), np.asarray(target.region.high, float)
    rng = np.random.default_rng([int(seed), POSITION_STREAM])
    return low + rng.uniform(size=(int(num), 3)) * (high - low)


def dataset_key(scenario, config: RawPretrainConfig, downsample: int) -> str:
    key = {"scenario": repr(scenario), "n": config.num_images, "seed": config.seed,
           "downsample": downsample}
    if config.redraw_clutter_every:  # (absent when 0: the bare sets keep their key)
        key["redraw_clutter_every"] = config.redraw_clutter_every
    text = json.dumps(key, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def render_dataset(scenario, config: RawPretrainConfig, *, downsample: int,
                   progress: bool = True, data_dir: Path | None = None):
    """(images (N, h, w, 3) uint8 downsampled, labels (N, 2) mug x, y [m],
    spots (N, 3)), from the cache when rendered before."""
    from tqdm import tqdm

    from drake_objattn.atomic_io import atomic_write
    from drake_objattn.cache_paths import cache_root
    from drake_objattn.perception.raw_pixels import downsample_rgb

    data_dir = Path(data_dir) if data_dir is not None else cache_root() / "rawpixels"
    path = data_dir / f"mug_images_{dataset_key(scenario, config, downsample)}.npz"
    spots = mug_spots(scenario, config.num_images, config.seed)
    if path.is_file():
        with np.load(path) as data:
            if np.allclose(data["spots"], spots):
                return data["images"], data["labels"], spots, path
    images = [downsample_rgb(rgb, downsample)
              for rgb in tqdm(render_frames(scenario, spots, config.redraw_clutter_every),
                              total=len(spots), desc="render", unit="img", disable=not progress)]
    images = np.stack(images)
    labels = spots[:, :2].copy()
    buffer = io.BytesIO()
    np.savez(buffer, images=images, labels=labels, spots=spots)
    data_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(path, buffer.getvalue())
    return images, labels, spots, path


def render_frames(scenario, spots, redraw_clutter_every: int = 0):
    """The full-size head camera frames (H, W, 3) uint8, one per spot (x, y,
    yaw_deg): one world (MugRenderer) when `redraw_clutter_every` is 0,
    otherwise a layout per block of that many frames (ClutteredMugRenderer)."""
    if redraw_clutter_every:
        from drake_objattn.world.cluttered_mug_renderer import ClutteredMugRenderer

        renderer = ClutteredMugRenderer(scenario, spots, redraw_clutter_every)
        for i in range(len(spots)):
            yield renderer.render(i)
        return
    from drake_objattn.world.mug_renderer import MugRenderer

    renderer = MugRenderer(scenario)
    for x, y, yaw in spots:
        yield renderer.render(x, y, yaw)


def checkpoint_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".checkpoint")


def _batches(images, idx, batch_size):
    import torch

    from drake_objattn.perception.raw_pixels import RawPixelNet

    for start in range(0, len(idx), batch_size):
        sel = idx[start:start + batch_size]
        yield sel, RawPixelNet.preprocess(torch.from_numpy(images[sel]))


def heldout_error_mm(net, images, labels, batch_size: int = 64) -> dict:
    """Euclidean error [mm] of the regressed (x, y) over `images`."""
    import torch

    errors = []
    with torch.no_grad():
        for sel, x in _batches(images, np.arange(len(images)), batch_size):
            pred = net.predict_position(x).double().numpy()
            errors.append(np.linalg.norm(pred - labels[sel], axis=1) * 1000)
    e = np.concatenate(errors)
    return {"n": int(len(e)), "mean": round(float(e.mean()), 2),
            "median": round(float(np.median(e)), 2), "p90": round(float(np.percentile(e, 90)), 2),
            "max": round(float(e.max()), 2)}


def clutter_summary(net, images, labels, config: RawPretrainConfig) -> dict:
    """The layout blocks of a --redraw_clutter_every run, and the held-out
    error [mm] on its cluttered and bare frames apart."""
    from drake_objattn.world.cluttered_mug_renderer import is_bare_block

    k, n_train = config.redraw_clutter_every, config.num_images - config.heldout
    held = np.arange(n_train, config.num_images)
    bare = np.array([is_bare_block(i // k) for i in held])
    out = {"redraw_every": k, "layouts": -(-config.num_images // k),
           "bare_frames": int(sum(is_bare_block(i // k) for i in range(config.num_images))),
           # True when K does not divide the training count: the first held-out
           # frames share the last training block's layout.
           "heldout_shares_a_training_layout": bool(n_train % k)}
    for name, sel in (("cluttered", held[~bare]), ("bare", held[bare])):
        if len(sel):
            out[f"heldout_error_mm_{name}"] = heldout_error_mm(net, images[sel], labels[sel])
    return out


def _without_epochs(config: dict) -> dict:
    # redraw_clutter_every 0 is left out too: checkpoints from before the option resume.
    return {k: v for k, v in config.items()
            if k != "epochs" and not (k == "redraw_clutter_every" and not v)}


def pretrain_raw_pixels(scenario, config: RawPretrainConfig | None = None, *, out,
                        progress: bool = True, log=print, data_dir=None,
                        command: str | None = None) -> dict:
    import torch
    from tqdm import tqdm

    from drake_objattn.perception.raw_pixels import (
        RawPixelConfig,
        RawPixelNet,
        save_rawpixels,
    )
    from drake_objattn.torch_io import save_payload, torch_load

    config = config or RawPretrainConfig()
    net_config = RawPixelConfig()
    torch.set_num_threads(int(config.num_threads))
    start = time.perf_counter()
    images, labels, spots, data_path = render_dataset(
        scenario, config, downsample=net_config.downsample, progress=progress,
        data_dir=data_dir)
    render_s = time.perf_counter() - start
    n_train = config.num_images - config.heldout
    train_x, train_y = images[:n_train], labels[:n_train]
    net = RawPixelNet(net_config, generator=torch.Generator().manual_seed(config.seed))
    mean, std = train_y.mean(axis=0), train_y.std(axis=0)
    with torch.no_grad():
        net.label_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        net.label_std.copy_(torch.as_tensor(std, dtype=torch.float32))
    optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
    shuffle = np.random.default_rng([config.seed, POSITION_STREAM, 1])
    epoch, history = 0, []
    # --epochs is left out: a rerun with more (or fewer) epochs continues the same run.
    meta = {"config": _without_epochs(dataclasses.asdict(config)), "data": data_path.name}
    ckpt = checkpoint_path(out)
    if ckpt.exists():
        state = torch_load(ckpt, what="raw-pixel pretraining checkpoint")
        saved_meta = dict(state.get("meta", {}))
        saved_meta["config"] = _without_epochs(saved_meta.get("config", {}))
        if saved_meta != meta:
            raise ValueError(f"{ckpt}: the checkpoint is for other options; delete it or use "
                             "the same ones")
        net.load_state_dict(state["net"])
        optimizer.load_state_dict(state["optimizer"])
        shuffle.bit_generator.state = json.loads(state["shuffle"])
        epoch, history = int(state["epoch"]), list(state["history"])
        log(f"resuming {ckpt} after epoch {epoch}")
    norm_y = torch.as_tensor((train_y - mean) / std, dtype=torch.float32)
    bar = tqdm(total=config.epochs, initial=epoch, desc="pretrain", unit="epoch",
               disable=not progress)
    while epoch < config.epochs:
        net.train()
        order = shuffle.permutation(n_train)
        losses = []
        for sel, x in _batches(train_x, order, config.batch_size):
            loss = torch.mean((net(x) - norm_y[sel]) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
        net.eval()
        epoch += 1
        heldout = heldout_error_mm(net, images[n_train:], labels[n_train:])
        history.append({"epoch": epoch, "train_loss": round(float(np.mean(losses)), 5),
                        "heldout_mean_mm": heldout["mean"]})
        save_payload({"meta": meta, "net": net.state_dict(), "optimizer": optimizer.state_dict(),
                      "shuffle": json.dumps(shuffle.bit_generator.state), "epoch": epoch,
                      "history": history}, ckpt)
        bar.update(1)
        bar.set_postfix(loss=f"{history[-1]['train_loss']:.4f}", mm=f"{heldout['mean']:.1f}")
        if not progress:
            log(json.dumps(history[-1]))
    bar.close()
    heldout = heldout_error_mm(net, images[n_train:], labels[n_train:])
    train_err = heldout_error_mm(net, train_x[:config.heldout], train_y[:config.heldout])
    spread = np.linalg.norm(labels[n_train:] - mean, axis=1) * 1000
    summary = {
        "out": str(out), "seed": config.seed, "images": config.num_images,
        "train_images": n_train, "heldout_images": config.heldout,
        "image_size": list(images.shape[1:3][::-1]), "downsample": net_config.downsample,
        "heldout_error_mm": heldout, "train_error_mm_first_heldout_count": train_err,
        "predict_mean_error_mm": round(float(spread.mean()), 2),
        "epochs": epoch, "history": history, "config": dataclasses.asdict(config),
        "render_s": round(render_s, 1), "wall_s": round(time.perf_counter() - start, 1),
        "data": str(data_path),
    }
    if config.redraw_clutter_every:
        summary["clutter"] = clutter_summary(net, images, labels, config)
    save_rawpixels(net, out, extra={"pretrain": {k: v for k, v in summary.items()
                                                 if k not in ("out", "data")},
                                    "scenario_seed": int(scenario.random_seed),
                                    **({} if command is None else {"command": str(command)})})
    return summary
