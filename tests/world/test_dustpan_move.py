"""The moving dustpan (scenario dustpan_move): the seeded draw, the hand's
path, the DustpanMover's port contract, and the pan really moving in a
rollout of the sweep's world."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from conftest import DIAGRAMS
from drake_objattn.scenario import load_scenario
from drake_objattn.world.dustpan_move import HOLD_AFTER_S, draw_dustpan_move


@pytest.fixture(scope="module")
def moving():
    return load_scenario(filename=DIAGRAMS / "sweep_moving_dustpan.yaml")


def _layout(scenario, k):
    from drake_objattn.tasks.sweep.conditions import heldout_poses, sweep_scenario

    return sweep_scenario(scenario, heldout_poses(scenario, k + 1)[k])


def test_each_layout_draws_its_own_move_within_the_ranges_and_the_same_one_again(moving):
    move = moving.dustpan_move
    plans = [draw_dustpan_move(move, moving.random_seed, (0.8 + 0.001 * k, -0.1, 180.0))
             for k in range(40)]
    again = draw_dustpan_move(move, moving.random_seed, (0.8, -0.1, 180.0))
    assert again == plans[0]
    assert len({p.t0 for p in plans}) == 40  # a layout of its own, a move of its own
    for p in plans:
        assert 0.05 <= p.distance <= 0.10 and 0.0 <= p.t0 <= 2.5 and p.duration == 0.5
    headings = np.array([p.direction_rad for p in plans])
    assert headings.min() < -1.5 and headings.max() > 1.5  # the whole circle is drawn from
    other_seed = draw_dustpan_move(move, moving.random_seed + 1, (0.8, -0.1, 180.0))
    assert other_seed.t0 != plans[0].t0


def test_the_hand_path_starts_and_ends_at_rest(moving):
    plan = draw_dustpan_move(moving.dustpan_move, 3, (0.83, -0.1, 180.0))
    p0, v0, _ = plan.reference(plan.t0)
    p1, v1, a1 = plan.reference(plan.t0 + plan.duration)
    np.testing.assert_allclose(p0, plan.start_xy, atol=1e-12)
    np.testing.assert_allclose(p1, plan.end_xy, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(p1 - p0), plan.distance, rtol=1e-9)
    np.testing.assert_allclose(np.r_[v0, v1, a1], np.zeros(6), atol=1e-9)
    assert not plan.active(plan.t0 - 1e-3) and plan.active(plan.t0 + plan.duration)
    assert not plan.active(plan.t0 + plan.duration + HOLD_AFTER_S + 1e-3)


def _world(scenario):
    from drake_objattn.diagram import AddObjAttnWorld

    builder = DiagramBuilder()
    parts = AddObjAttnWorld(builder, scenario, camera=False)
    builder.ExportInput(parts.actuation_input, "pr2.actuation")
    return builder.Build(), parts


def test_mover_ports_and_no_force_outside_the_move(moving):
    diagram, parts = _world(_layout(moving, 200))
    mover = diagram.GetSubsystemByName("dustpan_mover")
    assert mover.get_plant_state_input_port().get_name() == "plant_state"
    assert mover.get_applied_spatial_force_output_port().get_name() == "applied_spatial_force"
    assert mover.HasDirectFeedthrough(0, 0)
    context = diagram.CreateDefaultContext()
    plan = parts.dustpan_move
    sub = mover.GetMyContextFromRoot(context)
    for t, active in ((plan.t0 - 0.01, False), (plan.t0 + 0.2, True), (plan.t0 + 2.0, False)):
        context.SetTime(max(t, 0.0))
        forces = mover.get_applied_spatial_force_output_port().Eval(sub)
        assert len(forces) == int(active and t >= 0.0)


def test_a_static_scenario_has_no_mover():
    diagram, parts = _world(_layout(load_scenario(filename=DIAGRAMS / "sweep.yaml"), 200))
    assert parts.dustpan_move is None and not diagram.HasSubsystemNamed("dustpan_mover")


@pytest.mark.parametrize("k", [200, 201])
def test_the_dustpan_moves_in_a_rollout_as_drawn_and_the_outcome_says_so(moving, k):
    """The world of the sweep (the arm idle): the pan stays put until t0,
    ends within 3 mm of the drawn end, in the drawn heading, with its yaw
    kept, and the sweep's outcome reports how far it moved."""
    from drake_objattn.tasks.sweep.success import sweep_outcome

    diagram, parts = _world(_layout(moving, k))
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.get_input_port(0).FixValue(context, np.zeros(7))
    plant, pan = parts.plant, parts.world.objects["dustpan"].body
    plant_context = plant.GetMyContextFromRoot(context)
    plan = parts.dustpan_move
    start = parts.world.objects["dustpan"].X_WO
    simulator.AdvanceTo(max(plan.t0 - 0.02, 0.0))
    X = plant.EvalBodyPoseInWorld(plant_context, pan)
    np.testing.assert_allclose(X.translation()[:2], start.translation()[:2], atol=5e-4)
    simulator.AdvanceTo(5.0)
    X = plant.EvalBodyPoseInWorld(plant_context, pan)
    moved = X.translation()[:2] - start.translation()[:2]
    np.testing.assert_allclose(moved, plan.displacement, atol=3e-3)
    assert np.linalg.norm(moved) > 0.045
    np.testing.assert_allclose(X.rotation().matrix(), start.rotation().matrix(), atol=0.02)
    out = sweep_outcome(plant, plant_context, parts.world, fruit="orange", dustpan="dustpan")
    assert out.as_dict()["pan_moved_m"] == pytest.approx(np.linalg.norm(moved), abs=1e-4)
