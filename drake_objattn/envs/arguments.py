"""The checks of `gymnasium.make`'s and `reset`'s arguments (no pydrake):
each bad value is a one-line errors.UserError naming the argument."""

from __future__ import annotations

import dataclasses
import math
import numbers
from pathlib import Path

from drake_objattn.errors import UserError

#: What the observation holds beside the frame and the arm state.
OBS_MODES = ("rgb", "rgbd", "attention")
RENDER_MODES = (None, "rgb_array")
TASKS = ("pour", "sweep")


@dataclasses.dataclass(frozen=True)
class EnvArgs:
    task: str
    scenario_file: Path
    placement: int | None
    obs_mode: str
    attention: Path | None
    render_mode: str | None
    duration: float
    hold_below: float | None


def _where(task: str) -> str:
    return f"drake_objattn/{task.capitalize()}-v0"


def check_env_args(*, task, scenario_file=None, placement=None, obs_mode="rgb", attention=None,
                   render_mode=None, duration=None, hold_below=None) -> EnvArgs:
    """The arguments of one environment, checked (UserError naming the first bad one)."""
    from drake_objattn.resources import scenario_path
    from drake_objattn.timing import EPISODE_S

    if task not in TASKS:
        raise UserError(f"task {task!r} is unknown; choose from {', '.join(TASKS)}")
    where = _where(task)
    if scenario_file is None:
        scenario_file = scenario_path(task)
    elif not isinstance(scenario_file, str | Path):
        raise UserError(f"{where}: scenario_file {scenario_file!r} must be a path to a "
                        "scenario YAML file")
    scenario_file = Path(scenario_file)
    if not scenario_file.is_file():
        raise UserError(f"{where}: scenario_file {scenario_file}: file not found")
    placement = check_placement(placement, where, "placement")
    if obs_mode not in OBS_MODES:
        raise UserError(f"{where}: obs_mode {obs_mode!r} is unknown; choose from "
                        f"{', '.join(OBS_MODES)}")
    if obs_mode == "attention" and attention is None:
        raise UserError(f"{where}: obs_mode 'attention' needs attention=<an attention file "
                        "(.pt)>, whose nu the observation carries")
    if attention is not None:
        if obs_mode != "attention":
            raise UserError(f"{where}: attention {attention!r} is read only with "
                            "obs_mode='attention'")
        attention = Path(attention)
        if not attention.is_file():
            raise UserError(f"{where}: attention {attention}: file not found")
    if render_mode not in RENDER_MODES:
        raise UserError(f"{where}: render_mode {render_mode!r} is unknown; choose from None, "
                        "'rgb_array'")
    if duration is None:
        duration = EPISODE_S
    if (isinstance(duration, bool) or not isinstance(duration, numbers.Real)
            or not math.isfinite(duration) or not 0 < duration <= EPISODE_S):
        raise UserError(f"{where}: duration {duration!r} must be a number of seconds in "
                        f"(0, {EPISODE_S:g}] (the task's horizon)")
    if hold_below is not None:
        if task != "sweep":
            raise UserError(f"{where}: hold_below is the sweep's nu hold; leave it out")
        if (isinstance(hold_below, bool) or not isinstance(hold_below, numbers.Real)
                or not 0 <= hold_below < 1):
            raise UserError(f"{where}: hold_below {hold_below!r} must be a probability in "
                            "[0, 1) (0: no hold)")
    return EnvArgs(task=task, scenario_file=scenario_file, placement=placement,
                   obs_mode=obs_mode, attention=attention, render_mode=render_mode,
                   duration=float(duration), hold_below=hold_below)


def check_placement(value, where: str, name: str) -> int | None:
    """None, or a held-out layout index (a non-negative integer)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and not math.isfinite(value):
            raise UserError(f"{where}: {name} {value!r} is not a finite number; give a "
                            "held-out layout index (an integer >= 0) or None")
        raise UserError(f"{where}: {name} {value!r} must be an integer >= 0 (a held-out "
                        "layout index) or None")
    if value < 0:
        raise UserError(f"{where}: {name} {value} must be >= 0")
    return int(value)


def check_seed(seed, where: str) -> int | None:
    """reset's seed: None or a non-negative integer (NaN, floats and negatives refused)."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise UserError(f"{where}: seed {seed!r} must be an integer >= 0 or None")
    if seed < 0:
        raise UserError(f"{where}: seed {seed} must be >= 0")
    return int(seed)
