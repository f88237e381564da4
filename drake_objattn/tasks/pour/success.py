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

Every other container on the table (a distractor mug, or a container mesh
that is not the target) is counted the same way, in its own cavity
(`in_others`, by object name): the distractor experiments ask which mug got
the almonds. Almonds in another container still count as spilled, so the
success check (more in the target than spilled) is unchanged and implies
the target got more than any other mug.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np


@dataclasses.dataclass(frozen=True)
class AlmondCount:
    in_mug: int
    spilled: int
    in_bottle: int
    #: almonds in each other container on the table (name -> count); a part of `spilled`
    in_others: dict = dataclasses.field(default_factory=dict)

    @property
    def success(self) -> bool:
        """The paper's criterion: more almonds fell into the mug than were spilled."""
        return self.in_mug > self.spilled

    @property
    def in_distractor(self) -> int:
        """Almonds in the other containers, all together."""
        return int(sum(self.in_others.values()))

    @property
    def correct_mug(self) -> bool:
        """The target got strictly more almonds than each other container
        (the distractor experiments' choice of mug; without other containers
        it is: some almonds reached the target)."""
        return self.in_mug > max(self.in_others.values(), default=0)

    def received(self, target_name: str) -> str | None:
        """The container (the target's or another's name) with strictly the
        most almonds; None when none got any or two tie."""
        counts = {target_name: self.in_mug, **self.in_others}
        best = max(counts.values())
        winners = [name for name, c in counts.items() if c == best]
        return winners[0] if best > 0 and len(winners) == 1 else None

    def as_dict(self) -> dict:
        out = {"in_mug": self.in_mug, "spilled": self.spilled, "in_bottle": self.in_bottle,
               "success": self.success}
        if self.in_others:
            out.update(in_others=dict(self.in_others), in_distractor=self.in_distractor,
                       correct_mug=self.correct_mug)
        return out


def in_target_cavity(target, p_M: np.ndarray) -> np.ndarray:
    """(N,) bools: which points (N, 3) in the target's frame are in its cavity.
    `target` is a scene.PlacedObject (kind mug, or a mesh with a cavity)."""

    p_M = np.atleast_2d(np.asarray(p_M, dtype=float))
    if target.kind == "mug":
        inner_radius, floor_z, rim = _mug_cavity(target.variant, target.name, target.scale)
        return ((np.hypot(p_M[:, 0], p_M[:, 1]) < inner_radius)
                & (floor_z - 0.005 < p_M[:, 2]) & (p_M[:, 2] < rim + 0.01))
    if getattr(target, "cavity", None) is not None:
        return target.cavity.contains(p_M)
    raise ValueError(f"object {target.name!r} is a {target.kind} without a cavity: the pour "
                     f"target must be a mug or a mesh with mesh.container: true")


@functools.lru_cache(maxsize=64)
def _mug_cavity(variant: str, name: str, scale: float) -> tuple[float, float, float]:
    """(inner radius, floor z, rim z) of a preset mug at `scale`, made once
    (a check at every step of an episode would remake the mesh each time)."""
    from drake_objattn.world import shapes

    mug = shapes.scale_object(shapes.make_mug(shapes.MUG_PRESETS[variant], name=name), scale)
    return float(mug.inner_radius), float(mug.floor_z), float(mug.visual.bounds[1][2])


@functools.lru_cache(maxsize=1)
def _bottle_cavity() -> tuple[float, float]:
    """(inner radius, mouth z) of the held bottle, made once."""
    from drake_objattn.world import shapes

    bottle = shapes.make_bottle(name="bottle")
    return float(bottle.inner_radius), float(bottle.mouth_xyz[2])


def count_almonds(plant, plant_context, world, *, mug_name: str, almond_radius: float
                  ) -> AlmondCount:
    """Classifies every almond of `world` (see the module docstring);
    `mug_name` names the target (a mug or a container mesh)."""
    target = world.objects[mug_name]
    bottle_radius, mouth_z = _bottle_cavity()
    X_WM = plant.EvalBodyPoseInWorld(plant_context, target.body)
    X_WB = plant.EvalBodyPoseInWorld(plant_context, world.held_body)
    # Body origin = sphere bottom; classify by the sphere centre.
    p_W = np.array([plant.EvalBodyPoseInWorld(plant_context, body).translation()
                    for body in world.almonds]).reshape(-1, 3) + [0.0, 0.0, almond_radius]
    p_B = (X_WB.inverse().multiply(p_W.T)).T
    in_bottle = ((np.hypot(p_B[:, 0], p_B[:, 1]) < bottle_radius + 0.004)
                 & (0 < p_B[:, 2]) & (p_B[:, 2] < mouth_z + 0.01))
    in_mug = ~in_bottle & in_target_cavity(target, (X_WM.inverse().multiply(p_W.T)).T)
    others = {}
    for name, obj in world.objects.items():
        if name == mug_name or not is_container(obj):
            continue
        X_WO = plant.EvalBodyPoseInWorld(plant_context, obj.body)
        inside = ~in_bottle & ~in_mug & in_target_cavity(obj, (X_WO.inverse().multiply(p_W.T)).T)
        others[name] = int(inside.sum())
    return AlmondCount(in_mug=int(in_mug.sum()), spilled=int((~in_bottle & ~in_mug).sum()),
                       in_bottle=int(in_bottle.sum()), in_others=others)


def is_container(obj) -> bool:
    """A placed object almonds can land in: a mug, or a mesh with a cavity."""
    return obj.kind == "mug" or getattr(obj, "cavity", None) is not None
