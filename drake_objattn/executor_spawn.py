"""The ``spawn`` engine of executor.map_jobs: a small pool of spawned worker
processes on this machine that knows which job each worker runs, so a worker
that dies loses only its job (run again up to `retries` times, then a
JobFailure). The workers are kept for the next call of the same process
(ended at exit, or by `shutdown_workers`), unless the call is `isolated`.

`prestart` starts the kept workers ahead of the jobs, each running a warm-up
function (the models its jobs need) while the caller goes on with its own
checks, forked from a server that imported the modules they need and ran
the warm-up once (forkserver_warmup.py). With `groups`, a worker runs the
jobs of one group in turn (jobs that share what a worker keeps, e.g. a
built diagram) and moves on to a group no other worker is on, then helps
the group with the most jobs left (`GroupedQueue`). Neither changes a job's
result, only where it runs.
"""

from __future__ import annotations

import os
import sys
from collections import deque

from drake_objattn.job_failure import JobFailure, short_repr


def _worker_loop(conn) -> None:
    """A spawned worker: (index, fn, job) in, ('ok' | 'error', index, value) out;
    ('warm', fn) in, fn() run and ('warm', None, None) out; None (or the
    parent gone) ends it."""
    import signal
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # only the parent handles Ctrl-C
    while True:
        try:
            message = conn.recv()
        except EOFError:
            message = None
        if message is None:
            _exit_now()
        if message[0] == "warm":
            try:
                message[1]()
            except Exception:  # noqa: BLE001 - a warm-up is an optimisation; the job reports
                pass
            conn.send(("warm", None, None))
            continue
        index, fn, job = message
        try:
            conn.send(("ok", index, fn(job)))
        except BaseException as e:  # noqa: BLE001 - sent to the parent, raised there
            try:
                conn.send(("error", index, e))
            except Exception:  # the exception itself does not pickle
                conn.send(("error", index, RuntimeError(
                    f"{type(e).__name__}: {e}\n{traceback.format_exc()}")))


def _exit_now() -> None:
    """Ends a worker whose jobs are done at once: every result was sent and
    every file a job wrote is closed, while the interpreter's own shutdown
    (unloading torch, pydrake and their threads) takes 2-3 s of the
    parent's exit, which waits for its workers."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


#: The spawned workers of this process, kept between map_jobs calls (so a
#: loop of calls, e.g. MDGPS's iterations, pays the imports and the model
#: loads once per worker): connection -> [process, index of its job or None].
_POOL: dict = {}
#: Connections of kept workers whose warm-up (prestart) has not reported back.
_WARMING: set = set()
#: How kept workers start: "spawn" (a fresh interpreter each), or "forkserver"
#: once `prestart` was given modules to preload (each worker a fork of one
#: server that imported them, so N workers pay the imports once).
_START = {"method": "spawn", "server": False}  # server: this module started the forkserver
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def shutdown_workers(pool: dict | None = None) -> None:
    """Ends the spawned workers kept by map_jobs (also done at exit), or
    those of `pool`. A worker still in its warm-up (started by `prestart`
    for jobs that never came, e.g. after a bad input) is terminated."""
    pool = _POOL if pool is None else pool
    if pool is _POOL:
        thread = _PRESTARTING["thread"]
        _PRESTARTING["cancelled"] = True
        while thread is not None and thread.is_alive():
            # Still waiting for the forkserver's imports (jobs that never came,
            # e.g. a bad input): end the server, which fails that request.
            _stop_forkserver()
            thread.join(timeout=0.5)
        _prestarted()
        _PRESTARTING["cancelled"] = False
    for conn, (process, _) in list(pool.items()):
        if conn in _WARMING and not _warm_reply(conn):
            process.terminate()
        else:
            try:
                conn.send(None)
            except OSError:
                pass
        _WARMING.discard(conn)
        conn.close()
    for process, _ in list(pool.values()):
        process.join(timeout=2)
        if process.is_alive():
            process.terminate()
            process.join(timeout=5)
    pool.clear()
    if pool is _POOL and _START["server"]:
        _stop_forkserver()
        _START["server"] = False


def _stop_forkserver() -> None:
    """Ends the forkserver the kept workers were forked from and waits for it,
    so that no server outlives its workers and their CPU time (reaped by
    the server) is counted among this process's children (getrusage). The
    workers are gone by now; the server is terminated rather than left to
    unload torch and pydrake (0.5-1 s)."""
    import signal
    from multiprocessing import forkserver

    server = forkserver._forkserver  # noqa: SLF001 - the module's own server and stop
    if server._forkserver_pid is not None:  # noqa: SLF001
        try:
            os.kill(server._forkserver_pid, signal.SIGTERM)  # noqa: SLF001
        except ProcessLookupError:
            pass
    server._stop()  # noqa: SLF001 - closes its pipe and waits for it
    _START["method"] = "spawn"


def _warm_reply(conn) -> bool:
    """Reads a warming worker's ('warm', ...) reply if it has come."""
    try:
        if conn.poll() and conn.recv()[0] == "warm":
            _WARMING.discard(conn)
            return True
    except (EOFError, OSError):
        pass
    return False


