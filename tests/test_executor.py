"""executor.map_jobs: in order, the same results in-process, in spawned
workers and on a local 2-worker Ray; a worker that dies loses only its job."""

import os
import signal
from pathlib import Path

import pytest

from conftest import ray_or_skip
from drake_objattn import executor, executor_spawn
from drake_objattn.executor import JobFailure, map_jobs

#: With tests/test_ray_cluster.py in one pytest-xdist worker (the Ray tests).
pytestmark = pytest.mark.xdist_group("ray")


def square_and_pid(x):
    return x * x, os.getpid()


def seeded_row(job):
    """A job whose result depends on its own seed only (as a rollout's does)."""
    import numpy as np

    seed, n = job
    rng = np.random.default_rng(seed)
    return {"seed": seed, "values": rng.standard_normal(n).round(12).tolist()}


def die_on_marker(job):
    """Kills its own process: once per marker file ('once'), or every time."""
    x, marker_dir, mode = job
    marker = Path(marker_dir) / f"job{x}"
    if mode == "always" or (mode == "once" and not marker.exists()):
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return x * 10


_LOADED: dict = {}  # what a worker process has "loaded" (a model, in real jobs)


def uses_a_cached_model(job):
    """Loads its 'model' once per process (as tasks.loaded_policy.loaded_policy does)
    and says how many loads its process has made."""
    if "model" not in _LOADED:
        _LOADED["model"] = object()
        _LOADED["loads"] = _LOADED.get("loads", 0) + 1
    return os.getpid(), _LOADED["loads"]


@pytest.fixture(scope="module")
def local_ray():
    ray_or_skip()
    yield
    executor.shutdown_ray()


def test_map_jobs_in_process_and_in_workers_agree():
    done = []
    local = map_jobs(square_and_pid, range(5), workers=1, on_done=done.append)
    spawned = map_jobs(square_and_pid, range(5), workers=2)
    assert [v for v, _ in local] == [v for v, _ in spawned] == [0, 1, 4, 9, 16]
    assert {pid for _, pid in local} == {os.getpid()}
    assert os.getpid() not in {pid for _, pid in spawned}
    assert len(done) == 5


def test_same_rows_in_process_spawned_and_on_ray(local_ray):
    jobs = [(seed, 4) for seed in (3, 1, 4, 1, 5, 9, 2, 6)]
    rows = {name: map_jobs(seeded_row, jobs, workers=2, executor=name)
            for name in ("inprocess", "spawn", "ray")}
    assert rows["inprocess"] == rows["spawn"] == rows["ray"]
    assert [r["seed"] for r in rows["ray"]] == [j[0] for j in jobs]
    # Ray's tasks ran in its own worker processes, at most 2 of them.
    pids = {pid for _, pid in map_jobs(square_and_pid, range(6), workers=2, executor="ray")}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


@pytest.mark.parametrize("engine", ["spawn", "ray"])
def test_models_are_loaded_once_per_worker_not_once_per_job(engine, request):
    if engine == "ray":
        request.getfixturevalue("local_ray")
    rows = map_jobs(uses_a_cached_model, range(12), workers=2, executor=engine)
    assert all(loads == 1 for _, loads in rows)  # every job found it loaded in its process
    assert len({pid for pid, _ in rows}) <= 2


@pytest.mark.parametrize("engine", ["spawn", "ray"])
def test_a_dying_worker_loses_only_its_job(engine, tmp_path, request, capfd):
    if engine == "ray":
        request.getfixturevalue("local_ray")
    jobs = [(0, str(tmp_path), "never"), (1, str(tmp_path), "once"),
            (2, str(tmp_path), "never"), (3, str(tmp_path), "always"),
            (4, str(tmp_path), "never")]
    done = []
    results = map_jobs(die_on_marker, jobs, workers=2, executor=engine, on_done=done.append)
    assert results[:3] == [0, 10, 20] and results[4] == 40  # job 1 died once, ran again
    assert isinstance(results[3], JobFailure)  # job 3 died twice: reported, not raised
    assert results[3].index == 3 and results[3].attempts == 2
    assert executor.failures(results) == [results[3].as_dict()]
    assert len(done) == 5
    err = capfd.readouterr().err
    assert "job 1" in err and "running it again" in err and "reported as failed" in err


