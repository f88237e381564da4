"""`objattn train-policy`: MDGPS for the pour or sweep policy, resumable and seeded.

The task's GPS problem comes from PROBLEMS (pour: tasks/pour/gps.py,
sweep: tasks/sweep/gps.py); the policy file records the task
(extra["task"]) so that evaluate knows what it is judging.

The run's state (network, local controllers, step sizes, data set, random
generators) is written atomically after every iteration next to the output
(`<out>.gps_state.pt`); running the same command again continues from it. A
state made with other options is refused with a message naming the file.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np


def gps_problem_class(task: str, *, object_state: bool = False):
    """The GPS problem class of a task (ValueError naming the supported ones);
    `object_state` (sweep): the local controllers on the task state with the
    orange and the dustpan (tasks/sweep/object_gps.py)."""
    if object_state and task != "sweep":
        raise ValueError(f"object_state: the local controllers see the orange in --task sweep, "
                         f"not {task!r}")
    if task == "sweep" and object_state:
        from drake_objattn.tasks.sweep.object_gps import SweepObjectGpsProblem

        return SweepObjectGpsProblem
    if task == "pour":
        from drake_objattn.tasks.pour.gps import PourGpsProblem

        return PourGpsProblem
    if task == "sweep":
        from drake_objattn.tasks.sweep.gps import SweepGpsProblem

        return SweepGpsProblem
    raise ValueError(f"train-policy supports --task {' or '.join(PROBLEMS)}, the scenario is "
                     f"{task!r}")


#: Tasks with a GPS problem.
PROBLEMS = ("pour", "sweep")


def state_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".gps_state.pt")


def iteration_path(out, iteration: int) -> Path:
    """Where --keep_iterations writes the policy after `iteration`
    iterations: policies/sweep.pt -> policies/sweep.it3.pt."""
    out = Path(out)
    return out.with_name(f"{out.stem}.it{int(iteration)}{out.suffix}")


def train_policy(scenario, *, out, attention=None, conditions: int = 8, seed: int | None = None,
                 config=None, perception=None, progress: bool = True, log=print,
                 workers: int = 1, rawpixels=None, mug_scales=(1.0,), hidden=None,
                 keep_iterations: bool = False, redraw_layout: bool = False,
                 object_state: bool = False, plan_search=None) -> dict:
    """Runs MDGPS to `config.iterations` and writes the policy to `out`.

    `attention=None` trains the no-vision baseline (nu left out);
    `rawpixels` (a pretrain-rawpixels weights file, with attention=None) the
    raw-pixel baseline of Levine et al. 2016: the first frame's 64 feature
    points of the frozen conv layers in place of nu, a 2x40 network; the
    conv layers stay frozen during GPS and travel inside the policy file.
    `workers`:
    each iteration's rollouts run through executor.map_jobs (the policy does
    not depend on it: the noise is drawn in this process, in order).
    `mug_scales`: the conditions' mug heights (PourGpsProblem). `hidden`:
    the network's hidden widths (default: 4x80, the raw-pixel baseline's
    2x40). `keep_iterations`: also write the policy after every iteration
    (iteration_path), a file evaluate takes like the final one, so that
    checkpoints can be ranked on layouts of their own. `redraw_layout`
    (pour): each condition's clutter drawn from its own seed, the odd
    conditions bare (PourGpsProblem). `plan_search` (sweep): the searching
    teacher's tasks/sweep/plan_variants.PlanSearch (SweepGpsProblem), None
    the cleared plan."""
    import torch
    from tqdm import tqdm

    from drake_objattn import executor
    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.gps.mdgps import Mdgps
    from drake_objattn.gps.mdgps_state import MdgpsConfig
    from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet, save_policy
    from drake_objattn.torch_io import save_payload, torch_load

    problem_class = gps_problem_class(scenario.task, object_state=object_state)
    if plan_search is not None:
        from drake_objattn.tasks.sweep.plan_variants import PlanSearch

        plan_search = PlanSearch.of(plan_search)
    config = config or MdgpsConfig()
    seed = int(scenario.random_seed if seed is None else seed)
    torch.set_num_threads(1)  # measured faster than 2 for these small batches
    start = time.perf_counter()
    attention_model = load_attention(attention) if attention is not None else None
    # The sweep's workers can compute the layouts' nu themselves only with
    # the perception they would build from the file (perception_for).
    nu_in_workers = attention_model is not None and perception is None
    if attention_model is not None:
        perception = perception or perception_for(attention_model)
    raw = None
    if rawpixels is not None:
        if attention_model is not None:
            raise ValueError("give an attention file or a raw-pixel model, not both")
        from drake_objattn.perception.loaded_models import RawPixelPerception

        raw = RawPixelPerception.from_file(rawpixels)
    task_only = ({"rawpixels": raw, "mug_scales": mug_scales, "redraw_layout": redraw_layout}
                 if scenario.task == "pour" else
                 {"attention_path": attention if nu_in_workers else None,
                  **({} if plan_search is None else {"plan_search": plan_search})})
    problem = problem_class(scenario, num_conditions=conditions, perception=perception,
                            attention_model=attention_model, progress=progress,
                            workers=workers, **task_only)
    num_vectors = 0 if attention_model is None else attention_model.config.num_vectors
    policy_config = (PolicyConfig(num_vectors=0, hidden=hidden or (40, 40),
                                  feature_dim=raw.feature_dim)
                     if raw is not None else
                     PolicyConfig(num_vectors=num_vectors, hidden=hidden or PolicyConfig.hidden))
    net = PolicyNet(policy_config, generator=torch.Generator().manual_seed(seed))
    gps = Mdgps(problem, net, config, seed=seed)
    saved = state_path(out)
    meta = {"conditions": problem.describe(), "attention": None if attention is None else str(attention),
            "num_vectors": num_vectors, "hidden": list(policy_config.hidden)}
    if object_state:
        meta["object_state"] = True
    if plan_search is not None:
        meta["plan_search"] = plan_search.as_dict()
    if raw is not None:
        meta["rawpixels"] = str(rawpixels)
    if saved.exists():
        state = torch_load(saved, what="GPS state")
        if bool(state.get("meta", {}).get("object_state")) != bool(object_state):
            raise ValueError(f"{saved}: the saved GPS state was made "
                             f"{'with' if not object_state else 'without'} --object_state; "
                             "delete it or give the same options")
        if state.get("meta", {}).get("conditions") != meta["conditions"]:
            raise ValueError(f"{saved}: the saved GPS state is for other conditions; delete it "
                             "or use the same scenario and --conditions")
        if state.get("meta", {}).get("hidden", [80, 80, 80, 80] if raw is None else [40, 40]
                                     ) != meta["hidden"]:
            raise ValueError(f"{saved}: the saved GPS state is for a network of hidden widths "
                             f"{state['meta'].get('hidden')}, not {meta['hidden']}; delete it or "
                             "give the same --hidden")
        gps.load_state_dict(state)
        log(f"resuming {saved} at iteration {gps.iteration}")
    setup_s = time.perf_counter() - start
    bar = tqdm(total=config.iterations, initial=gps.iteration, desc="MDGPS", unit="it",
               disable=not progress)
    while gps.iteration < config.iterations:
        row = gps.run_iteration()
        save_payload({**gps.state_dict(), "meta": meta}, saved)
        if keep_iterations:
            save_policy(net, iteration_path(out, gps.iteration),
                        extra=policy_extra(scenario, meta,
                                           dataclasses.replace(config, iterations=gps.iteration),
                                           gps.iteration, raw,
                                           no_vision=attention_model is None and raw is None,
                                           seed=seed))
        bar.update(1)
        for cond in row["conditions"]:
            if cond.get("policy_diverged"):
                log(f"iteration {row['iteration']}, condition {cond['condition']}: the global "
                    f"policy's rollout diverged in {cond['policy_diverged']} of {config.samples} "
                    "samples; this iteration sampled its local controller instead")
            if cond.get("eta_raised"):
                log(f"iteration {row['iteration']}, condition {cond['condition']}: "
                    + "; ".join(m for m in cond["lqr_messages"] if "raised eta" in m)[-300:])
        bar.set_postfix(cost=f"{row['cost']:.0f}", kl=f"{row.get('kl', 0):.0f}",
                        mult=f"{row.get('step_multiplier', 1):.2f}")
        if not progress:
            log(json.dumps({"iteration": row["iteration"], "cost": round(row["cost"], 2),
                            "kl": round(row.get("kl", 0.0), 2),
                            "step_multiplier": round(row.get("step_multiplier", 1.0), 3)}))
    bar.close()
    wall = time.perf_counter() - start
    errors = policy_mouth_errors(problem, net)
    summary = {
        "out": str(out), "seed": seed, "iterations": gps.iteration,
        "conditions": meta["conditions"], "no_vision": attention_model is None and raw is None,
        "attention": meta["attention"], "rawpixels": meta.get("rawpixels"),
        "policy": dataclasses.asdict(policy_config), "config": dataclasses.asdict(config),
        "wall_s": round(wall, 1), "setup_s": round(setup_s, 1),
        "sample_s": round(sum(r["seconds"]["sample"] for r in gps.history), 1),
        **executor.describe(workers),
        "kto_seconds_max": round(max(c.nominal.solve_seconds for c in problem.conditions), 4),
        "task": scenario.task,
        "history": [{k: v for k, v in row.items() if k != "conditions"} for row in gps.history],
        "policy_mouth_error_mm": errors,
    }
    extra = policy_extra(scenario, meta, config, gps.iteration, raw, no_vision=summary["no_vision"],
                         seed=seed)
    extra["gps"].update({k: summary[k] for k in ("wall_s", "policy_mouth_error_mm")})
    save_policy(net, out, extra=extra)
    return summary


def policy_extra(scenario, meta: dict, config, iterations: int, raw, *, no_vision: bool,
                 seed: int | None = None) -> dict:
    """The policy file's extra: how it was trained (extra["gps"]), its task
    and scenario seed, and a raw-pixel baseline's frozen conv layers."""
    seed = int(scenario.random_seed if seed is None else seed)
    extra = {"gps": {"seed": seed, "iterations": int(iterations), "conditions": meta["conditions"],
                     "no_vision": bool(no_vision), "attention": meta["attention"],
                     "config": dataclasses.asdict(config),
                     **({"object_state": True} if meta.get("object_state") else {})},
             "scenario_seed": int(scenario.random_seed), "task": scenario.task}
    if raw is not None:  # the frozen conv layers travel with the policy
        from drake_objattn.perception.raw_pixels import rawpixel_payload

        extra["gps"]["rawpixels"] = meta["rawpixels"]
        extra["rawpixels"] = rawpixel_payload(raw.net)
    return extra


def policy_mouth_errors(problem, net) -> dict:
    """The noise-free policy on the arm-only plant, per condition: the
    bottle mouth's distance [mm] from its planned pour point at the end of
    the tilt (3.4 s) and at the end (5 s) (the sweep: the brush's front edge
    from its planned path, mid-push and at the end)."""
    rows = []
    for i, cond in enumerate(problem.conditions):
        X, _ = problem.sample_policy(i, net.act_on_observation)
        if not np.all(np.isfinite(X)):  # diverged (policy_rollout)
            rows.append({"condition": i, "at_3.4s": None, "at_5s": None, "diverged": True})
            continue
        err = cond.cost.mouth_error(X) * 1000
        rows.append({"condition": i, "at_3.4s": round(float(err[68]), 1),
                     "at_5s": round(float(err[-1]), 1)})
    final = np.array([np.inf if r["at_5s"] is None else r["at_5s"] for r in rows])
    median = float(np.median(final))
    return {"per_condition": rows, "median_at_5s": round(median, 1) if np.isfinite(median)
            else None}
