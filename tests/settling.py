"""Test helper: a scene's plant alone, left to settle (tests/world)."""

import numpy as np


def settle(scenario, duration=0.5):
    """The scenario's plant alone, simulated for `duration`: ({name: (lowest
    collision point z above the table top, displacement, speed)} of every
    mesh object (their collision shapes are Convex), the World)."""
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from drake_objattn.world.scene import add_world

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, scenario.plant_time_step)
    world = add_world(plant, scenario)
    plant.Finalize()
    simulator = Simulator(builder.Build())
    context = plant.GetMyContextFromRoot(simulator.get_context())
    simulator.AdvanceTo(duration)
    inspector = scene_graph.model_inspector()
    out = {}
    for name, placed in world.objects.items():
        if placed.kind != "mesh":
            continue
        X_WB = plant.EvalBodyPoseInWorld(context, placed.body)
        lowest = np.inf
        for geometry in plant.GetCollisionGeometriesForBody(placed.body):
            hull = inspector.GetShape(geometry).GetConvexHull()
            p_B = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
            lowest = min(lowest, float((X_WB.multiply(p_B.T))[2].min()))
        speed = np.linalg.norm(plant.EvalBodySpatialVelocityInWorld(context, placed.body)
                               .translational())
        shift = np.linalg.norm(X_WB.translation() - placed.X_WO.translation())
        out[name] = (lowest - world.table_top_z, shift, speed)
    return out, world
