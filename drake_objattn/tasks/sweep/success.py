"""The sweep's physical success check: the orange ends in the dustpan.

At the end of a rollout the fruit's centre (its body origin is the base
centre; the centre is half its height above) is expressed in the dustpan's
frame (world/families/tools.py make_dustpan: origin at the floor's centre,
the open front edge, its lip, on +x at depth/2, the back wall at -depth/2,
the side walls at +-width/2). Success: the centre lies over the floor's
footprint, behind the lip (x < depth/2), inside the walls (|y| < width/2 -
wall, x > -depth/2 + wall) and not above the pan's back wall (the fruit rests
on the floor or a wall, not flying or carried on the brush).
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: The dustpan's wall thickness (make_dustpan's default; the shape exposes
#: width and depth but not the wall).
DUSTPAN_WALL = 0.004


@dataclasses.dataclass(frozen=True)
class SweepOutcome:
    """Where the fruit's centre ended, in the dustpan frame [m]."""

    fruit_in_pan: np.ndarray  # (3,) centre in the dustpan frame
    behind_lip_m: float  # depth/2 - x: > 0 once past the lip
    inside: bool
    to_pan_m: float = 0.0  # horizontal distance to the dustpan's footprint (0 over it)
    pan_moved_m: float = 0.0  # how far the dustpan's origin ended from its start, in the plane

    @property
    def success(self) -> bool:
        return bool(self.inside)

    def as_dict(self) -> dict:
        return {"success": self.success, "fruit_in_pan_m": np.round(self.fruit_in_pan, 4).tolist(),
                "behind_lip_m": round(float(self.behind_lip_m), 4),
                "to_pan_m": round(float(self.to_pan_m), 4),
                "pan_moved_m": round(float(self.pan_moved_m), 4)}


def dustpan_params(world, name: str) -> dict:
    """width, depth, back_height of the dustpan `name` (as built)."""
    from drake_objattn.world import shapes

    obj = world.objects[name]
    if obj.kind != "dustpan":
        raise ValueError(f"object {name!r} is a {obj.kind}, not a dustpan")
    return dict(shapes.make_dustpan(name=name).params)


def fruit_centre_offset(world, name: str) -> float:
    """Height [m] of the fruit's centre above its body origin (the base)."""
    from drake_objattn.world import shapes

    obj = world.objects[name]
    fruit = shapes.make_fruit(obj.variant, np.random.default_rng(0), name=name)
    lo, hi = fruit.visual.bounds
    return float(0.5 * (lo[2] + hi[2]))


def in_dustpan(p_D: np.ndarray, params: dict, *, wall: float = DUSTPAN_WALL,
               fruit_radius: float = 0.0) -> bool:
    """Is the point p_D (dustpan frame) inside the pan (see the module docstring)?"""
    x, y, z = (float(v) for v in p_D)
    depth, width = float(params["depth"]), float(params["width"])
    return bool(-depth / 2 + wall < x < depth / 2 and abs(y) < width / 2 - wall
                and -0.01 < z < float(params["back_height"]) + fruit_radius)


def distance_to_pan(p_D: np.ndarray, params: dict) -> float:
    """Horizontal distance [m] from the point p_D (dustpan frame) to the
    dustpan's footprint (0 over it)."""
    x, y = float(p_D[0]), float(p_D[1])
    depth, width = float(params["depth"]), float(params["width"])
    return float(np.hypot(max(abs(x) - depth / 2, 0.0), max(abs(y) - width / 2, 0.0)))


def sweep_outcome(plant, plant_context, world, *, fruit: str, dustpan: str) -> SweepOutcome:
    """Judges the fruit `fruit` against the dustpan `dustpan` in this context."""
    params = dustpan_params(world, dustpan)
    X_WD = plant.EvalBodyPoseInWorld(plant_context, world.objects[dustpan].body)
    X_WF = plant.EvalBodyPoseInWorld(plant_context, world.objects[fruit].body)
    lift = fruit_centre_offset(world, fruit)
    p_W = X_WF.multiply(np.array([0.0, 0.0, lift]))
    p_D = X_WD.inverse().multiply(p_W)
    return SweepOutcome(fruit_in_pan=np.asarray(p_D), behind_lip_m=params["depth"] / 2 - p_D[0],
                        inside=in_dustpan(p_D, params, fruit_radius=lift),
                        to_pan_m=distance_to_pan(p_D, params),
                        pan_moved_m=float(np.linalg.norm(
                            X_WD.translation()[:2] - world.objects[dustpan].X_WO.translation()[:2])))


def sweep_objects(scenario) -> tuple[str, str]:
    """(fruit name, dustpan name) of a sweep scenario (ValueError naming the problem)."""
    fruits = [p.name for p in scenario.objects if p.role == "target" and p.kind == "fruit"]
    pans = [p.name for p in scenario.objects if p.role == "target" and p.kind == "dustpan"]
    if len(fruits) != 1 or len(pans) != 1:
        raise ValueError(f"a sweep scenario needs exactly one fruit and one dustpan with role "
                         f"target, found fruits {fruits} and dustpans {pans}")
    return fruits[0], pans[0]


def vector_targets(vector_names, fruit: str, pan: str, num_vectors: int) -> list[str]:
    """The object each attention vector follows: a vector named for a fruit
    ("orange", "citrus", "fruit" or the fruit's own name) follows the fruit,
    any other the dustpan; unnamed vectors follow (fruit, dustpan) in order."""
    names = list(vector_names or [])
    targets = [fruit if n in ("orange", "citrus", "fruit", fruit) else pan for n in names]
    return targets if len(targets) == num_vectors else [fruit, pan][:num_vectors]
