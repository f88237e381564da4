"""The warm-up of executor_spawn.prestart's forkserver, run once in the server.

multiprocessing's forkserver only imports the modules it is given before it
forks its first worker. `prestart` gives it this module last, with the
warm-up in the environment variable `executor_spawn.WARMUP_VARIABLE` of the
server alone (the caller's module path and the warm-up, a module-level
callable, pickled): importing this module there runs the warm-up once,
after the other imports, so that every worker forked from the server starts
with what it loaded (the models its jobs need) instead of loading it again.
The variable is removed from the server's environment first, so no worker
sees it. A warm-up that fails is skipped: each worker still runs its own
before its jobs, and the jobs report their own errors.
"""

from __future__ import annotations

import base64
import os
import pickle
import sys

from drake_objattn.executor_spawn import WARMUP_VARIABLE


def run_from_environment() -> bool:
    """Runs the warm-up the environment carries, once; whether one ran."""
    payload = os.environ.pop(WARMUP_VARIABLE, None)
    if not payload:
        return False
    try:
        path, warm = pickle.loads(base64.b64decode(payload))
        # the caller's module path, which this server (started with the
        # interpreter's default one) needs to find the warm-up's module
        sys.path.extend(p for p in path if p not in sys.path)
        pickle.loads(warm)()
    except Exception:  # noqa: BLE001 - a warm-up is an optimisation; the jobs report
        return False
    return True


run_from_environment()
