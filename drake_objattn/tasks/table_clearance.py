"""Keeps the arm off the table in a plan: Drake's minimum-distance constraint.

The experts' keyframes come from InverseKinematics on a geometry-free arm
model, and GPS's nominal from KinematicTrajectoryOptimization through them,
so nothing stops the upper arm or the forearm from passing through the
table's near edge on the way down to a sweep. On the arm-only plant GPS
linearises, that costs nothing; in the world it presses the arm into the
table. (GPS's initial TVLQR controllers, 16 sweep layouts: 5 touched the
table, the upper arm at up to 89 N for 2.5 s, the forearm at up to 195 N.)

`TableClearance` is a planning plant with SceneGraph: the PR2 (the arm's
collision boxes, world/pr2.py) and the table's box, nothing else (no held
object: the brush is meant to ride 12 mm over the table). Its
`constraint` is a MinimumDistanceLowerBoundConstraint on the arm's 7 joint
angles, usable in InverseKinematics (planning.solve_arm_ik's `constraints`)
and along a KinematicTrajectoryOptimization path (the plan's
`path_constraints`), whose plant has the same 7 positions.
"""

from __future__ import annotations

import numpy as np

#: The least distance [m] between the arm's collision boxes and the table.
#: The boxes bound the PR2's meshes, so this is on top of their own margin.
ARM_TABLE_CLEARANCE = 0.01
#: Where the constraint starts to see a pair [m past the bound].
INFLUENCE = 0.05


class TableClearance:
    """The arm-table distance of a scenario's PR2 and table (see the module
    docstring); `constraint` binds q (7,) to keep it >= `bound`."""

    def __init__(self, scenario, *, bound: float = ARM_TABLE_CLEARANCE):
        from pydrake.geometry import Box
        from pydrake.math import RigidTransform
        from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
        from pydrake.systems.framework import DiagramBuilder

        from drake_objattn.world.pr2 import add_pr2, filter_collisions_within

        if not bound > 0:
            raise ValueError(f"bound={bound!r} must be > 0")
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        pr2 = add_pr2(plant, scenario.pr2)
        table = scenario.table
        X_WT = RigidTransform([table.center_xy[0], table.center_xy[1],
                               table.top_height - table.thickness / 2])
        plant.RegisterCollisionGeometry(plant.world_body(), X_WT,
                                        Box(table.size_xy[0], table.size_xy[1], table.thickness),
                                        "table_collision", CoulombFriction(0.5, 0.5))
        plant.Finalize()
        filter_collisions_within(plant, scene_graph, pr2.collision_bodies)
        self.plant, self.bound = plant, float(bound)
        self._diagram = builder.Build()
        self._context = self._diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self._context)
        if plant.num_positions() != 7:
            raise ValueError(f"the planning plant has {plant.num_positions()} positions, "
                             "not the arm's 7")
        self.constraint = MinimumDistanceLowerBoundConstraint(
            plant, self.bound, self.plant_context, influence_distance_offset=INFLUENCE)

    def distance(self, q) -> float:
        """The least signed distance [m] between the arm and the table at q
        (inf when they are further apart than the bound plus the influence)."""
        self.plant.SetPositions(self.plant_context, np.asarray(q, float))
        query = self.plant.get_geometry_query_input_port().Eval(self.plant_context)
        pairs = query.ComputeSignedDistancePairwiseClosestPoints(self.bound + INFLUENCE)
        return min((p.distance for p in pairs), default=float("inf"))
