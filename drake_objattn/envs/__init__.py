"""Gymnasium environments of the two tasks: ``drake_objattn/Pour-v0`` and
``drake_objattn/Sweep-v0``.

``import drake_objattn`` registers them (`register_with_gymnasium`): at
once when gymnasium is already imported, else as soon as it is, so that
a process that never uses gymnasium (an `objattn` command, its rollout
workers) does not import it (0.2 s). The entry points are strings, so
nothing heavy (pydrake, torch) is imported until ``gymnasium.make``. The environment is envs/tabletop.py, its Drake diagram
envs/station.py, the checks of its arguments envs/arguments.py, and the
adapter that runs a shipped policy on its observations envs/policy_adapter.py
(docs/ecosystem.md has the usage).
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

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


def register_with_gymnasium() -> None:
    """`register()` now if gymnasium is imported, else right after gymnasium
    is first imported in this process (a one-shot import hook)."""
    if "gymnasium" in sys.modules:
        register()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds gymnasium as the other finders do, with a loader that runs
    `register()` once gymnasium's module has run; then leaves sys.meta_path."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisteringLoader(spec.loader)
        return spec


class _RegisteringLoader(importlib.abc.Loader):
    """gymnasium's own loader, then `register()`; the module keeps its own."""

    def __init__(self, loader):
        self._loader = loader

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        module.__loader__ = self._loader
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        register()
