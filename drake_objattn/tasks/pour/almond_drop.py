"""Almonds dropped onto a pour target with no robot acting: a cheap check of
a target's collision geometry and cavity count (success.in_target_cavity).

The scene is the scenario's own world (add_world: table, PR2 at rest,
objects) plus free almonds released at given points of the target's frame;
after `duration` seconds each almond is in the target's cavity or not.
tests/world/test_container.py compares a preset mug with the same mug
exported as a container mesh; benchmarks/mesh_vs_preset_mug.py does so over
many random drops.
"""

from __future__ import annotations

import numpy as np


def drop_almonds(scenario, *, target: str, drops_M, duration: float = 1.0,
                 almond_radius: float = 0.006, almond_mass: float = 0.0012) -> dict:
    """Releases one almond (sphere centre) at each row of `drops_M` (N, 3),
    in the frame of object `target` at its start pose, simulates, and returns
    {"in_cavity": (N,) bools, "p_M": final centres in the target's frame,
    "target_shift": how far the target moved [m]}."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from drake_objattn.tasks.pour.success import in_target_cavity
    from drake_objattn.world import shapes
    from drake_objattn.world.objects import add_procedural_body
    from drake_objattn.world.scene import add_world

    drops_M = np.atleast_2d(np.asarray(drops_M, dtype=float))
    if drops_M.shape[1] != 3:
        raise ValueError(f"drops_M has shape {drops_M.shape}; it needs (N, 3)")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, scenario.plant_time_step)
    world = add_world(plant, scenario)
    if target not in world.objects:
        raise ValueError(f"target {target!r} is not an object of the scenario "
                         f"({sorted(world.objects)})")
    almonds = [add_procedural_body(
        plant, shapes.make_almond(radius=almond_radius, mass=almond_mass, name=f"drop{i}"),
        instance_name=f"dropped_almond{i}") for i in range(len(drops_M))]
    plant.Finalize()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    placed = world.objects[target]
    X_WM0 = placed.X_WO
    for body, p_M in zip(almonds, drops_M):
        # Body origin = sphere bottom.
        plant.SetFreeBodyPose(plant_context, body,
                              RigidTransform(X_WM0 @ p_M - [0.0, 0.0, almond_radius]))
    simulator.AdvanceTo(float(duration))
    X_WM = plant.EvalBodyPoseInWorld(plant_context, placed.body)
    p_W = np.array([plant.EvalBodyPoseInWorld(plant_context, b).translation() for b in almonds])
    p_M = (X_WM.inverse().multiply((p_W + [0.0, 0.0, almond_radius]).T)).T
    return {"in_cavity": in_target_cavity(placed, p_M), "p_M": p_M,
            "target_shift": float(np.linalg.norm(X_WM.translation() - X_WM0.translation()))}