def slow_to_shut_down(marker):
    """Leaves its worker an interpreter shutdown that takes 5 s and writes `marker`
    (as unloading torch and pydrake takes seconds)."""
    import atexit
    import time

    def slow():
        time.sleep(5)
        Path(marker).touch()

    atexit.register(slow)
    return os.getpid()


def test_workers_end_at_once_when_their_jobs_are_done(tmp_path):
    marker = tmp_path / "interpreter_shut_down"
    executor.shutdown_workers()
    pids = {pid for pid in map_jobs(slow_to_shut_down, [str(marker)] * 2, workers=2,
                                    executor="spawn")}
    processes = [process for process, _ in executor_spawn._POOL.values()]
    assert {p.pid for p in processes} == pids
    executor.shutdown_workers()
    for process in processes:
        process.join(timeout=10)
    # Ended by themselves (not terminated after the 2 s wait), without the slow shutdown.
    assert [p.exitcode for p in processes] == [0, 0]
    assert not marker.exists()


_WARMED: dict = {}


def warm_this_worker():
    """A warm-up (executor.prestart): leaves a mark the jobs can see, and
    the process it ran in first (a forked worker inherits the server's)."""
    _WARMED["pid"] = os.getpid()
    _WARMED.setdefault("first_pid", os.getpid())


def warm_mark(_):
    return os.getpid(), _WARMED.get("pid")


def sleep_long():
    import time

    time.sleep(60)


def test_prestarted_workers_run_their_warm_up_before_the_jobs():
    executor.shutdown_workers()
    executor.prestart(2, warm_this_worker)
    started = {process.pid for process, _ in executor_spawn._POOL.values()}
    assert len(started) == 2
    rows = map_jobs(warm_mark, range(6), workers=2, executor="spawn")
    assert {pid for pid, _ in rows} <= started  # the jobs ran on the prestarted workers
    assert all(pid == warmed for pid, warmed in rows)  # each after its worker's warm-up
    executor.shutdown_workers()
    executor.prestart(1, warm_this_worker)  # one worker: in-process, nothing started
    assert not executor_spawn._POOL


def warm_mark_parent_and_threads(_):
    import sys

    return (os.getpid(), _WARMED.get("pid"), os.getppid(), os.environ.get("OMP_NUM_THREADS"),
            "email.mime.text" in sys.modules)


@pytest.fixture
def fresh_forkserver(monkeypatch):
    """A forkserver of this test's own: multiprocessing keeps one per
    process, and another test of the same pytest worker (the bad-input
    runner's) may have started it already; the module's server and its
    bound functions are swapped for a new one, and put back after."""
    import signal
    from multiprocessing import forkserver

    executor.shutdown_workers()
    server = forkserver.ForkServer()
    monkeypatch.setattr(forkserver, "_forkserver", server)
    for name in ("ensure_running", "get_inherited_fds", "connect_to_new_process",
                 "set_forkserver_preload"):
        monkeypatch.setattr(forkserver, name, getattr(server, name))
    yield server
    executor.shutdown_workers()
    if server._forkserver_pid is not None:  # a failed test's server: end it
        os.kill(server._forkserver_pid, signal.SIGTERM)
        os.waitpid(server._forkserver_pid, 0)


def test_prestarted_workers_are_forked_from_one_server_that_imported_their_modules(
        fresh_forkserver):
    from multiprocessing import forkserver

    executor.prestart(2, warm_this_worker, preload=("email.mime.text",))
    rows = map_jobs(warm_mark_parent_and_threads, range(4), workers=2, executor="spawn")
    server = forkserver._forkserver._forkserver_pid
    processes = [process for process, _ in executor_spawn._POOL.values()]
    assert server is not None and {r[2] for r in rows} == {server}  # forked by the server
    assert all(pid == warmed for pid, warmed, *_ in rows)  # after their warm-up
    assert {r[3] for r in rows} == {"1"}  # one OpenMP thread, as a spawned worker has
    assert all(r[4] for r in rows)  # the server's imports are the workers'
    executor.shutdown_workers()
    assert [p.exitcode for p in processes] == [0, 0]
    assert forkserver._forkserver._forkserver_pid is None  # the server ended and was waited for


def warm_first_and_environment(_):
    return (os.getpid(), _WARMED.get("first_pid"), os.getppid(),
            os.environ.get(executor_spawn.WARMUP_VARIABLE))


