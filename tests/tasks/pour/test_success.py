"""The almond count behind the paper's pouring success check."""

import numpy as np
from pydrake.math import RigidTransform

from drake_objattn.diagram import MakeObjAttnDiagram
from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.pour.success import count_almonds

from conftest import DIAGRAMS


def test_almonds_are_counted_where_they_are():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    station = MakeObjAttnDiagram(scenario)
    plant, world = station.plant, station.world
    context = plant.CreateDefaultContext()
    r = scenario.held.almond_radius
    start = count_almonds(plant, context, world, mug_name="mug", almond_radius=r)
    assert (start.in_bottle, start.in_mug, start.spilled) == (8, 0, 0) and not start.success
    X_WM = world.objects["mug"].X_WO
    almonds = world.almonds
    for i, body in enumerate(almonds[:3]):  # three on the mug's floor
        plant.SetFreeBodyPose(context, body, X_WM @ RigidTransform([0.01 * (i - 1), 0, 0.012]))
    for i, body in enumerate(almonds[3:5]):  # two on the table beside it
        plant.SetFreeBodyPose(context, body, X_WM @ RigidTransform([0.15, 0.03 * i, 0.0]))
    count = count_almonds(plant, context, world, mug_name="mug", almond_radius=r)
    assert (count.in_mug, count.spilled, count.in_bottle) == (3, 2, 3)
    assert count.success and count.as_dict()["success"] is True
    plant.SetFreeBodyPose(context, almonds[5], X_WM @ RigidTransform([-0.2, 0, 0]))
    plant.SetFreeBodyPose(context, almonds[6], X_WM @ RigidTransform([0.0, -0.2, 0]))
    count = count_almonds(plant, context, world, mug_name="mug", almond_radius=r)
    assert (count.in_mug, count.spilled) == (3, 4) and not count.success
    np.testing.assert_equal(count.in_bottle, 1)
