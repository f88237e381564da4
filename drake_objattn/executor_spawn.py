"""The ``spawn`` engine of executor.map_jobs: a small pool of spawned worker
processes on this machine that knows which job each worker runs, so a worker
that dies loses only its job (run again up to `retries` times, then a
JobFailure). The workers are kept for the next call of the same process
(ended at exit, or by `shutdown_workers`), unless the call is `isolated`.
"""

from __future__ import annotations

import os
import sys
from collections import deque

from drake_objattn.job_failure import JobFailure, short_repr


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


def spawn_map(fn, jobs, workers, on_done, retries, *, isolated: bool = False):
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
                                                short_repr(jobs[index]))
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
