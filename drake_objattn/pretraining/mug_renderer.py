"""MugRenderer: head camera frames of one world with its target mug moved
between renders (the raw-pixel baseline's pretraining images,
pretraining/pretrain_raw_pixels.py)."""

from __future__ import annotations

import numpy as np


class MugRenderer:
    """One world of the scenario (no almonds) whose target mug is moved to
    any (x, y, yaw) before rendering the head camera, the arm at its start
    pose (the first frame of the pour)."""

    def __init__(self, scenario):
        from drake_objattn.diagram import MakeObjAttnDiagram
        from drake_objattn.tasks.pour.conditions import condition_scenario, target_container

        target = target_container(scenario)
        low = np.asarray(target.region.low if target.region is not None else target.xy_yaw, float)
        self.scenario = condition_scenario(scenario, tuple(low), num_almonds=0)
        self.station = MakeObjAttnDiagram(self.scenario)
        self.context = self.station.diagram.CreateDefaultContext()
        self.plant_context = self.station.plant.GetMyMutableContextFromRoot(self.context)
        placed = self.station.world.objects[target.name]
        self.body, self.z = placed.body, float(placed.X_WO.translation()[2])

    def render(self, x: float, y: float, yaw_deg: float) -> np.ndarray:
        """(H, W, 3) uint8 head camera frame with the mug at (x, y, yaw)."""
        from pydrake.math import RigidTransform, RollPitchYaw

        from drake_objattn.simulate import render_now

        X = RigidTransform(RollPitchYaw(0.0, 0.0, np.deg2rad(yaw_deg)), [x, y, self.z])
        self.station.plant.SetFreeBodyPose(self.plant_context, self.body, X)
        rgb, _ = render_now(self.station, self.context)
        return rgb
