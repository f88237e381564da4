"""One interface for running independent jobs (rollouts) locally or elsewhere.

`map_jobs(fn, jobs, workers=N)` returns `[fn(job) for job in jobs]` in order.
`workers=1` runs them in this process; more runs them in that many spawned
processes (each imports the package afresh, so `fn` must be a module-level
function and the jobs picklable). A distributed engine plugs in by providing
the same call, e.g. with Ray: ``ray.get([ray.remote(fn).remote(j) for j in
jobs])``; nothing else in the package knows how jobs are run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable


def map_jobs(fn: Callable, jobs: Iterable, *, workers: int = 1, on_done: Callable | None = None
             ) -> list:
    """`[fn(job) for job in jobs]`, with `on_done(result)` after each finishes."""
    jobs = list(jobs)
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers={workers!r} must be a positive integer")
    if workers == 1 or len(jobs) <= 1:
        results = []
        for job in jobs:
            results.append(fn(job))
            if on_done:
                on_done(results[-1])
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=int(workers), initializer=_ignore_ctrl_c,
                               mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = [pool.submit(fn, job) for job in jobs]
        results = []
        for future in futures:
            results.append(future.result())
            if on_done:
                on_done(results[-1])
    except KeyboardInterrupt:
        # Ctrl-C: the workers ignore it (no traceback from each); end them now.
        for process in list(getattr(pool, "_processes", {}).values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return results


def _ignore_ctrl_c() -> None:
    """Worker initialiser: Ctrl-C reaches the whole process group; only the
    parent handles it (and ends the workers)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
