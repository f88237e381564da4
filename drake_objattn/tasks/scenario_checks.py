"""Scenario checks of the success judges: a scenario each task's check can
judge (ValueError naming the key)."""

from __future__ import annotations


def check_pour_scenario(scenario) -> None:
    """A scenario the pour success check can judge (ValueError naming the key)."""
    if scenario.task != "pour":
        raise ValueError(f"task: {scenario.task!r}: only pour scenarios can be judged (the "
                         "success check counts almonds in the mug)")
    if scenario.held.kind != "bottle":
        raise ValueError(f"held.kind: {scenario.held.kind!r}: the pour success check counts the "
                         "almonds poured from the held bottle; needs held.kind bottle")
    if scenario.held.num_almonds < 1:
        raise ValueError(f"held.num_almonds: {scenario.held.num_almonds!r}: the pour success check "
                         "cannot judge a pour without almonds (more in the mug than spilled); "
                         "needs >= 1")


def check_sweep_scenario(scenario) -> None:
    """A scenario the sweep success check can judge (ValueError naming the key)."""
    from drake_objattn.tasks.sweep.success import sweep_objects

    if scenario.task != "sweep":
        raise ValueError(f"task: {scenario.task!r}: the sweep success check needs task sweep")
    if scenario.held.kind != "sweeper":
        raise ValueError(f"held.kind: {scenario.held.kind!r}: the sweep pushes the orange with "
                         "the held brush; needs held.kind sweeper")
    sweep_objects(scenario)  # one fruit and one dustpan, role target


def check_task_scenario(scenario) -> None:
    """check_pour_scenario or check_sweep_scenario, by the scenario's task."""
    if scenario.task == "sweep":
        check_sweep_scenario(scenario)
    else:
        check_pour_scenario(scenario)

