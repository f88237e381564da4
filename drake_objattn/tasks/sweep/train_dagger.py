"""`train-policy --task sweep --method dagger`: the DAgger loop of
tasks/sweep/dagger.py run to its iterations, resumable, and the policy file
it writes (the same format as MDGPS's: evaluate takes either)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

STATE_FORMAT = "drake_objattn.dagger_state/1"


@dataclasses.dataclass(frozen=True)
class DaggerConfig:
    """One DAgger run (tasks/sweep/dagger.DAGGER_RECIPE gives the defaults)."""

    conditions: int = 32  # layouts rolled out per iteration
    iterations: int = 4
    beta_decay: float = 0.5  # the teacher's share in iteration i: beta_decay ** i
    noise: float = 0.0  # DART's torque noise, a share of the effort limits (dagger.DaggerJob)
    first_train_steps: int = 20000  # minibatch steps of the first fit
    train_steps: int = 5000  # of every later fit (warm-started)
    hidden: tuple = (160, 160, 160, 160)
    batch_size: int = 256
    learning_rate: float = 1e-3
    weight_decay: float = 1e-5

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        if not 0.0 <= self.beta_decay <= 1.0:
            raise ValueError(f"beta_decay={self.beta_decay!r} must be in [0, 1]")
        if not 0.0 <= self.noise <= 1.0:
            raise ValueError(f"noise={self.noise!r} must be in [0, 1]")
        if min(self.conditions, self.iterations, self.first_train_steps, self.train_steps,
               self.batch_size) < 1:
            raise ValueError(f"bad DaggerConfig {self!r}")


def dagger_state_path(out) -> Path:
    """Where the run keeps its aggregated data set and network between iterations."""
    out = Path(out)
    return out.with_name(out.name + ".dagger_state.pt")


def train_dagger(scenario, *, out, attention=None, config: DaggerConfig | None = None,
                 seed: int | None = None, workers: int = 1, progress: bool = True, log=print,
                 keep_iterations: bool = False) -> dict:
    """Runs DAgger to `config.iterations` and writes the policy to `out`;
    resumes from dagger_state_path(out) when it exists (the same attention,
    network and config). `attention=None`: the no-vision policy."""
    import torch
    from tqdm import tqdm

    from drake_objattn import executor
    from drake_objattn.attention.model import load_attention
    from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet, save_policy
    from drake_objattn.tasks.pour.sampling import network_weights
    from drake_objattn.tasks.sweep.conditions import flat_pose, sweep_scenario
    from drake_objattn.tasks.sweep.dagger import (
        DaggerJob,
        dagger_rollout_job,
        iteration_layouts,
        refit,
        set_normalization,
    )
    from drake_objattn.tasks.train_policy import iteration_path
    from drake_objattn.torch_io import save_payload, torch_load

    if scenario.task != "sweep":
        raise ValueError(f"DAgger is built for the sweep, not task {scenario.task!r}")
    config = config or DaggerConfig()
    seed = int(scenario.random_seed if seed is None else seed)
    torch.set_num_threads(1)
    start = time.perf_counter()
    num_vectors = 0 if attention is None else load_attention(attention).config.num_vectors
    net = PolicyNet(PolicyConfig(num_vectors=num_vectors, hidden=config.hidden),
                    generator=torch.Generator().manual_seed(seed))
    generator = torch.Generator().manual_seed(seed + 1)
    meta = {"attention": None if attention is None else str(attention), "seed": seed,
            "scenario_seed": int(scenario.random_seed),
            "config": {k: list(v) if isinstance(v, tuple) else v
                       for k, v in dataclasses.asdict(config).items() if k != "iterations"}}
    obs, labels, history, layouts = [], [], [], []
    saved = dagger_state_path(out)
    if saved.exists():
        state = torch_load(saved, what="DAgger state")
        if state.get("format") != STATE_FORMAT or state.get("meta") != meta:
            raise ValueError(f"{saved}: the saved DAgger state is for another run (attention, "
                             "seed or config); delete it or give the same options")
        net.load_state_dict(state["net"])
        generator.set_state(state["generator"])
        obs = [o.numpy() for o in state["obs"]]
        labels = [u.numpy() for u in state["labels"]]
        history, layouts = list(state["history"]), list(state["layouts"])
        log(f"resuming {saved} at iteration {len(history)}")
    bar = tqdm(total=config.iterations, initial=len(history), desc="DAgger", unit="it",
               disable=not progress)
    while len(history) < config.iterations:
        it = len(history)
        beta = float(config.beta_decay ** it)
        poses = iteration_layouts(scenario, config.conditions, it)
        weights = network_weights(net)
        jobs = [DaggerJob(sweep_scenario(scenario, p), weights,
                          None if attention is None else str(attention), beta,
                          noise=config.noise, noise_seed=(seed, it, j))
                for j, p in enumerate(poses)]
        t0 = time.perf_counter()
        rollouts = tqdm(total=len(jobs), desc=f"rollouts (beta {beta:.3g})", unit="rollout",
                        disable=not progress, leave=False)
        results = executor.map_jobs(dagger_rollout_job, jobs, workers=workers,
                                    on_done=lambda _, bar=rollouts: bar.update(1))
        rollouts.close()
        failed = executor.failures(results)
        if failed:
            raise RuntimeError(f"DAgger rollouts failed in the workers: {failed}")
        rolled = [(p, r) for p, r in zip(poses, results) if "obs" in r]
        rollout_s = time.perf_counter() - t0
        obs.append(np.concatenate([r["obs"] for _, r in rolled]))
        labels.append(np.concatenate([r["labels"] for _, r in rolled]))
        layouts.extend([round(v, 4) for v in flat_pose(p, scenario)] for p, _ in rolled)
        if it == 0:
            set_normalization(net, obs[0], labels[0])
        t0 = time.perf_counter()
        loss = refit(net, np.concatenate(obs), np.concatenate(labels),
                     steps=config.first_train_steps if it == 0 else config.train_steps,
                     batch_size=config.batch_size, lr=config.learning_rate,
                     weight_decay=config.weight_decay, generator=generator)
        history.append({"iteration": it, "beta": round(beta, 6), "rollouts": len(rolled),
                        "unreachable": len(results) - len(rolled),
                        "swept": int(sum(r["success"] for _, r in rolled)),
                        "labelled_states": int(sum(len(o) for o in obs)),
                        "loss": round(loss, 4), "rollout_s": round(rollout_s, 1),
                        "fit_s": round(time.perf_counter() - t0, 1)})
        save_payload({"format": STATE_FORMAT, "meta": meta, "net": net.state_dict(),
                      "generator": generator.get_state(),
                      "obs": [torch.from_numpy(o) for o in obs],
                      "labels": [torch.from_numpy(u) for u in labels],
                      "history": history, "layouts": layouts}, saved)
        if keep_iterations:
            save_policy(net, iteration_path(out, it + 1),
                        extra=dagger_extra(scenario, meta, history, layouts, num_vectors))
        bar.update(1)
        bar.set_postfix(swept=f"{history[-1]['swept']}/{len(rolled)}", loss=f"{loss:.2f}")
        if not progress:
            log(str(history[-1]))
    bar.close()
    wall = time.perf_counter() - start
    extra = dagger_extra(scenario, meta, history, layouts, num_vectors)
    extra["gps"]["wall_s"] = round(wall, 1)
    save_policy(net, out, extra=extra)
    return {"out": str(out), "method": "dagger", "seed": seed, "task": "sweep",
            "iterations": len(history), "no_vision": num_vectors == 0,
            "attention": meta["attention"], "policy": dataclasses.asdict(net.config),
            "config": meta["config"], "history": history, "wall_s": round(wall, 1),
            **executor.describe(workers)}


def dagger_extra(scenario, meta: dict, history: list, layouts: list, num_vectors: int) -> dict:
    """The policy file's extra (the fields evaluate reads, as MDGPS's file
    has them: extra["gps"]["attention"], its training layouts, the task)."""
    return {"gps": {"method": "dagger", "seed": meta["seed"], "iterations": len(history),
                    "conditions": [{"condition": i, "layout": row}
                                   for i, row in enumerate(layouts)],
                    "no_vision": num_vectors == 0, "attention": meta["attention"],
                    "config": dict(meta["config"]), "history": list(history)},
            "scenario_seed": meta["scenario_seed"], "task": scenario.task}
