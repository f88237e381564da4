"""Judge: the task's outcome at any instant of an episode, and the reward
that turns its changes into a return equal to the outcome at the end."""

from __future__ import annotations


class Judge:
    """outcome(plant_context) -> dict (with "success"); reward(before, after)."""

    def __init__(self, scenario, plant, world):
        self._plant, self._world = plant, world
        self._task = scenario.task
        if scenario.task == "sweep":
            from drake_objattn.tasks.sweep.success import sweep_objects

            self._fruit, self._pan = sweep_objects(scenario)
        else:
            from drake_objattn.tasks.pour.conditions import target_container

            self._mug = target_container(scenario).name
            self._radius = scenario.held.almond_radius

    def __call__(self, plant_context) -> dict:
        plant, world = self._plant, self._world
        if self._task == "sweep":
            from drake_objattn.tasks.sweep.success import sweep_outcome

            return sweep_outcome(plant, plant_context, world, fruit=self._fruit,
                                 dustpan=self._pan).as_dict()
        from drake_objattn.tasks.pour.success import count_almonds

        counts = count_almonds(plant, plant_context, world, mug_name=self._mug,
                               almond_radius=self._radius)
        extra = {"received": counts.received(self._mug)} if counts.in_others else {}
        return {**counts.as_dict(), **extra}

    def score(self, outcome: dict) -> float:
        """Pour: almonds in the mug - spilled; sweep: 1 in the dustpan, else 0."""
        if self._task == "sweep":
            return float(outcome["success"])
        return float(outcome["in_mug"] - outcome["spilled"])

    def reward(self, before: dict, after: dict) -> float:
        return self.score(after) - self.score(before)