def test_the_forkserver_runs_the_warm_up_once_before_it_forks_the_workers(fresh_forkserver):
    from multiprocessing import forkserver

    executor.prestart(2, warm_this_worker, preload=("email.mime.text",))
    rows = map_jobs(warm_first_and_environment, range(4), workers=2, executor="spawn")
    server = forkserver._forkserver._forkserver_pid
    assert len({r[0] for r in rows}) == 2 and {r[2] for r in rows} == {server}
    # the warm-up ran in the server first: its workers inherited what it left
    assert {r[1] for r in rows} == {server}
    # the server's alone
    assert {r[3] for r in rows} == {None} and executor_spawn.WARMUP_VARIABLE not in os.environ


def raise_in_warm_up():
    raise RuntimeError("a warm-up that fails")


def test_a_warm_up_failing_in_the_forkserver_leaves_the_workers_to_their_jobs(
        fresh_forkserver):
    executor.prestart(2, raise_in_warm_up, preload=("email.mime.text",))
    assert map_jobs(square_and_pid, range(4), workers=2, executor="spawn")[3][0] == 9


def test_a_forkserver_still_importing_is_ended_at_shutdown(tmp_path, monkeypatch,
                                                           fresh_forkserver):
    """A bad input found after prestart: the command ends without waiting for
    the server's imports (here a module that takes 60 s to import)."""
    import sys
    import time
    from multiprocessing import forkserver

    (tmp_path / "slow_to_import_module.py").write_text("import time\ntime.sleep(60)\n")
    monkeypatch.setattr(sys, "path", [str(tmp_path), *sys.path])
    executor.prestart(2, warm_this_worker, preload=("slow_to_import_module",))
    server = forkserver._forkserver._forkserver_pid
    assert server is not None
    start = time.monotonic()
    executor.shutdown_workers()
    assert time.monotonic() - start < 30
    assert forkserver._forkserver._forkserver_pid is None and not executor_spawn._POOL
    with pytest.raises(ChildProcessError):  # ended and waited for
        os.waitpid(server, os.WNOHANG)


