"""The paper's pouring success check: more almonds in the mug than spilled.

Each almond is classified at the end of a rollout by where its centre is:
inside the bottle (still held), inside the target mug's cavity (cylinder of
the mug's inner radius between its floor and rim, in the mug's frame), or
anywhere else (spilled: on the table, the floor, another object).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class AlmondCount:
    in_mug: int
    spilled: int
    in_bottle: int

    @property
    def success(self) -> bool:
        """The paper's criterion: more almonds fell into the mug than were spilled."""
        return self.in_mug > self.spilled

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "success": self.success}


def count_almonds(plant, plant_context, world, *, mug_name: str, almond_radius: float
                  ) -> AlmondCount:
    """Classifies every almond of `world` (see the module docstring)."""
    from drake_objattn.world import shapes

    mug = world.objects[mug_name]
    if mug.kind != "mug":
        raise ValueError(f"object {mug_name!r} is a {mug.kind}, not a mug")
    preset = shapes.MUG_PRESETS[mug.variant]
    mug_shape = shapes.make_mug(preset, name=mug_name)
    inner, floor = mug_shape.inner_radius, mug_shape.floor_z
    rim = float(mug_shape.visual.bounds[1][2])
    bottle = shapes.make_bottle(name="bottle")
    X_WM = plant.EvalBodyPoseInWorld(plant_context, mug.body)
    X_WB = plant.EvalBodyPoseInWorld(plant_context, world.held_body)
    in_mug = spilled = in_bottle = 0
    for body in world.almonds:
        # Body origin = sphere bottom; classify by the sphere centre.
        p_W = plant.EvalBodyPoseInWorld(plant_context, body).translation() + [0, 0, almond_radius]
        p_M, p_B = X_WM.inverse() @ p_W, X_WB.inverse() @ p_W
        if np.hypot(p_B[0], p_B[1]) < bottle.inner_radius + 0.004 and 0 < p_B[2] < bottle.mouth_xyz[2] + 0.01:
            in_bottle += 1
        elif np.hypot(p_M[0], p_M[1]) < inner and floor - 0.005 < p_M[2] < rim + 0.01:
            in_mug += 1
        else:
            spilled += 1
    return AlmondCount(in_mug=in_mug, spilled=spilled, in_bottle=in_bottle)
