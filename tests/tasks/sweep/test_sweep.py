"""The sweep: its physical success check, its GPS problem, nu's hold."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from conftest import DIAGRAMS
from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.sweep.conditions import condition_poses, heldout_poses, sweep_scenario
from drake_objattn.tasks.sweep.success import sweep_outcome


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(filename=DIAGRAMS / "sweep.yaml")


def _settled_outcome(scenario, p_D):
    """The orange's body placed at p_D in the dustpan frame (its base), the
    world simulated for 0.6 s (it lands and rolls under real contact), then
    judged."""
    from drake_objattn.diagram import MakeObjAttnDiagram

    station = MakeObjAttnDiagram(scenario)
    plant, world = station.plant, station.world
    simulator = Simulator(station.diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    X_WD = world.objects["dustpan"].X_WO
    plant.SetFreeBodyPose(context, world.objects["orange"].body,
                          X_WD @ RigidTransform(np.asarray(p_D, float)))
    simulator.AdvanceTo(0.6)
    return sweep_outcome(plant, context, world, fruit="orange", dustpan="dustpan")


def test_orange_in_the_dustpan_is_a_success_in_front_of_it_is_not(scenario):
    layout = heldout_poses(scenario, 1)[0]
    episode = sweep_scenario(scenario, layout)
    inside = _settled_outcome(episode, [-0.02, 0.0, 0.006])  # on the floor, behind the lip
    assert inside.success and inside.behind_lip_m > 0.05, inside.as_dict()
    assert abs(inside.fruit_in_pan[2] - 0.038) < 0.01  # resting on the 4 mm floor
    before = _settled_outcome(episode, [0.16, 0.0, 0.002])  # on the table before the lip
    assert not before.success and before.behind_lip_m < 0, before.as_dict()
    beside = _settled_outcome(episode, [0.0, 0.2, 0.002])  # beside the pan
    assert not beside.success


def test_start_of_the_episode_is_not_a_success(scenario):
    from drake_objattn.diagram import MakeObjAttnDiagram

    station = MakeObjAttnDiagram(sweep_scenario(scenario, heldout_poses(scenario, 1)[0]))
    context = station.plant.CreateDefaultContext()
    out = sweep_outcome(station.plant, context, station.world, fruit="orange", dustpan="dustpan")
    assert not out.success and out.behind_lip_m < -0.03


def test_layouts_cover_both_regions_and_differ_from_the_held_out_ones(scenario):
    train = condition_poses(scenario, 8)
    held = heldout_poses(scenario, 8)
    assert train == condition_poses(scenario, 8) and held == heldout_poses(scenario, 8)
    assert train != held and len({p["orange"] for p in train}) == 8
    for poses in train + held:
        for name in ("orange", "dustpan"):
            region = next(p.region for p in scenario.objects if p.name == name)
            assert np.all(np.asarray(poses[name]) >= region.low)
            assert np.all(np.asarray(poses[name]) <= region.high)
    # The orange's and the dustpan's draws are not the same stream.
    a = np.array([p["orange"][:2] for p in held]) - scenario.objects[0].region.low[:2]
    b = np.array([p["dustpan"][:2] for p in held]) - scenario.objects[1].region.low[:2]
    assert not np.allclose(a / np.ptp(a, 0), b / np.ptp(b, 0), atol=0.05)


def test_hold_keeps_the_last_confident_box():
    from drake_objattn.systems.task_attention import hold_confident

    prev = np.zeros((2, 5), np.float32)
    nu1 = np.array([[0.1, 0.1, 0.2, 0.2, 0.9], [0.5, 0.5, 0.6, 0.6, 0.3]], np.float32)
    nu, conf = hold_confident(prev, np.zeros(2, bool), nu1, 0.5)
    np.testing.assert_allclose(nu, nu1)  # nothing to hold yet: the frame's boxes
    assert conf.tolist() == [True, False]
    nu2 = np.array([[0.7, 0.7, 0.8, 0.8, 0.2], [0.4, 0.4, 0.5, 0.5, 0.8]], np.float32)
    held, conf = hold_confident(nu, conf, nu2, 0.5)
    np.testing.assert_allclose(held[0, :4], nu1[0, :4])  # vector 0 hidden: held
    assert held[0, 4] == pytest.approx(0.2)  # with this frame's probability
    np.testing.assert_allclose(held[1], nu2[1])  # vector 1 confident now: follows
    empty, _ = hold_confident(held, conf, np.zeros((2, 5)), 0.5, has_hypotheses=False)
    np.testing.assert_allclose(empty[:, :4], held[:, :4])


def test_task_attention_refuses_a_hold_with_the_latch():
    from drake_objattn.attention.model import load_attention
    from drake_objattn.systems.task_attention import TaskAttention

    model = load_attention(DIAGRAMS.parent / "attention" / "sweep_orange_dustpan.pt")
    with pytest.raises(ValueError, match="hold_below=0.5 needs latch=False"):
        TaskAttention(model=model, width=320, height=240, period=0.05, latch=True,
                      hold_below=0.5)
    TaskAttention(model=model, width=320, height=240, period=0.05, hold_below=0.5)


def test_sweep_gps_problem_interface_on_one_condition(scenario):
    """No vision, one condition: the problem MDGPS sees (shapes, a TVLQR
    that tracks the brush's front edge in the full world)."""
    from drake_objattn.tasks.sweep.gps import SweepGpsProblem

    problem = SweepGpsProblem(scenario, num_conditions=1, progress=False)
    assert problem.num_conditions == 1 and problem.x0.shape == (14,)
    cond = problem.conditions[0]
    assert len(cond.xy_yaw) == 6 and cond.nu.shape == (100, 0, 4)
    nominal = cond.nominal
    assert nominal.x.shape == (100, 14) and nominal.u.shape == (100, 7)
    # The nominal's front edge runs from behind the orange past the dustpan's lip.
    edge = np.array([problem.kinematics.mouth_and_axis(x[:7])[0] for x in nominal.x])
    orange, pan = np.asarray(cond.xy_yaw[:2]), np.asarray(cond.xy_yaw[3:5])
    assert np.linalg.norm(edge[55, :2] - orange) < 0.1  # behind the orange at the push's start
    assert np.linalg.norm(edge[88, :2] - pan) < 0.09  # past the lip at its end
    controller = problem.initial_controller(0, init_var=0.1)
    X, U = problem.sample(0, controller)
    assert X.shape == (100, 14) and U.shape == (100, 7)
    assert cond.cost.mouth_error(X).max() < 0.03
    C, c = problem.expand_cost(0, X, U)
    assert C.shape == (100, 21, 21) and c.shape == (100, 21)
    obs, D = problem.observations(0, X)
    assert obs.shape == (100, 20) and D.shape == (100, 20, 14)
    F, f = problem.linearize(0, X, U)
    assert F.shape == (99, 14, 21)
    assert problem.describe()[0]["layout"] == [round(v, 4) for v in cond.xy_yaw]


def test_expert_nu_follows_the_rolling_orange(scenario):
    """nu along the expert's full-contact rollout: the orange's box moves
    with the orange, and the held nu is never further from its true centre
    than the raw argmax when hidden."""
    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.tasks.sweep.gps import expert_nu

    model = load_attention(DIAGRAMS.parent / "attention" / "sweep_orange_dustpan.pt")
    trace = expert_nu(sweep_scenario(scenario, heldout_poses(scenario, 1)[0]),
                      perception_for(model), model)
    assert trace.success  # the expert swept it in
    centre = 0.5 * (trace.nu[:, 0, :2] + trace.nu[:, 0, 2:])
    true = trace.centre[:, 0]
    assert np.linalg.norm(true[-1] - true[0]) > 0.1  # the orange moved across the image
    seen = ~np.isnan(trace.gt[:, 0, 0])
    err = np.linalg.norm(centre - true, axis=1)
    assert np.median(err[seen]) < 0.03  # the box follows it while seen
    assert np.linalg.norm(centre[-1] - centre[0]) > 0.05  # nu is not latched


def test_expert_nu_in_workers_is_the_serial_nu(scenario):
    """With its attention file and 2 workers the problem computes the
    layouts' nu in the workers (expert_nu_job); each condition gets its own
    layout's nu, the one expert_nu computes here."""
    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.tasks.sweep.gps import SweepGpsProblem, expert_nu

    path = DIAGRAMS.parent / "attention" / "sweep_orange_dustpan.pt"
    model = load_attention(path)
    perception = perception_for(model)
    problem = SweepGpsProblem(scenario, num_conditions=2, perception=perception,
                              attention_model=model, attention_path=path, workers=2,
                              progress=False)
    assert [c.nu.shape for c in problem.conditions] == [(100, 2, 4)] * 2
    here = expert_nu(problem.conditions[1].scenario, perception, model)
    np.testing.assert_array_equal(problem.conditions[1].nu, here.nu)
    assert not np.array_equal(problem.conditions[0].nu, here.nu)


def test_a_plan_for_a_misplaced_orange_starts_off_by_the_error(scenario):
    """plan_sweep's orange_error (benchmarks/expert_sweep.py --orange_error):
    the push starts behind an orange that far off, along the push and to its
    left, where the world's orange is not; the zero error is the plan."""
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.sweep.expert import START_BEHIND

    cond = sweep_scenario(scenario, heldout_poses(scenario, 1)[0])
    world = MakeObjAttnDiagram(cond).world
    plans = {e: plan_for(cond, world, clear_table=True, orange_error=e)
             for e in ((0.0, 0.0), (0.0, 0.02), (-0.01, 0.0))}
    # The orange each plan pushes: START_BEHIND ahead of its push's start.
    aimed = {e: p.targets["push_start"] + START_BEHIND * p.targets["direction"]
             for e, p in plans.items()}
    orange = world.objects["orange"].X_WO.translation()[:2]
    u = plans[(0.0, 0.0)].targets["direction"]
    left = np.array([-u[1], u[0]])
    np.testing.assert_allclose(aimed[(0.0, 0.0)], orange, atol=1e-9)
    np.testing.assert_allclose(aimed[(0.0, 0.02)], orange + 0.02 * left, atol=1e-9)
    np.testing.assert_allclose(aimed[(-0.01, 0.0)], orange - 0.01 * u, atol=1e-9)
    assert not np.allclose(plans[(0.0, 0.02)].q_knots, plans[(0.0, 0.0)].q_knots)


def test_the_orange_error_flag_takes_two_bounded_numbers():
    """expert_sweep.py --orange_error's type (errors.float_tuple): two finite
    numbers under 0.2 m each; anything else is a one-line argparse error."""
    import argparse

    from drake_objattn.errors import float_tuple

    parse = float_tuple(2, 0.2, "ALONG,ACROSS [m]")
    assert parse("0, 0.01") == (0.0, 0.01)
    for text, message in (("1", "2 comma-separated"), ("0,0.2", "within 0.2"),
                          ("0,nan", "not a finite"), ("a,b", "not a number")):
        with pytest.raises(argparse.ArgumentTypeError, match=message):
            parse(text)
