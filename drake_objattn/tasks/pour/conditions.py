"""Pouring conditions: where the target (a mug or a container mesh) stands
in each GPS condition (`condition_positions`, a jittered grid that covers the
region with few positions; tasks/pour/gps.py trains on them) and in each
evaluation rollout (`heldout_positions`, uniform over the whole region from
their own seed; tasks/evaluate_policy.py)."""

from __future__ import annotations

import copy

import numpy as np


def is_pour_target(placement) -> bool:
    """A mug, or a mesh that holds things (mesh.container: true), with role target."""
    if placement.role != "target":
        return False
    return placement.kind == "mug" or (placement.kind == "mesh" and placement.mesh is not None
                                       and placement.mesh.container)


def target_container(scenario):
    """The scenario's one pour target (ObjectPlacement): see is_pour_target."""
    targets = [p for p in scenario.objects if is_pour_target(p)]
    if len(targets) != 1:
        raise ValueError(f"a pour scenario needs exactly one target (a mug, or a mesh with "
                         f"mesh.container: true, with role target), found {len(targets)}: "
                         f"{[p.name for p in targets]}")
    return targets[0]


def _placement(scenario, name):
    """The placement `name`, or the pour target (see target_container) when None."""
    if name is None:
        return target_container(scenario)
    found = [p for p in scenario.objects if p.name == name]
    if not found:
        raise ValueError(f"no object named {name!r} in the scenario "
                         f"(objects: {[p.name for p in scenario.objects]})")
    return found[0]


def _target_region(scenario, num, name=None):
    """(fixed, low, high): `num` copies of the placement's fixed pose (and
    no region), or None and its region's (x, y, yaw_deg) bounds. `name`: the
    placement (None: the pour target)."""
    if int(num) != num or num < 1:
        raise ValueError(f"num={num!r} must be a positive integer")
    target = _placement(scenario, name)
    if target.region is None:
        return [tuple(target.xy_yaw)] * int(num), None, None
    return (None, np.asarray(target.region.low, float),
            np.asarray(target.region.high, float))


def _stream(name) -> tuple:
    """The extra seed entries of placement `name` (none for the pour target,
    so its positions are those the shipped policies were trained on)."""
    if name is None:
        return ()
    return (int.from_bytes(name.encode()[:8].ljust(8, b"\0"), "little") % (2**31),)


def condition_positions(scenario, num: int, *, seed_offset: int = 0, name: str | None = None
                        ) -> list[tuple]:
    """`num` placements (x, y, yaw_deg) of the placement `name` (None: the pour
    target) over its region.

    A grid of about sqrt(num) x sqrt(num) cells (more columns along the
    longer side), one uniform draw inside each cell, cells taken in a seeded
    random order; seed = (scenario.random_seed, seed_offset, 5[, name's
    stream]). GPS trains on them; evaluation draws its own
    (`heldout_positions`).
    """
    fixed, low, high = _target_region(scenario, num, name)
    if fixed is not None:
        return fixed
    rng = np.random.default_rng([int(scenario.random_seed), int(seed_offset), 5, *_stream(name)])
    span = high[:2] - low[:2]
    rows = max(1, int(np.floor(np.sqrt(num * span[0] / max(span[1], 1e-9)))))
    cols = int(np.ceil(num / rows))
    cells = [(i, j) for i in range(rows) for j in range(cols)]
    order = rng.permutation(len(cells))[:num]
    out = []
    for c in order:
        i, j = cells[c]
        u = rng.uniform(size=3)
        x = low[0] + (i + u[0]) / rows * span[0]
        y = low[1] + (j + u[1]) / cols * span[1]
        yaw = low[2] + u[2] * (high[2] - low[2])
        out.append((float(x), float(y), float(yaw)))
    return out


#: Third entry of the held-out positions' seed (the training grid uses 5).
HELDOUT_STREAM = 17
#: Third entry of the TEST split's positions' seed. The paper table alone
#: evaluates on it (`objattn evaluate --split test`); every design choice and
#: every tuning run uses the held-out split (HELDOUT_STREAM) or the training
#: grid, so the table reports placements nothing was chosen on.
TEST_STREAM = 29
#: The evaluation splits: name -> the third entry of the positions' seed.
SPLITS = {"heldout": HELDOUT_STREAM, "test": TEST_STREAM}


def split_stream(split: str) -> int:
    """The seed stream of evaluation split `split` (ValueError naming it)."""
    if split not in SPLITS:
        raise ValueError(f"--split {split!r} must be one of {', '.join(SPLITS)}")
    return SPLITS[split]


def heldout_positions(scenario, num: int, *, name: str | None = None,
                      split: str = "heldout") -> list[tuple]:
    """`num` evaluation placements (x, y, yaw_deg) of the placement `name`
    (None: the pour target), each drawn independently and uniformly over its
    whole region (x, y and yaw) from their own seed (scenario.random_seed,
    the split's stream (SPLITS)[, name's stream]). Unlike the training grid, nothing ties
    them to its cells: some fall near a training position, some between or
    beyond them (evaluate reports the distance to the nearest one)."""
    fixed, low, high = _target_region(scenario, num, name)
    if fixed is not None:
        return fixed
    rng = np.random.default_rng([int(scenario.random_seed), split_stream(split), *_stream(name)])
    draws = low + rng.uniform(size=(int(num), 3)) * (high - low)
    return [tuple(float(v) for v in row) for row in draws]


def fix_placements(scenario, poses: dict):
    """A copy of the scenario with each named placement fixed at its (x, y,
    yaw_deg) in `poses` (its region removed)."""
    out = copy.deepcopy(scenario)
    by_name = {p.name: p for p in out.objects}
    for name, xy_yaw in poses.items():
        if name not in by_name:
            raise ValueError(f"no object named {name!r} in the scenario")
        by_name[name].region = None
        by_name[name].xy_yaw = [float(v) for v in xy_yaw]
    return out


def nearest_distance_m(spot, positions) -> float | None:
    """Distance in the table plane from `spot` to the nearest of `positions` [m]."""
    if not positions:
        return None
    xy = np.asarray(positions, float)[:, :2]
    return float(np.linalg.norm(xy - np.asarray(spot, float)[:2], axis=1).min())


def condition_scenario(scenario, xy_yaw_deg, *, mug_variant: str | None = None,
                       num_almonds: int | None = None, scale: float | None = None):
    """The scenario with the target fixed at (x, y, yaw_deg) (and, if given,
    another mug preset or uniform scale, for a mug target, or almond count)."""
    from drake_objattn.world import shapes

    out = copy.deepcopy(scenario)
    mug = target_container(out)
    mug.region = None
    mug.xy_yaw = [float(v) for v in xy_yaw_deg]
    if scale is not None:
        if mug.kind != "mug":
            raise ValueError(f"the target {mug.name!r} is a {mug.kind}, not a mug: only a "
                             f"procedural mug can be scaled here (a mesh has mesh.scale)")
        mug.scale = float(scale)
    if mug_variant is not None:
        if mug.kind != "mug":
            raise ValueError(f"the target {mug.name!r} is a {mug.kind}, not a mug: mug preset "
                             f"{mug_variant!r} cannot replace it")
        if mug_variant not in shapes.MUG_PRESETS:
            raise ValueError(f"unknown mug {mug_variant!r}; choose from "
                             f"{', '.join(shapes.MUG_PRESETS)}")
        mug.variant = mug_variant
        mug.variant_choices = []
    if num_almonds is not None:
        out.held.num_almonds = int(num_almonds)
    return out
