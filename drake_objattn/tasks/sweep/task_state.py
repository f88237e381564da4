"""The sweep's GPS task state: what the local controllers see at training
time (ground truth; the policy never does).

    x = (q (7), v (7), orange centre p_o (3), its velocity v_o (3),
         dustpan (x, y, yaw) (3))                              23 entries

The orange's centre is half its height over its body origin (the base; a
rolling orange turns that point around the centre, the centre itself is
what rolls along), its velocity that point's. `read_task_state` reads x from
a plant context; systems/sweep_task_state.py is the LeafSystem that does it
inside a diagram, ObjectContactWorld (tasks/sweep/object_sampler.py) the
stepped world that does it between control periods.
"""

from __future__ import annotations

import numpy as np

#: Entries of x: the arm's (q, v), then the objects'.
ARM = slice(0, 14)
ORANGE_P = slice(14, 17)
ORANGE_V = slice(17, 20)
DUSTPAN = slice(20, 23)
OBJECTS = slice(14, 23)
NUM_STATES = 23


class TaskStateReader:
    """x of a sweep world's plant context (`read`); holds the bodies and
    the orange's centre offset of one world (diagram.AddObjAttnWorld's
    parts.world)."""

    def __init__(self, plant, world, scenario):
        from drake_objattn.tasks.sweep.success import fruit_centre_offset, sweep_objects

        fruit, pan = sweep_objects(scenario)
        self.plant, self.arm = plant, world.pr2.arm_instance
        self.fruit_body = world.objects[fruit].body
        self.pan_body = world.objects[pan].body
        self.lift = fruit_centre_offset(world, fruit)

    def read(self, plant_context) -> np.ndarray:
        plant = self.plant
        x = np.zeros(NUM_STATES)
        x[ARM] = plant.GetPositionsAndVelocities(plant_context, self.arm)
        X_WF = plant.EvalBodyPoseInWorld(plant_context, self.fruit_body)
        V_WF = plant.EvalBodySpatialVelocityInWorld(plant_context, self.fruit_body)
        r = X_WF.rotation().multiply(np.array([0.0, 0.0, self.lift]))
        x[ORANGE_P] = X_WF.translation() + r
        x[ORANGE_V] = V_WF.translational() + np.cross(V_WF.rotational(), r)
        X_WD = plant.EvalBodyPoseInWorld(plant_context, self.pan_body)
        R = X_WD.rotation().matrix()
        x[DUSTPAN] = [*X_WD.translation()[:2], np.arctan2(R[1, 0], R[0, 0])]
        return x
