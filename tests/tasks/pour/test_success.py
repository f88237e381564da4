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


def test_a_scaled_mug_counts_almonds_in_its_own_larger_cavity():
    """An almond 1.2 cm over brown's rim height, on the axis: out of the
    preset mug (the cavity ends 1 cm over the rim), in the same mug scaled
    1.3 (rim 12.35 cm); an almond at 4.5 cm from the axis is out of the
    preset's 3.5 cm inner radius and in the scaled one's 4.55 cm."""
    from drake_objattn.tasks.pour.conditions import condition_scenario

    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    spot = (0.66, -0.2, 90.0)
    r = scenario.held.almond_radius
    counts = {}
    for scale in (None, 1.3):
        station = MakeObjAttnDiagram(condition_scenario(scenario, spot, scale=scale))
        plant, world = station.plant, station.world
        assert world.objects["mug"].scale == (scale or 1.0)
        context = plant.CreateDefaultContext()
        X_WM = world.objects["mug"].X_WO
        plant.SetFreeBodyPose(context, world.almonds[0],
                              X_WM @ RigidTransform([0.0, 0.0, 0.095 + 0.012 - r]))
        plant.SetFreeBodyPose(context, world.almonds[1],
                              X_WM @ RigidTransform([0.0, 0.045, 0.03 - r]))
        counts[scale] = count_almonds(plant, context, world, mug_name="mug", almond_radius=r)
    assert (counts[None].in_mug, counts[None].spilled) == (0, 2)
    assert (counts[1.3].in_mug, counts[1.3].spilled) == (2, 0)


def test_almonds_in_the_distractor_mug_are_counted_and_spilled():
    scenario = load_scenario(filename=DIAGRAMS / "pour_distractor.yaml")
    station = MakeObjAttnDiagram(scenario)
    plant, world = station.plant, station.world
    context = plant.CreateDefaultContext()
    r = scenario.held.almond_radius
    start = count_almonds(plant, context, world, mug_name="mug", almond_radius=r)
    assert start.in_others == {"distractor_mug": 0} and start.received("mug") is None
    X_WM, X_WD = world.objects["mug"].X_WO, world.objects["distractor_mug"].X_WO
    almonds = world.almonds
    for i, body in enumerate(almonds[:3]):  # three in the distractor
        plant.SetFreeBodyPose(context, body, X_WD @ RigidTransform([0.01 * (i - 1), 0, 0.012]))
    for i, body in enumerate(almonds[3:5]):  # two in the target
        plant.SetFreeBodyPose(context, body, X_WM @ RigidTransform([0.01 * i, 0, 0.012]))
    count = count_almonds(plant, context, world, mug_name="mug", almond_radius=r)
    assert (count.in_mug, count.in_distractor, count.spilled, count.in_bottle) == (2, 3, 3, 3)
    assert not count.success and not count.correct_mug  # the distractor's count as spilled
    assert count.received("mug") == "distractor_mug"
    row = count.as_dict()
    assert row["in_others"] == {"distractor_mug": 3} and row["correct_mug"] is False
    for i, body in enumerate(almonds[5:8]):  # three more in the target: 5 vs 3
        plant.SetFreeBodyPose(context, body, X_WM @ RigidTransform([-0.01 * i, 0.01, 0.012]))
    count = count_almonds(plant, context, world, mug_name="mug", almond_radius=r)
    assert (count.in_mug, count.in_distractor, count.spilled) == (5, 3, 3)
    assert count.success and count.correct_mug and count.received("mug") == "mug"


def test_success_cell_with_a_distractor():
    from drake_objattn.tasks.success_cells import success_cell, wilson_interval

    rows = [dict(success=True, in_mug=6, spilled=1, in_bottle=1, in_others={"d": 0},
                 in_distractor=0, correct_mug=True, received="mug"),
            dict(success=False, in_mug=0, spilled=7, in_bottle=1, in_others={"d": 6},
                 in_distractor=6, correct_mug=False, received="d"),
            dict(success=False, in_mug=0, spilled=8, in_bottle=0, in_others={"d": 0},
                 in_distractor=0, correct_mug=False, received=None)]
    cell = success_cell(rows)
    assert (cell["k"], cell["n"]) == (1, 3)
    assert cell["correct_mug"] == {"k": 1, "n": 3, "ci95": wilson_interval(1, 3)}
    assert cell["received"] == {"d": 1, "mug": 1, "none": 1}
    assert cell["in_distractor_mean"] == 2.0 and cell["in_others_mean"] == {"d": 2.0}
    assert "correct_mug" not in success_cell([dict(success=True, in_mug=6, spilled=1,
                                                   in_bottle=1)])
