"""The sweep's GPS nominal keeps the arm off the table (tasks/table_clearance.py)."""

import copy

import numpy as np
import pytest

from conftest import DIAGRAMS
from drake_objattn.scenario import load_scenario

#: A training layout (orange x, y, yaw; dustpan x, y, yaw) of the 16-layout
#: set whose plan without the clearance runs the arm 3 mm into the table's
#: near edge. (The layout this test used before, 8-10 mm in, where GPS's
#: TVLQR pressed the forearm on the table at 184 N, has no cleared nominal
#: since the plan's IK is pulled toward SWEEP_POSTURE: its trajectory
#: optimisation finds no path.)
INTO_THE_TABLE = (0.63, -0.141, -53.633, 0.839, -0.015, 191.319)


@pytest.fixture(scope="module")
def scenario():
    """The sweep's scene with the PR2's default spine (0.15 m), where the
    layouts below were found: diagrams/sweep.yaml raises it to 0.22, where
    the plan of every one of its first 48 held-out layouts clears the table
    (test_the_raised_spine_plans_the_layouts_the_default_one_cannot)."""
    return load_scenario(filename=DIAGRAMS / "sweep_demos.yaml")


@pytest.fixture(scope="module")
def clearance(scenario):
    from drake_objattn.tasks.table_clearance import TableClearance

    return TableClearance(scenario)


def test_the_start_pose_is_clear_and_an_arm_in_the_table_is_not(scenario, clearance):
    q0 = np.asarray(scenario.pr2.right_arm_q0, float)
    assert clearance.distance(q0) > clearance.bound
    assert clearance.constraint.CheckSatisfied(q0)
    # The shoulder lifted down (its +) until the arm meets the table.
    q = q0.copy()
    distances = []
    for lift in np.linspace(q0[1], 1.25, 12):
        q[1] = lift
        distances.append(clearance.distance(q))
    assert min(distances) < 0.0
    q[1] = float(np.linspace(q0[1], 1.25, 12)[int(np.argmin(distances))])
    assert not clearance.constraint.CheckSatisfied(q)


def test_a_cleared_plan_keeps_the_arm_off_the_table_all_along(scenario, clearance):
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.pour.nominal import nominal_trajectory
    from drake_objattn.tasks.sweep.conditions import sweep_scenario
    from drake_objattn.tasks.sweep.kinematics import BrushKinematics

    cond = sweep_scenario(scenario, {"orange": INTO_THE_TABLE[:3], "dustpan": INTO_THE_TABLE[3:]})
    world = MakeObjAttnDiagram(cond).world
    arm = BrushKinematics(scenario).plant
    plain = nominal_trajectory(plan_for(cond, world), arm)
    cleared_plan = plan_for(cond, world, clear_table=True)
    cleared = nominal_trajectory(cleared_plan, arm)
    assert len(cleared_plan.path_constraints) == 1
    path = [clearance.distance(x[:7]) for x in plain.x]
    assert min(path) < 0.0  # the defect the clearance removes
    path = [clearance.distance(x[:7]) for x in cleared.x]
    assert min(path) > clearance.bound - 0.0015  # 100 steps; imposed at 41 points
    # Still the same sweep: the brush's front edge at the push's start and end.
    kin = BrushKinematics(scenario)
    for t in (55, 88):
        a, b = (kin.mouth_and_axis(n.x[t, :7])[0] for n in (plain, cleared))
        assert np.linalg.norm(a - b) < 0.01


def test_a_cleared_keyframe_the_first_guess_misses_is_found_by_the_restarts(scenario, clearance,
                                                                           monkeypatch):
    """Held-out layout 28: from its one guess the IK misses the cleared push;
    the seeded restarts find it, the same q on every call, and it is clear."""
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.planning import PlanningError
    from drake_objattn.tasks.sweep import expert
    from drake_objattn.tasks.sweep.conditions import heldout_poses, sweep_scenario

    cond = sweep_scenario(scenario, heldout_poses(scenario, 29)[28])
    world = MakeObjAttnDiagram(cond).world
    first, again = (plan_for(cond, world, clear_table=True) for _ in range(2))
    np.testing.assert_array_equal(first.q_knots, again.q_knots)
    assert all(clearance.distance(q) > clearance.bound - 1e-4 for q in first.q_knots)
    monkeypatch.setattr(expert, "CLEARED_IK_RESTARTS", 0)
    with pytest.raises(PlanningError, match="sweep push"):
        plan_for(cond, world, clear_table=True)


@pytest.mark.parametrize("layout", [6, 11])
def test_the_raised_spine_plans_the_layouts_the_default_one_cannot(scenario, layout):
    """Held-out layouts 6 (a push from the far left: the brush's start at
    y ~ +0.12) and 11 (an orange near the body: the approach at x ~ 0.39)
    have no cleared plan with the spine at 0.15 m; sweep.yaml's 0.22 plans
    them, and the plan is clear of the table."""
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.planning import PlanningError
    from drake_objattn.tasks.sweep.conditions import heldout_poses, sweep_scenario
    from drake_objattn.tasks.table_clearance import TableClearance

    # The demonstrations' scene with sweep.yaml's spine and nothing else
    # changed (sweep.yaml's own regions are wider), so the same layout.
    raised = copy.deepcopy(scenario)
    raised.pr2.torso_lift = load_scenario(filename=DIAGRAMS / "sweep.yaml").pr2.torso_lift
    assert raised.pr2.torso_lift > scenario.pr2.torso_lift
    poses = heldout_poses(scenario, layout + 1)[layout]
    cond = sweep_scenario(scenario, poses)
    with pytest.raises(PlanningError, match="sweep (start|approach)"):
        plan_for(cond, MakeObjAttnDiagram(cond).world, clear_table=True)
    cond = sweep_scenario(raised, poses)
    plan = plan_for(cond, MakeObjAttnDiagram(cond).world, clear_table=True)
    clearance = TableClearance(raised)
    assert all(clearance.distance(q) > clearance.bound - 1e-4 for q in plan.q_knots)
