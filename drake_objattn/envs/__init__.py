"""Gymnasium environments of the two tasks: ``drake_objattn/Pour-v0`` and
``drake_objattn/Sweep-v0``.

`register()` runs on ``import drake_objattn``; it names the entry points
as strings, so nothing heavy (pydrake, torch) is imported until
``gymnasium.make``. The environment is envs/tabletop.py, its Drake diagram
envs/station.py, the checks of its arguments envs/arguments.py, and the
adapter that runs a shipped policy on its observations envs/policy_adapter.py
(docs/ecosystem.md has the usage).
"""

from __future__ import annotations

#: Gymnasium id -> the task it runs.
ENV_IDS = {"drake_objattn/Pour-v0": "pour", "drake_objattn/Sweep-v0": "sweep"}


def register() -> None:
    """Registers both environments with Gymnasium (again: a no-op). Without
    gymnasium (an environment installed before it was a dependency: run
    scripts/setup.sh again) the rest of the package still imports."""
    try:
        import gymnasium
    except ImportError:
        return

    for env_id, task in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="drake_objattn.envs.tabletop:TabletopEnv",
                               kwargs={"task": task})
