"""`objattn ARGV` in a process of its own, without paying the imports each time.

Every command line runs in a process forked from a server that imported the
package, pydrake and torch once (multiprocessing's forkserver with those
modules preloaded): the case gets its own process, working directory,
environment, stdin (/dev/null), stdout and stderr files, exit code and
SIGINT, as `python -m drake_objattn.cli ARGV` would, and calls the same
`drake_objattn.cli.main`. What the fork saves is the 2-4 s of CPU a fresh
interpreter spends importing pydrake and torch, for each of well over a
hundred bad-input cases. An exception that escapes `main` is printed as
Python prints it (a traceback on stderr, exit 1), so a case that would show
a user a traceback still fails its test.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from pathlib import Path

PRELOAD = ["drake_objattn.cli", "pydrake.all", "torch", "drake_objattn.commands.policy",
           "drake_objattn.commands.scene", "drake_objattn.commands.perception",
           "drake_objattn.commands.attention"]
_CONTEXT = None


def _context():
    global _CONTEXT
    if _CONTEXT is None:
        os.environ.setdefault("OMP_NUM_THREADS", "1")  # inherited by the server
        _CONTEXT = multiprocessing.get_context("forkserver")
        _CONTEXT.set_forkserver_preload(PRELOAD)
    return _CONTEXT


def _child(argv: list, cwd: str, env: dict, out_path: str, err_path: str) -> None:
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as a fresh interpreter has it
    sys.stdout.flush(), sys.stderr.flush()
    for fd, path in ((1, out_path), (2, err_path)):
        target = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(target, fd)
        os.close(target)
    sys.argv = ["objattn", *argv]
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(int(env.get("OMP_NUM_THREADS", "1")))
    from drake_objattn.cli import main

    try:
        code = main(list(argv))
    except SystemExit as e:  # argparse's usage errors, sys.exit in a command
        code = e.code
    except BaseException:  # noqa: BLE001 - printed as the interpreter would
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush(), sys.stderr.flush()
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    sys.stdout.flush(), sys.stderr.flush()
    # The exit code also goes to a file: the forkserver passes a child's
    # status back over a pipe, and a status lost there reads as 255.
    Path(err_path + ".code").write_text(str(code))
    sys.exit(code)


def run_cli(argv: list, *, cwd: Path, env: dict, out_path: Path, err_path: Path,
            timeout: float = 300.0, interrupt_after: str | None = None) -> int:
    """Runs `objattn argv`; returns its exit code (negative: killed by that
    signal). stdout and stderr go to `out_path`, `err_path`. With
    `interrupt_after`, SIGINT is sent once stderr shows that text (or after
    200 s), as a user's Ctrl-C. A run past `timeout` is killed and raises
    TimeoutError."""
    process = _context().Process(target=_child, daemon=False,
                                 args=(list(argv), str(cwd), dict(env), str(out_path),
                                       str(err_path)))
    Path(str(err_path) + ".code").unlink(missing_ok=True)
    process.start()
    if interrupt_after is not None:
        deadline = time.monotonic() + 200
        while process.is_alive() and time.monotonic() < deadline and (
                not err_path.exists() or interrupt_after not in err_path.read_text()):
            time.sleep(0.2)
        time.sleep(0.5)
        if process.is_alive():
            os.kill(process.pid, signal.SIGINT)
    process.join(timeout)
    if process.is_alive():
        process.kill()  # no orphan left training after a failed case
        process.join()
        raise TimeoutError(f"objattn {' '.join(argv)} ran past {timeout} s")
    code_file = Path(str(err_path) + ".code")
    if code_file.is_file():  # the code the command exited with, as it said it
        code = int(code_file.read_text())
        code_file.unlink()
        return code
    return process.exitcode  # killed before it could say (negative: the signal)