def _kill_workers(pool: dict) -> None:
    for conn, (process, _) in list(pool.items()):
        if process.is_alive():
            process.terminate()
        _WARMING.discard(conn)
        conn.close()
    for process, _ in list(pool.values()):
        process.join(timeout=5)
    pool.clear()


class _one_thread_environment:
    """One thread per worker for OpenMP/BLAS (as Ray gives its workers):
    `workers` processes with a thread pool each would oversubscribe the
    cores (the user's own settings are kept). For the processes started
    inside; this process's environment is as before afterwards."""

    def __enter__(self):
        self._saved = {k: os.environ.get(k) for k in _THREAD_VARS}
        for k in _THREAD_VARS:
            os.environ.setdefault(k, "1")

    def __exit__(self, *exc):
        for k, v in self._saved.items():
            if v is None:
                os.environ.pop(k, None)


#: The environment variable that carries prestart's warm-up to its
#: forkserver alone (forkserver_warmup.py).
WARMUP_VARIABLE = "OBJATTN_FORKSERVER_WARMUP"


def _warmup_payload(warm) -> str | None:
    """This process's module path and `warm`, pickled, as WARMUP_VARIABLE's
    value; None without a warm-up or if it does not pickle."""
    import base64
    import pickle

    if warm is None:
        return None
    try:
        return base64.b64encode(pickle.dumps((list(sys.path), pickle.dumps(warm)))).decode()
    except (pickle.PicklingError, TypeError, AttributeError):
        return None


class _variable:
    """The environment variable `name` set to `value` (nothing if None) for
    the processes started inside; as before afterwards."""

    def __init__(self, name: str, value: str | None):
        self._name, self._value = name, value

    def __enter__(self):
        self._saved = os.environ.get(self._name)
        if self._value is not None:
            os.environ[self._name] = self._value

    def __exit__(self, *exc):
        if self._saved is None:
            os.environ.pop(self._name, None)
        else:
            os.environ[self._name] = self._saved


def _start_worker(pool: dict, method: str = "spawn"):
    """A new worker in `pool`, started by `method` ("spawn" or "forkserver");
    its connection."""
    import multiprocessing

    ctx = multiprocessing.get_context(method)
    parent, child = ctx.Pipe()
    # Not daemonic: a job may start processes of its own (the convex
    # decomposition runs CoACD in an isolated child, world/
    # convex_decomposition.run_in_child), which a daemonic process may
    # not. The workers still end with this process: shutdown_workers at
    # exit, _kill_workers on an error or Ctrl-C.
    process = ctx.Process(target=_worker_loop, args=(child,), daemon=False)
    if method == "spawn":
        with _one_thread_environment():
            process.start()
    else:  # forked from the server, with the server's environment (prestart)
        process.start()
    child.close()
    pool[parent] = [process, None]
    return parent


def _kept_pool(workers: int) -> dict:
    """The kept workers, without dead or surplus ones."""
    import atexit
    import multiprocessing.util  # noqa: F401 - registers its exit handler now

    _prestarted()
    if not _POOL:
        # atexit runs the last registered first: the kept workers are told
        # to end before multiprocessing's own handler joins every child
        # process, which would otherwise wait for them forever
        atexit.register(shutdown_workers)
    for conn, (process, _) in list(_POOL.items()):
        if not process.is_alive() or len(_POOL) > workers:
            del _POOL[conn]
            _WARMING.discard(conn)
            conn.close()
            if process.is_alive():
                process.terminate()
    return _POOL


