"""The ``ray`` engine of executor.map_jobs: the jobs as Ray tasks (one CPU
each) on a local Ray started on demand with ``num_cpus=workers``, or on the
cluster at ``address``, with the package shipped to the cluster's workers as
a runtime_env (``pip install .[distributed]``). A task whose worker died is
run again up to `retries` times, then reported as a JobFailure.
"""

from __future__ import annotations

import os
import sys

from drake_objattn.job_failure import JobFailure, short_repr

RAY_MISSING = ("--executor ray needs Ray, an optional extra: pip install .[distributed] "
               "(or pip install ray)")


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


def ray_map(fn, jobs, workers, on_done, retries, address, resources=None):
    """map_jobs on Ray; `resources`: the custom resources each task asks for."""
    ray = ray_module()
    _ray_init(ray, address, workers)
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
                value = JobFailure(index, attempts[index], reason, short_repr(jobs[index]))
            results[index] = value
            if on_done:
                on_done(value)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    return results
