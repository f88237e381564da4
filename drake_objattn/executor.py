"""One interface for running independent jobs (rollouts) here, in spawned
processes, or on a Ray cluster.

`map_jobs(fn, jobs, workers=N)` returns `[fn(job) for job in jobs]` in order.
The engine is chosen once per run (the CLI's ``--executor`` and
``--ray_address``, through `configure`), not by the callers:

* ``inprocess``: one after the other in this process;
* ``spawn``: in `workers` spawned processes of this machine (each imports the
  package afresh, so `fn` must be a module-level function and the jobs
  picklable);
* ``ray``: as Ray tasks (one CPU each) on a local Ray started on demand with
  ``num_cpus=workers``, or on the cluster at ``address``
  (``pip install .[distributed]``).

The default (``auto``) is what the package always did: in-process for one
worker, spawned processes for more. A job's result depends on the job alone
(its seeds travel with it), so every engine gives the same rows. Worker
processes live for the whole call (spawn) or the whole run (Ray), so a
per-process cache (e.g. tasks.loaded_policy.loaded_policy) loads a model once
per worker, not once per job.

Spawned workers are kept for the next call of the same process (ended at
exit, or by `shutdown_workers`). `prestart` starts them ahead of the jobs
(their imports once, in a forkserver, and a warm-up each), and `groups`
keeps a worker on the jobs that share what it keeps (executor_spawn.py).

A worker process that dies (killed, crashed in native code) loses only the
job it was running: that job is run again once (``retries=1``); if it dies
again its slot in the returned list is a `JobFailure` (the caller reports
it) and the other jobs go on. An exception raised by `fn` is not a death: it
is raised here as before (in-process a dying job ends this process too).

The spawned-process pool is executor_spawn.py, the Ray engine executor_ray.py;
callers use this module only.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable

from drake_objattn.executor_ray import (
    RAY_MISSING,
    ray_map,
    ray_module,
    shipped_runtime_env,
    shutdown_ray,
)
from drake_objattn.executor_spawn import prestart as spawn_prestart
from drake_objattn.executor_spawn import shutdown_workers, spawn_map
from drake_objattn.job_failure import JobFailure

__all__ = [
    "EXECUTORS", "RAY_MISSING", "JobFailure", "configure", "current", "describe", "failures",
    "file_key", "map_jobs", "prestart", "ray_module", "shipped_runtime_env", "shutdown_ray",
    "shutdown_workers",
]

EXECUTORS = ("inprocess", "spawn", "ray")

_ENGINE = {"executor": "auto", "address": None, "resources": None}


def configure(executor: str | None = "auto", address: str | None = None,
              resources: dict | None = None) -> None:
    """Sets the engine of every later `map_jobs` call of this process.
    `resources` (Ray): custom resources each job asks for, e.g. {"objattn": 1}
    to run the jobs only on the nodes started with that resource."""
    executor = executor or "auto"
    if executor not in ("auto", *EXECUTORS):
        raise ValueError(f"--executor {executor!r} must be one of {', '.join(EXECUTORS)}")
    if address and executor != "ray":
        raise ValueError(f"--ray_address {address!r} needs --executor ray")
    if executor == "ray":
        ray_module()  # a missing extra fails now, before any work
    if resources and executor != "ray":
        raise ValueError(f"Ray resources {resources!r} need --executor ray")
    _ENGINE.update(executor=executor, address=address or None, resources=resources or None)


def current() -> dict:
    """{'executor', 'address'} in force (for the results' JSON)."""
    return dict(_ENGINE)


def describe(workers: int) -> dict:
    """What the results' JSON records about how the jobs ran."""
    engine = _ENGINE["executor"]
    if engine == "auto":
        engine = "inprocess" if workers == 1 else "spawn"
    out = {"executor": engine, "workers": int(workers)}
    if _ENGINE["address"]:
        out["ray_address"] = _ENGINE["address"]
    return out


def file_key(path) -> tuple | None:
    """(path, size, mtime) of a model file: the key of a per-process model
    cache, so that a kept worker reloads a file rewritten at the same path."""
    if path is None:
        return None
    try:
        stat = os.stat(path)
    except OSError:
        return (str(path), None, None)
    return (str(path), stat.st_size, stat.st_mtime_ns)


def failures(results) -> list[dict]:
    """The JobFailure slots of a map_jobs result, as dicts."""
    return [r.as_dict() for r in results if isinstance(r, JobFailure)]


def _engine(executor: str | None, workers: int, n_jobs: int | None) -> str:
    engine = executor or _ENGINE["executor"]
    if engine == "auto":
        engine = "inprocess" if workers == 1 or (n_jobs is not None and n_jobs <= 1) else "spawn"
    return engine


def prestart(workers: int, warm: Callable | None = None, preload: tuple = ()) -> None:
    """Starts the `workers` processes of the spawn engine now (nothing for the
    other engines, or one worker), each running `warm()` once (a module-level
    function: the models its jobs will need), so that they start up while
    this process makes its jobs; a later `map_jobs(..., workers=workers)`
    runs on them. `preload`: modules the workers import, imported once for
    all of them (executor_spawn.prestart)."""
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers={workers!r} must be a positive integer")
    if _engine(None, workers, None) == "spawn":
        spawn_prestart(int(workers), warm, tuple(preload))


def map_jobs(fn: Callable, jobs: Iterable, *, workers: int = 1, on_done: Callable | None = None,
             executor: str | None = None, address: str | None = None, retries: int = 1,
             isolated: bool = False, groups: Iterable | None = None) -> list:
    """`[fn(job) for job in jobs]`, with `on_done(result)` after each finishes
    (in the order they finish). `executor`/`address` override `configure`.
    `isolated` (spawn only): the jobs run in processes started for this call
    and ended after it, not in the kept workers, for jobs that load a library
    no later job should share a process with (CoACD: a kept worker that had
    run it failed in Drake's RegisterVisualGeometry with std::bad_cast).
    `groups` (spawn only; one key per job): jobs of a group share what a
    worker keeps (a built diagram), so a worker runs one group's jobs in turn
    before it moves on (executor_spawn.GroupedQueue); the results are the
    same, in the jobs' order."""
    jobs = list(jobs)
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers={workers!r} must be a positive integer")
    address = address if executor else _ENGINE["address"]
    engine = _engine(executor, workers, len(jobs))
    if engine not in EXECUTORS:
        raise ValueError(f"executor {engine!r} must be one of {', '.join(EXECUTORS)}")
    if engine == "inprocess" or not jobs:
        results = []
        for job in jobs:
            results.append(fn(job))
            if on_done:
                on_done(results[-1])
        return results
    if engine == "spawn":
        return spawn_map(fn, jobs, int(workers), on_done, retries, isolated=isolated,
                         groups=None if groups is None else list(groups))
    return ray_map(fn, jobs, int(workers), on_done, retries, address, _ENGINE["resources"])