def prestart(workers: int, warm=None, preload: tuple = ()) -> None:
    """Starts the kept workers now, up to `workers` of them, for map_jobs
    calls to come; each new one runs `warm()` (a module-level function,
    e.g. the models its jobs need) while this process goes on. A failing
    warm-up is ignored: the jobs report their own errors. With `preload`
    (module names) and no kept worker yet, the workers are forked from a
    forkserver that imported those modules and ran `warm()` once (where the
    platform has one; forkserver_warmup.py), instead of each importing them
    afresh; each still runs `warm()`, a cache hit for what the server
    loaded."""
    import multiprocessing
    import threading

    pool = _kept_pool(workers)
    if (preload and not pool and _START["method"] == "spawn"
            and "forkserver" in multiprocessing.get_all_start_methods()):
        from multiprocessing import forkserver

        if forkserver._forkserver._forkserver_pid is None:  # noqa: SLF001 - not started yet
            # the server runs `warm` once after its imports (forkserver_warmup.py),
            # so its workers start with what it loaded
            multiprocessing.get_context("forkserver").set_forkserver_preload(
                [*preload, "drake_objattn.forkserver_warmup"])
            with _one_thread_environment(), _variable(WARMUP_VARIABLE, _warmup_payload(warm)):
                forkserver.ensure_running()  # the server's environment, its workers'
            _START.update(method="forkserver", server=True)
    method, missing = _START["method"], workers - len(pool)

    def start():
        for _ in range(missing):
            if _PRESTARTING["cancelled"]:
                return
            try:
                conn = _start_worker(pool, method)
            except (OSError, EOFError):  # the server was ended meanwhile (shutdown_workers)
                return
            if warm is not None:
                conn.send(("warm", warm))
                _WARMING.add(conn)

    if method == "forkserver":
        # A fork request waits for the server's imports: they run while this
        # process goes on, and the pool is used only once they are done.
        _PRESTARTING["thread"] = threading.Thread(target=start, daemon=True,
                                                  name="objattn-prestart")
        _PRESTARTING["thread"].start()
    else:
        start()


#: The thread starting forkserver workers (prestart), joined before the pool is used.
_PRESTARTING: dict = {"thread": None, "cancelled": False}


def _prestarted() -> None:
    """Waits for `prestart`'s workers to be started."""
    thread, _PRESTARTING["thread"] = _PRESTARTING["thread"], None
    if thread is not None:
        thread.join()


class GroupedQueue:
    """The jobs still to run, handed out so that a worker keeps to one group
    (`groups[i]`: job i's group; None: in order). `take(last, others)` for a
    worker whose last job was of group `last` while the other workers are on
    the groups `others`: the next job of `last`; else the first job of a
    group no worker is on; else the last job of the group with the most
    jobs left (its worker goes on from the front)."""

    def __init__(self, n: int, groups=None):
        self._groups = list(groups) if groups is not None else [None] * n
        if len(self._groups) != n:
            raise ValueError(f"{len(self._groups)} groups for {n} jobs")
        self._todo: dict = {}
        for index, group in enumerate(self._groups):
            self._todo.setdefault(group, deque()).append(index)

    def __bool__(self) -> bool:
        return any(self._todo.values())

    def group(self, index: int):
        return self._groups[index]

    def put_back(self, index: int) -> None:
        """A job to run again, first of its group."""
        self._todo[self._groups[index]].appendleft(index)

    def take(self, last=None, others=()) -> int:
        left = {g: q for g, q in self._todo.items() if q}
        if last in left:
            return left[last].popleft()
        for group, queue in left.items():
            if group not in others:
                return queue.popleft()
        return max(left.values(), key=len).pop()


def spawn_map(fn, jobs, workers, on_done, retries, *, isolated: bool = False, groups=None):
    from multiprocessing.connection import wait

    n = len(jobs)
    todo = GroupedQueue(n, groups)
    attempts = [0] * n
    results: list = [None] * n
    finished = 0
    pool: dict = {} if isolated else _kept_pool(workers)
    last_group: dict = {}  # connection -> the group of its last job

    def feed(conn):
        if todo:
            others = {g for c, g in last_group.items() if c is not conn and c in pool}
            index = todo.take(last_group.get(conn), others)
            attempts[index] += 1
            pool[conn][1] = index
            last_group[conn] = todo.group(index)
            conn.send((index, fn, jobs[index]))
        else:
            pool[conn][1] = None

    try:
        method = "spawn" if isolated else _START["method"]
        while len(pool) < min(workers, n):
            _start_worker(pool, method)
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
                if message is not None and message[0] == "warm":
                    _WARMING.discard(conn)  # its warm-up is done; the job runs now
                    continue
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
                last_group.pop(conn, None)
                _WARMING.discard(conn)
                conn.close()
                reason = f"worker process died (exit code {process.exitcode})"
                if attempts[index] <= retries:
                    print(f"objattn: job {index}: {reason}; running it again", file=sys.stderr)
                    todo.put_back(index)
                else:
                    print(f"objattn: job {index}: {reason} again; reported as failed",
                          file=sys.stderr)
                    results[index] = JobFailure(index, attempts[index], reason,
                                                short_repr(jobs[index]))
                    finished += 1
                    if on_done:
                        on_done(results[index])
                if todo:
                    feed(_start_worker(pool, method))
    except BaseException:
        # Ctrl-C or a job's exception: the workers ignore SIGINT; end them now.
        _kill_workers(pool)
        raise
    if isolated:
        shutdown_workers(pool)
    return results