def test_a_process_with_prestarted_workers_ends_at_its_exit():
    """The kept workers are ended by this module's exit handler before
    multiprocessing's joins them, in a process that had not imported
    multiprocessing before its first map_jobs (else it waits forever)."""
    import subprocess
    import sys

    from conftest import ROOT

    code = ("import math, sys\n"
            "assert 'multiprocessing' not in sys.modules\n"
            "from drake_objattn import executor\n"
            "executor.prestart(2)\n"
            "print(executor.map_jobs(math.sqrt, [1.0, 4.0, 9.0], workers=2))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         timeout=60, check=True).stdout
    assert out.split() == ["[1.0,", "2.0,", "3.0]"]


def test_a_worker_still_warming_up_is_ended_at_shutdown():
    import time

    executor.shutdown_workers()
    executor.prestart(2, sleep_long)  # jobs that never come (e.g. a bad input after)
    processes = [process for process, _ in executor_spawn._POOL.values()]
    start = time.monotonic()
    executor.shutdown_workers()
    for process in processes:
        process.join(timeout=10)
    assert not any(p.is_alive() for p in processes)
    assert time.monotonic() - start < 10


def group_and_value(job):
    group, value = job
    return group, value * 2


def test_grouped_jobs_give_the_same_rows_in_order():
    jobs = [(g, v) for g in "abc" for v in range(4)]
    plain = map_jobs(group_and_value, jobs, workers=2, executor="spawn")
    grouped = map_jobs(group_and_value, jobs, workers=2, executor="spawn",
                       groups=[g for g, _ in jobs])
    assert grouped == plain == [group_and_value(j) for j in jobs]


def test_grouped_queue_keeps_a_worker_on_its_group_then_helps_the_longest():
    queue = executor_spawn.GroupedQueue(7, ["a", "a", "a", "b", "b", "c", "c"])
    assert queue.take(None, ()) == 0  # worker 1: the first group
    assert queue.take(None, {"a"}) == 3  # worker 2: a group no one is on
    assert queue.take("a", {"b"}) == 1  # each goes on with its own group
    assert queue.take("b", {"a"}) == 4
    assert queue.take("b", {"a"}) == 5  # b done: a group no one is on
    assert queue.take("a", {"c"}) == 2
    assert queue.take("a", {"c"}) == 6  # a done, c has the most left: its last job
    assert not queue
    queue = executor_spawn.GroupedQueue(4, ["a", "a", "a", "b"])
    queue.take(None, ())
    queue.take(None, {"a"})
    assert queue.take("b", {"a"}) == 2  # b done, all others taken: a's last job
    queue.put_back(3)  # a job whose worker died runs again first
    assert queue.take("a", {"a"}) == 1 and queue.take("b", ()) == 3
    plain = executor_spawn.GroupedQueue(3)  # no groups: in order
    assert [plain.take(), plain.take(), plain.take()] == [0, 1, 2]
    with pytest.raises(ValueError, match="2 groups for 3 jobs"):
        executor_spawn.GroupedQueue(3, ["a", "b"])


def test_an_exception_in_a_job_is_raised_as_before():
    with pytest.raises(ZeroDivisionError):
        map_jobs(divide_by, [1, 0, 2], workers=2, executor="spawn")


def divide_by(x):
    return 1 / x


def test_map_jobs_rejects_bad_worker_counts_and_engines():
    with pytest.raises(ValueError, match="workers=0"):
        map_jobs(square_and_pid, [1], workers=0)
    with pytest.raises(ValueError, match="executor 'dask'"):
        map_jobs(square_and_pid, [1], workers=1, executor="dask")
    with pytest.raises(ValueError, match="--ray_address.*needs --executor ray"):
        executor.configure("spawn", address="127.0.0.1:6379")


def test_without_ray_the_message_says_how_to_install_it(monkeypatch):
    import builtins

    from drake_objattn.errors import UserError

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(UserError, match=r"pip install \.\[distributed\]"):
        executor.configure("ray")
    assert executor.current()["executor"] == "auto"


def test_isolated_jobs_run_in_processes_of_their_own_that_end_with_the_call():
    """CoACD runs this way (convex_decomposition.run_in_child): a kept worker
    that had loaded it failed later Drake jobs with std::bad_cast."""
    kept = map_jobs(square_and_pid, [1, 2], workers=2, executor="spawn")
    kept_pids = {pid for _, pid in kept}
    pool = {process.pid for process, _ in executor_spawn._POOL.values()}
    assert kept_pids <= pool
    first = map_jobs(square_and_pid, [3], executor="spawn", isolated=True)
    second = map_jobs(square_and_pid, [4], executor="spawn", isolated=True)
    assert [r for r, _ in first + second] == [9, 16]
    isolated_pids = {pid for _, pid in first + second}
    assert len(isolated_pids) == 2 and not isolated_pids & pool
    # The kept workers are untouched and still serve the next call.
    assert {process.pid for process, _ in executor_spawn._POOL.values()} == pool
    again = map_jobs(square_and_pid, [5, 6], workers=2, executor="spawn")
    assert {pid for _, pid in again} <= pool


def decompose_in_a_worker(job):
    """A spawned worker decomposes a concave mesh with an empty mesh cache:
    CoACD then runs in a child of the worker (convex_decomposition.run_in_child)."""
    import trimesh

    from drake_objattn.world.objects import inspect_user_mesh

    cache, name = job
    os.environ["DRAKE_OBJATTN_CACHE"] = str(cache)
    Path(cache).mkdir(parents=True, exist_ok=True)
    path = Path(cache) / f"{name}.stl"
    trimesh.creation.annulus(0.03, 0.05, 0.04).export(str(path))
    mesh = inspect_user_mesh(path, 1.0)
    return mesh.collision_method, len(mesh.collision), os.getpid()


def test_workers_may_start_processes_of_their_own(tmp_path):
    """On an empty mesh cache the first rollouts decompose their meshes inside
    the rollout workers; a daemonic worker could not start CoACD's isolated
    child ('daemonic processes are not allowed to have children')."""
    executor.shutdown_workers()  # fresh workers, started by this call
    rows = map_jobs(decompose_in_a_worker, [(tmp_path / "a", "ring"), (tmp_path / "b", "ring")],
                    workers=2, executor="spawn")
    assert [r[:1] for r in rows] == [("coacd",), ("coacd",)]
    assert all(r[1] >= 3 for r in rows), rows  # a ring is cut into several convex parts
    assert len({r[2] for r in rows}) == 2  # in both workers, not in this process
    assert all(any((tmp_path / d).rglob("parts.json")) for d in ("a", "b"))
