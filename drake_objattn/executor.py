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
exit, or by `shutdown_workers`).

A worker process that dies (killed, crashed in native code) loses only the
job it was running: that job is run again once (``retries=1``); if it dies
again its slot in the returned list is a `JobFailure` (the caller reports
it) and the other jobs go on. An exception raised by `fn` is not a death: it
is raised here as before (in-process a dying job ends this process too).
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections import deque
from collections.abc import Callable, Iterable

EXECUTORS = ("inprocess", "spawn", "ray")
RAY_MISSING = ("--executor ray needs Ray, an optional extra: pip install .[distributed] "
               "(or pip install ray)")

_ENGINE = {"executor": "auto", "address": None, "resources": None}


@dataclasses.dataclass(frozen=True)
class JobFailure:
    """The result slot of a job whose worker died on every attempt."""

    index: int
    attempts: int
    reason: str
    job: str  # repr of the job, shortened

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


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


def map_jobs(fn: Callable, jobs: Iterable, *, workers: int = 1, on_done: Callable | None = None,
             executor: str | None = None, address: str | None = None, retries: int = 1,
             isolated: bool = False) -> list:
    """`[fn(job) for job in jobs]`, with `on_done(result)` after each finishes
    (in the order they finish). `executor`/`address` override `configure`.
    `isolated` (spawn only): the jobs run in processes started for this call
    and ended after it, not in the kept workers, for jobs that load a library
    no later job should share a process with (CoACD: a kept worker that had
    run it failed in Drake's RegisterVisualGeometry with std::bad_cast)."""
    jobs = list(jobs)
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers={workers!r} must be a positive integer")
    engine = executor or _ENGINE["executor"]
    address = address if executor else _ENGINE["address"]
    if engine == "auto":
        engine = "inprocess" if workers == 1 or len(jobs) <= 1 else "spawn"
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
        return _spawn_map(fn, jobs, int(workers), on_done, retries, isolated=isolated)
    return _ray_map(fn, jobs, int(workers), on_done, retries, address)


def _short(job, limit: int = 200) -> str:
    text = repr(job)
    return text if len(text) <= limit else text[:limit] + "..."


# ---------------------------------------------------------------------------
# spawned processes: a small pool that knows which job each worker runs
# ---------------------------------------------------------------------------

def _worker_loop(conn) -> None:
    """A spawned worker: (index, fn, job) in, ('ok' | 'error', index, value) out."""
    import signal
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # only the parent handles Ctrl-C
    while True:
        try:
            message = conn.recv()
        except EOFError:
            return
        if message is None:
            return
        index, fn, job = message
        try:
            conn.send(("ok", index, fn(job)))
        except BaseException as e:  # noqa: BLE001 - sent to the parent, raised there
            try:
                conn.send(("error", index, e))
            except Exception:  # the exception itself does not pickle
                conn.send(("error", index, RuntimeError(
                    f"{type(e).__name__}: {e}\n{traceback.format_exc()}")))


#: The spawned workers of this process, kept between map_jobs calls (so a
#: loop of calls, e.g. MDGPS's iterations, pays the imports and the model
#: loads once per worker): connection -> [process, index of its job or None].
_POOL: dict = {}
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def shutdown_workers(pool: dict | None = None) -> None:
    """Ends the spawned workers kept by map_jobs (also done at exit), or
    those of `pool`."""
    pool = _POOL if pool is None else pool
    for conn in list(pool):
        try:
            conn.send(None)
        except OSError:
            pass
        conn.close()
    for process, _ in list(pool.values()):
        process.join(timeout=2)
        if process.is_alive():
            process.terminate()
    pool.clear()


def _kill_workers(pool: dict) -> None:
    for conn, (process, _) in list(pool.items()):
        if process.is_alive():
            process.terminate()
        conn.close()
    for process, _ in list(pool.values()):
        process.join(timeout=5)
    pool.clear()


