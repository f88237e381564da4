"""Where the wall time of `objattn evaluate` goes: a timeline of the parent
and every worker, start-up included.

    python benchmarks/evaluate_timeline.py --json [--mugs brown,pink,white,blue]
        [--positions 8] [--workers 2] [--policy policies/pour.pt]

Runs the command's own code (`drake_objattn.cli.main`, as `objattn evaluate
... --json` does) in this process, with the rollout job wrapped so that each
worker reports, per job, when it started and ended and how its time split:
imports (the first job of a worker), loading the models, building or
reusing the diagram, the simulation (`Simulator.AdvanceTo`) and the rest
(judging the outcome, the row). All times are seconds from this
interpreter's own start (/proc/self/stat), so the parent's start-up
(interpreter, imports, the command's checks and model loads) is on the same
clock as the workers' spawn and imports. Prints the breakdown:

* parent: interpreter start -> the first job sent (`parent_before_jobs_s`),
  the jobs, the last result -> the command's end (`parent_after_jobs_s`);
* each worker: spawned -> first job received, then its jobs' phases, and
  its idle time at the end (last result -> all results in);
* the wall time, rollouts a minute, CPU of the parent and of the processes
  it started (getrusage, once they ended; each worker's own up to its last
  job's end), and the load average.

Linux only (the process start times).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _process_start_epoch() -> float:
    """The epoch time at which this process started (Linux /proc, to 10 ms)."""
    with open("/proc/self/stat") as f:
        start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
    with open("/proc/uptime") as f:
        uptime = float(f.read().split()[0])
    return time.time() - (uptime - start_ticks / os.sysconf("SC_CLK_TCK"))


_T0 = _process_start_epoch()  # this interpreter's start (the parent's clock origin)
_WORKER_FIRST = {"seen": False}
_PHASES: dict = {}  # the running job's phase -> seconds (in a worker)


def _stamp(name, since):
    now = time.time()
    _PHASES[name] = _PHASES.get(name, 0.0) + now - since
    return now


def timed_rollout_job(packed):
    """run_rollout_job on a job, with its timeline: (row, timing)."""
    t0, job = packed
    _PHASES.clear()
    start = time.time()
    cpu = time.process_time()
    timing = {"pid": os.getpid(), "mug": job.mug, "position": job.position,
              "replay": job.replay is not None, "start": start - t0}
    if not _WORKER_FIRST["seen"]:
        _WORKER_FIRST["seen"] = True
        timing["process_start"] = _process_start_epoch() - t0
        now = time.time()
        import torch  # noqa: F401
        from pydrake.systems.analysis import Simulator  # noqa: F401

        import drake_objattn.closed_loop  # noqa: F401
        import drake_objattn.tasks.rollout  # noqa: F401

        _stamp("imports", now)
        _patch_worker()
    from drake_objattn.tasks import rollout

    row = rollout.run_rollout_job(job)
    timing["end"] = time.time() - t0
    timing["cpu_s"] = time.process_time() - cpu
    timing["process_cpu_s"] = time.process_time()  # this worker's, since it started
    timing["phases"] = {**_PHASES, "simulate": row["wall_s"]}
    return row, timing


def _patch_worker() -> None:
    """Times loaded_policy, the diagram builds (a replay's, with its Meshcat,
    apart) and closed_loop_and_context (a build, or a kept diagram's fresh
    Context) in this worker."""
    from drake_objattn.tasks import built_loops, loaded_policy

    def timed(module, name, phase):
        inner = getattr(module, name)

        def wrapper(*args, **kwargs):
            since = time.time()
            try:
                return inner(*args, **kwargs)
            finally:
                _stamp(phase(args, kwargs), since)

        setattr(module, name, wrapper)

    from drake_objattn import closed_loop

    timed(loaded_policy, "loaded_policy", lambda a, k: "load_models")
    timed(closed_loop, "MakeClosedLoopDiagram",
          lambda a, k: "diagram_build" if k.get("meshcat") is None else "replay_diagram_build")
    timed(built_loops, "closed_loop_and_context", lambda a, k: "diagram_and_context")


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="policies/pour.pt", help="policy file to evaluate")
    parser.add_argument("--mugs", default="brown,pink,white,blue", help="mug presets")
    parser.add_argument("--positions", type=int, default=8, help="held-out positions per mug")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--json", action="store_true", help="print JSON only")
    args = parser.parse_args()
    os.chdir(ROOT)
    sys.path.insert(0, str(ROOT))  # this checkout's package, whatever is installed
    import contextlib
    import io
    import resource

    load_before = [round(v, 2) for v in os.getloadavg()]
    t_main = time.time() - _T0
    from drake_objattn import cli, executor

    marks = {"main": t_main, "cli_imported": time.time() - _T0}
    timings: list = []
    inner_map = executor.map_jobs

    def map_jobs(fn, jobs, **kwargs):
        marks["jobs_sent"] = time.time() - _T0
        done = kwargs.pop("on_done", None)

        def on_done(result):
            if done:
                done(result[0])

        packed = inner_map(timed_rollout_job, [(_T0, j) for j in jobs], on_done=on_done,
                           **kwargs)
        marks["jobs_done"] = time.time() - _T0
        timings.extend(t for _, t in packed)
        return [r for r, _ in packed]

    executor.map_jobs = map_jobs
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = cli.main(["evaluate", "--policy", args.policy, "--mugs", args.mugs,
                         "--positions", str(args.positions), "--workers", str(args.workers),
                         "--json", "--quiet"])
    if code != 0:
        sys.exit(f"objattn evaluate failed ({code})")
    result = json.loads(out.getvalue())
    executor.shutdown_workers()
    import multiprocessing

    for process in multiprocessing.active_children():  # a worker terminated, not yet reaped
        process.join()
    marks["end"] = time.time() - _T0
    usage = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    # this process, and every process it started and waited for (the workers,
    # a forkserver they were forked from)
    cpu_parent, cpu_workers = (u.ru_utime + u.ru_stime for u in usage)
    n = len(result["rollouts"])
    print(json.dumps(summarise(marks, timings, n, cpu_parent, cpu_workers, load_before),
                     indent=None if args.json else 1))


def summarise(marks, timings, n, cpu_parent, cpu_workers, load_before) -> dict:
    from drake_objattn.provenance import script_made_by

    workers = {}
    for t in sorted(timings, key=lambda t: t["start"]):
        w = workers.setdefault(t["pid"], {"jobs": 0, "busy_s": 0.0, "phases": {},
                                          "first_job_start": t["start"], "last_job_end": 0.0})
        if "process_start" in t:
            w["spawned"] = t["process_start"]
        w["cpu_s"] = max(w.get("cpu_s", 0.0), t["process_cpu_s"])
        w["jobs"] += 1
        w["diagram_builds"] = w.get("diagram_builds", 0) + ("diagram_build" in t["phases"])
        w["busy_s"] += t["end"] - t["start"]
        w["last_job_end"] = max(w["last_job_end"], t["end"])
        for k, v in t["phases"].items():
            w["phases"][k] = w["phases"].get(k, 0.0) + v
    for w in workers.values():
        build = w["phases"].get("diagram_build", 0.0)
        if "diagram_and_context" in w["phases"]:  # a build's time is inside it
            w["phases"]["fresh_context"] = w["phases"].pop("diagram_and_context") - build
        w["other_s"] = w["busy_s"] - sum(w["phases"].values())
        w["idle_at_end_s"] = marks["jobs_done"] - w["last_job_end"]
        w["waiting_between_jobs_s"] = (w["last_job_end"] - w["first_job_start"]) - w["busy_s"]
        for k in list(w):
            if isinstance(w[k], float):
                w[k] = round(w[k], 2)
        w["phases"] = {k: round(v, 2) for k, v in w["phases"].items()}
    wall = marks["end"]
    return {
        "made_by": script_made_by(__file__, sys.argv[1:]),
        "benchmark": "evaluate_timeline",
        "rollouts": n,
        "wall_s": round(wall, 2),
        "rollouts_per_min": round(60 * n / wall, 1),
        "cpu_s_parent": round(cpu_parent, 2),
        "cpu_s_workers": round(cpu_workers, 2),
        "cpu_s_per_rollout": round((cpu_parent + cpu_workers) / n, 2),
        "parent_before_jobs_s": round(marks["jobs_sent"], 2),
        "parent_imports_s": round(marks["cli_imported"] - marks["main"], 2),
        "interpreter_start_s": round(marks["main"], 2),
        "jobs_s": round(marks["jobs_done"] - marks["jobs_sent"], 2),
        "parent_after_jobs_s": round(marks["end"] - marks["jobs_done"], 2),
        "workers": list(workers.values()),
        "loadavg_before": load_before,
        "loadavg_after": [round(v, 2) for v in os.getloadavg()],
        "timeline": [_rounded(t) for t in sorted(timings, key=lambda t: t["start"])],
    }


def _rounded(value):
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return round(value, 2) if isinstance(value, float) else value


if __name__ == "__main__":
    main()
