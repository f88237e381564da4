"""Closed-loop diagrams built once per worker process and reused across rollouts.

A rollout at another placement of the same scenario needs no new diagram:
the target objects are free bodies, so a fresh default Context of the
diagram built for an earlier placement, with the targets moved to their new
poses, is the state the diagram built around them starts from (every
system's state lives in the Context: the latches of the proposer, f(o) and
the attention, the camera sampler's image, the policy's held torque; the
Python systems keep only their settings). Building costs the plant and its
geometry, the renderer, the arm models of RobotFeatures and the
counterbalance: a few tenths of a second of every rollout
(benchmarks/evaluate_throughput.py).

A diagram is reused only where moving the targets gives the world built
around them (envs/layouts.Layouts.movable: no other object drawn from a
region, no clutter, no welded target); a rollout with a Meshcat (a replay)
builds its own. `tests/tasks/test_built_loops.py` checks that a reused
diagram ends in the same state, bit for bit, as one built for the
placement, also after another placement ran on it first.
"""

from __future__ import annotations

import copy
import dataclasses
from collections import OrderedDict

#: Diagrams kept per process (least recently used dropped): the jobs of an
#: evaluation come mug by mug, so two cover a worker moving to the next mug.
MAX_KEPT = 2

_KEPT: OrderedDict = OrderedDict()  # reuse key -> ClosedLoop


def clear() -> None:
    """Drops every kept diagram of this process."""
    _KEPT.clear()


def kept() -> int:
    """How many diagrams this process keeps."""
    return len(_KEPT)


def _targets(scenario):
    from drake_objattn.envs.layouts import Layouts

    layouts = Layouts(scenario)
    if not layouts.movable:
        return layouts, None
    by_name = {p.name: p for p in scenario.objects}
    if any(by_name[n].region is not None or by_name[n].xy_yaw is None for n in layouts.names):
        return layouts, None  # a target still drawn from its region: not one placement
    return layouts, {n: tuple(float(v) for v in by_name[n].xy_yaw) for n in layouts.names}


def reuse_key(scenario, *, models: tuple, hold_below) -> tuple | None:
    """What a diagram is built from, but for the targets' poses (None: this
    scenario's diagram cannot be reused across placements). `models`: the
    loaded policy, attention and perception objects (kept alive by the
    diagram's systems, so their ids stay theirs)."""
    layouts, layout = _targets(scenario)
    if layout is None:
        return None
    blank = copy.deepcopy(scenario)
    for placement in blank.objects:
        if placement.name in layout:
            placement.xy_yaw = None
    return (repr(blank), tuple(id(m) for m in models), hold_below)


def _moved_station(station, scenario, layouts, layout):
    """The station of the kept diagram with its world's and scenario's
    targets at `layout` (what a rollout reads to judge the outcome)."""
    poses = layouts.poses(layout, station.world)
    objects = {name: (dataclasses.replace(obj, X_WO=poses[name]) if name in poses else obj)
               for name, obj in station.world.objects.items()}
    world = dataclasses.replace(station.world, objects=objects)
    return dataclasses.replace(station, world=world, scenario=scenario), poses


def closed_loop_and_context(scenario, *, policy, attention_model, perception,
                            hold_below=None, reuse: bool = True):
    """(loop, station, context): the closed loop of `scenario` (a kept one
    when `reuse` and one was built for another placement of it) and a fresh
    default Context with the targets at the scenario's placement. `station`
    is the loop's, with the world's target poses those of this placement."""
    from drake_objattn.closed_loop import MakeClosedLoopDiagram

    key = (reuse_key(scenario, models=(policy, attention_model, perception),
                     hold_below=hold_below) if reuse else None)
    loop = _KEPT.get(key) if key is not None else None
    if loop is None:
        loop = MakeClosedLoopDiagram(scenario, perception=perception,
                                     attention_model=attention_model, policy=policy,
                                     hold_below=hold_below)
        if key is not None:
            _KEPT[key] = loop
            while len(_KEPT) > MAX_KEPT:
                _KEPT.popitem(last=False)
    elif key is not None:
        _KEPT.move_to_end(key)
    context = loop.diagram.CreateDefaultContext()
    if key is None:
        return loop, loop.station, context
    layouts, layout = _targets(scenario)
    station, poses = _moved_station(loop.station, scenario, layouts, layout)
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    for name, X_WO in poses.items():
        station.plant.SetFreeBodyPose(plant_context, station.world.objects[name].body, X_WO)
    return loop, station, context