def _spawn_map(fn, jobs, workers, on_done, retries, *, isolated: bool = False):
    import atexit
    import multiprocessing
    from multiprocessing.connection import wait

    ctx = multiprocessing.get_context("spawn")
    n = len(jobs)
    todo = deque(range(n))
    attempts = [0] * n
    results: list = [None] * n
    finished = 0
    if isolated:
        pool: dict = {}
    else:
        if not _POOL:
            atexit.register(shutdown_workers)
        for conn, (process, _) in list(_POOL.items()):  # drop dead or surplus kept workers
            if not process.is_alive() or len(_POOL) > workers:
                del _POOL[conn]
                conn.close()
                if process.is_alive():
                    process.terminate()
        pool = _POOL

    def start_worker():
        parent, child = ctx.Pipe()
        # Not daemonic: a job may start processes of its own (the convex
        # decomposition runs CoACD in an isolated child, world/
        # convex_decomposition.run_in_child), which a daemonic process may
        # not. The workers still end with this process: shutdown_workers at
        # exit, _kill_workers on an error or Ctrl-C.
        process = ctx.Process(target=_worker_loop, args=(child,), daemon=False)
        # One thread per worker for OpenMP/BLAS (as Ray gives its workers):
        # `workers` processes with a thread pool each would oversubscribe the
        # cores (the user's own settings are kept).
        saved = {k: os.environ.get(k) for k in _THREAD_VARS}
        for k in _THREAD_VARS:
            os.environ.setdefault(k, "1")
        try:
            process.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
        child.close()
        pool[parent] = [process, None]
        return parent

    def feed(conn):
        if todo:
            index = todo.popleft()
            attempts[index] += 1
            pool[conn][1] = index
            conn.send((index, fn, jobs[index]))
        else:
            pool[conn][1] = None

    try:
        while len(pool) < min(workers, n):
            start_worker()
        for conn in list(pool)[:min(workers, n)]:
            feed(conn)
        while finished < n:
            busy = [c for c in pool if pool[c][1] is not None]
            sentinels = {pool[c][0].sentinel: c for c in busy}
            ready = wait([*busy, *sentinels])
            for item in ready:
                conn = item if item in pool else sentinels.get(item)
                if conn is None or conn not in pool or pool[conn][1] is None:
                    continue
                process, index = pool[conn]
                message = None
                if conn.poll():
                    try:
                        message = conn.recv()
                    except (EOFError, OSError):
                        message = None
                if message is not None:
                    kind, index, value = message
                    if kind == "error":
                        raise value
                    results[index] = value
                    finished += 1
                    if on_done:
                        on_done(value)
                    feed(conn)
                    continue
                if process.is_alive():
                    continue
                # The worker died while running `index`.
                del pool[conn]
                conn.close()
                reason = f"worker process died (exit code {process.exitcode})"
                if attempts[index] <= retries:
                    print(f"objattn: job {index}: {reason}; running it again", file=sys.stderr)
                    todo.appendleft(index)
                else:
                    print(f"objattn: job {index}: {reason} again; reported as failed",
                          file=sys.stderr)
                    results[index] = JobFailure(index, attempts[index], reason,
                                                _short(jobs[index]))
                    finished += 1
                    if on_done:
                        on_done(results[index])
                if todo:
                    feed(start_worker())
    except BaseException:
        # Ctrl-C or a job's exception: the workers ignore SIGINT; end them now.
        _kill_workers(pool)
        raise
    if isolated:
        shutdown_workers(pool)
    return results


# ---------------------------------------------------------------------------
# Ray
# ---------------------------------------------------------------------------

def ray_module():
    """`import ray`, or a one-line UserError saying how to install it."""
    try:
        import ray
    except ImportError:
        from drake_objattn.errors import UserError

        raise UserError(RAY_MISSING) from None
    return ray


def _call(fn, job):
    return fn(job)


_RAY = {"started_here": False}


def _ray_init(ray, address, workers):
    if ray.is_initialized():
        return
    import logging

    if address:  # other nodes: the package travels with the jobs
        ray.init(address=address, logging_level=logging.WARNING, log_to_driver=True,
                 runtime_env=shipped_runtime_env())
        return
    # A local instance for this run: its workers import what this process
    # imports (the same checkout), like spawned processes do.
    path = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
    ray.init(num_cpus=workers, include_dashboard=False, logging_level=logging.WARNING,
             object_store_memory=200 * 1024 * 1024,
             runtime_env={"env_vars": {"PYTHONPATH": path}})
    _RAY["started_here"] = True
    import atexit

    atexit.register(ray.shutdown)


#: Left out of a shipped checkout (Ray also leaves out what .gitignore names).
_NOT_SHIPPED = [".git", ".venv", "results", "demos", "build", "notebooks", "*.egg-info",
                "__pycache__", "*.gps_state.pt", "*.checkpoint"]


def shipped_runtime_env() -> dict:
    """The runtime_env that brings this package to a cluster's workers: a
    source checkout goes as the workers' working_dir (the package with the
    shipped models, scenarios and policies beside it, so paths relative to
    the project root work on every node), an installed package as a py_module
    (its shipped files are inside it). The workers need the dependencies
    installed (pip install drake_objattn's requirements on every node)."""
    from pathlib import Path

    package = Path(__file__).resolve().parent
    root = package.parent
    if (root / "pyproject.toml").is_file() and (root / "models").is_dir():
        return {"working_dir": str(root), "excludes": list(_NOT_SHIPPED)}
    return {"py_modules": [str(package)]}


def shutdown_ray() -> None:
    """Ends the local Ray this process started (tests; otherwise at exit)."""
    if _RAY["started_here"]:
        ray_module().shutdown()
        _RAY["started_here"] = False


def _ray_map(fn, jobs, workers, on_done, retries, address):
    ray = ray_module()
    _ray_init(ray, address, workers)
    resources = _ENGINE["resources"]
    remote = ray.remote(num_cpus=1, max_retries=0,
                        **({"resources": dict(resources)} if resources else {}))(_call)
    fn_ref = ray.put(fn)
    n = len(jobs)
    attempts = [1] * n
    results: list = [None] * n
    pending = {remote.remote(fn_ref, jobs[i]): i for i in range(n)}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            index = pending.pop(ref)
            try:
                value = ray.get(ref)
            except ray.exceptions.RayTaskError as e:  # fn raised: as in-process
                cause = getattr(e, "cause", None)
                raise (cause if isinstance(cause, BaseException) else e) from None
            except ray.exceptions.RayError as e:  # the worker died (crash, kill, OOM, node)
                reason = f"Ray worker died ({type(e).__name__})"
                if attempts[index] <= retries:
                    print(f"objattn: job {index}: {reason}; running it again", file=sys.stderr)
                    attempts[index] += 1
                    pending[remote.remote(fn_ref, jobs[index])] = index
                    continue
                print(f"objattn: job {index}: {reason} again; reported as failed",
                      file=sys.stderr)
                value = JobFailure(index, attempts[index], reason, _short(jobs[index]))
            results[index] = value
            if on_done:
                on_done(value)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    return results
