"""Sweep conditions: where the fruit and the dustpan lie in each GPS
condition (`condition_poses`: each object on its own jittered grid over its
region, tasks/pour/conditions.condition_positions, the two grids paired in
their seeded orders) and in each evaluation rollout (`heldout_poses`: each
drawn uniformly over its whole region from its own seed,
heldout_positions), and the scenario with both fixed (`sweep_scenario`)."""

from __future__ import annotations

from drake_objattn.tasks.pour.conditions import (
    condition_positions,
    fix_placements,
    heldout_positions,
)
from drake_objattn.tasks.sweep.success import sweep_objects


def condition_poses(scenario, num: int, *, seed_offset: int = 0) -> list[dict]:
    """`num` training layouts {fruit name: (x, y, yaw_deg), dustpan name: ...}."""
    fruit, pan = sweep_objects(scenario)
    a = condition_positions(scenario, num, seed_offset=seed_offset, name=fruit)
    b = condition_positions(scenario, num, seed_offset=seed_offset, name=pan)
    return [{fruit: p, pan: q} for p, q in zip(a, b)]


def heldout_poses(scenario, num: int, *, split: str = "heldout") -> list[dict]:
    """`num` evaluation layouts of `split` (heldout, or the paper table's
    test), uniform over both regions from their own seeds."""
    fruit, pan = sweep_objects(scenario)
    a = heldout_positions(scenario, num, name=fruit, split=split)
    b = heldout_positions(scenario, num, name=pan, split=split)
    return [{fruit: p, pan: q} for p, q in zip(a, b)]


def training_poses(policy, scenario) -> list[dict]:
    """The GPS training layouts a sweep policy's file records (its
    extra["gps"]["conditions"][i]["layout"], flat_pose rows), as poses."""
    fruit, pan = sweep_objects(scenario)
    return [{fruit: tuple(c["layout"][:3]), pan: tuple(c["layout"][3:6])}
            for c in policy.extra.get("gps", {}).get("conditions", []) if "layout" in c]


def sweep_scenario(scenario, poses: dict):
    """The scenario with the fruit and dustpan fixed at `poses`."""
    return fix_placements(scenario, poses)


def flat_pose(poses: dict, scenario) -> list[float]:
    """(fruit x, y, yaw, dustpan x, y, yaw), the layout as one row."""
    fruit, pan = sweep_objects(scenario)
    return [*poses[fruit], *poses[pan]]
