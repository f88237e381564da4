"""The paper's pouring success check: more almonds in the mug than spilled.

Each almond is classified at the end of a rollout by where its centre is:
inside the bottle (still held), inside the target's cavity, or anywhere else
(spilled: on the table, the floor, another object). The target's cavity:
- a preset mug (kind mug, at its `scale`): the cylinder of the mug's inner
  radius between its floor (less 5 mm) and 1 cm above its rim, in the mug's
  frame;
- a container mesh (kind mesh, mesh.container: true): its geometric cavity
  (world/container.py: surrounded by the mesh below the rim, outside the
  solid, same 1 cm over the rim). For the procedural mugs exported as meshes
  the two agree (tests/world/test_container.py).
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


def in_target_cavity(target, p_M: np.ndarray) -> np.ndarray:
    """(N,) bools: which points (N, 3) in the target's frame are in its cavity.
    `target` is a scene.PlacedObject (kind mug, or a mesh with a cavity)."""
    from drake_objattn.world import shapes

    p_M = np.atleast_2d(np.asarray(p_M, dtype=float))
    if target.kind == "mug":
        mug = shapes.scale_object(shapes.make_mug(shapes.MUG_PRESETS[target.variant],
                                                  name=target.name), target.scale)
        rim = float(mug.visual.bounds[1][2])
        return ((np.hypot(p_M[:, 0], p_M[:, 1]) < mug.inner_radius)
                & (mug.floor_z - 0.005 < p_M[:, 2]) & (p_M[:, 2] < rim + 0.01))
    if target.cavity is not None:
        return target.cavity.contains(p_M)
    raise ValueError(f"object {target.name!r} is a {target.kind} without a cavity: the pour "
                     f"target must be a mug or a mesh with mesh.container: true")


def count_almonds(plant, plant_context, world, *, mug_name: str, almond_radius: float
                  ) -> AlmondCount:
    """Classifies every almond of `world` (see the module docstring);
    `mug_name` names the target (a mug or a container mesh)."""
    from drake_objattn.world import shapes

    target = world.objects[mug_name]
    bottle = shapes.make_bottle(name="bottle")
    X_WM = plant.EvalBodyPoseInWorld(plant_context, target.body)
    X_WB = plant.EvalBodyPoseInWorld(plant_context, world.held_body)
    # Body origin = sphere bottom; classify by the sphere centre.
    p_W = np.array([plant.EvalBodyPoseInWorld(plant_context, body).translation()
                    for body in world.almonds]).reshape(-1, 3) + [0.0, 0.0, almond_radius]
    p_B = (X_WB.inverse().multiply(p_W.T)).T
    in_bottle = ((np.hypot(p_B[:, 0], p_B[:, 1]) < bottle.inner_radius + 0.004)
                 & (0 < p_B[:, 2]) & (p_B[:, 2] < bottle.mouth_xyz[2] + 0.01))
    in_mug = ~in_bottle & in_target_cavity(target, (X_WM.inverse().multiply(p_W.T)).T)
    return AlmondCount(in_mug=int(in_mug.sum()), spilled=int((~in_bottle & ~in_mug).sum()),
                       in_bottle=int(in_bottle.sum()))
