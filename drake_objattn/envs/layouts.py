"""Where an episode's target objects stand: held-out layouts (those of
`objattn evaluate`), layouts drawn from the environment's generator, the
episode's scenario, and the poses a reset moves the free bodies to."""

from __future__ import annotations

import numpy as np


class Layouts:
    """The layouts of one scenario: {object name: (x, y, yaw_deg)} of its
    target objects (the pour's container; the sweep's fruit and dustpan)."""

    def __init__(self, scenario):
        from drake_objattn.tasks.pour.conditions import target_container

        self.base = scenario
        if scenario.task == "sweep":
            from drake_objattn.tasks.sweep.success import sweep_objects

            self.names = list(sweep_objects(scenario))
        else:
            self.names = [target_container(scenario).name]
        by_name = {p.name: p for p in scenario.objects}
        self._placements = [by_name[name] for name in self.names]
        others = [p for p in scenario.objects if p.name not in self.names]
        # Moving the targets in a built world gives the world built around
        # them only when nothing else is drawn around them (world/scene.py
        # draws every region from one stream, rejecting overlaps).
        self.movable = (scenario.clutter.count_max == 0
                        and all(p.region is None for p in others)
                        and not any(p.welded for p in self._placements))

    def heldout(self, k: int) -> dict:
        """Held-out layout k: the rollout at position k of `objattn evaluate`."""
        if self.base.task == "sweep":
            from drake_objattn.tasks.sweep.conditions import heldout_poses

            return {name: tuple(pose)
                    for name, pose in heldout_poses(self.base, k + 1)[k].items()}
        from drake_objattn.tasks.pour.conditions import heldout_positions

        return {self.names[0]: tuple(heldout_positions(self.base, k + 1)[k])}

    def draw(self, rng: np.random.Generator) -> dict:
        """A layout uniform over each target's region (its fixed pose without one)."""
        out = {}
        for placement in self._placements:
            if placement.region is None:
                out[placement.name] = tuple(float(v) for v in placement.xy_yaw)
                continue
            low = np.asarray(placement.region.low, float)
            high = np.asarray(placement.region.high, float)
            out[placement.name] = tuple(float(v) for v in low + rng.uniform(size=3) * (high - low))
        return out

    def scenario(self, layout: dict):
        """The scenario with the targets fixed at `layout`, as evaluate fixes them."""
        if self.base.task == "sweep":
            from drake_objattn.tasks.sweep.conditions import sweep_scenario

            return sweep_scenario(self.base, layout)
        from drake_objattn.tasks.pour.conditions import condition_scenario

        target = self._placements[0]
        return condition_scenario(self.base, layout[target.name],
                                  mug_variant=target.variant if target.kind == "mug" else None)

    def poses(self, layout: dict, world) -> dict:
        """{name: X_WO} of `layout` in `world` (built at another layout of the
        same scenario): world/scene.py's pose of a fixed placement, at the
        height the world was built with (the table top, or a mesh's lowest
        point on it)."""
        from pydrake.math import RigidTransform, RollPitchYaw

        out = {}
        for name in self.names:
            x, y, yaw_deg = (float(v) for v in layout[name])
            z = world.objects[name].X_WO.translation()[2]
            out[name] = RigidTransform(RollPitchYaw(0.0, 0.0, float(np.deg2rad(yaw_deg))),
                                       [x, y, z])
        return out
