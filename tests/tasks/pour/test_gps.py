"""The Drake side of guided policy search for pouring (tasks/pour/gps.py)."""

import numpy as np
import pytest

from drake_objattn.gps.policy_net import load_policy
from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.evaluate_policy import evaluate_policy
from drake_objattn.tasks.pour import conditions as pc
from drake_objattn.tasks.pour import gps as pg
from drake_objattn.world import shapes

from conftest import DIAGRAMS, ROOT

@pytest.fixture(scope="module")
def scenario():
    return load_scenario(filename=DIAGRAMS / "pour.yaml")


@pytest.fixture(scope="module")
def problem(scenario):
    return pg.PourGpsProblem(scenario, num_conditions=2, progress=False)


def test_condition_positions_cover_the_region(scenario):
    region = next(p for p in scenario.objects if p.name == "mug").region
    spots = np.array(pc.condition_positions(scenario, 8))
    assert spots.shape == (8, 3)
    assert np.all(spots >= np.asarray(region.low) - 1e-9)
    assert np.all(spots <= np.asarray(region.high) + 1e-9)
    # One position per grid cell (2 x 4): both halves of x, all quarters of y.
    mid_x = np.mean([region.low[0], region.high[0]])
    assert (spots[:, 0] < mid_x).sum() == 4
    quarter = np.floor((spots[:, 1] - region.low[1]) / (region.high[1] - region.low[1]) * 4)
    np.testing.assert_array_equal(np.bincount(quarter.astype(int), minlength=4), [2, 2, 2, 2])
    assert pc.condition_positions(scenario, 8) == pc.condition_positions(scenario, 8)


def test_heldout_positions_are_uniform_over_the_whole_region(scenario):
    region = next(p for p in scenario.objects if p.name == "mug").region
    low, high = np.asarray(region.low), np.asarray(region.high)
    many = np.array(pc.heldout_positions(scenario, 4000))
    assert np.all(many >= low) and np.all(many <= high)
    # Each coordinate uniform: every tenth of its range holds ~10 % of the draws.
    u = (many - low) / (high - low)
    for column in u.T:
        counts = np.bincount(np.minimum((column * 10).astype(int), 9), minlength=10)
        assert counts.min() > 330 and counts.max() < 470, counts
    # Independent draws, not a grid: the first n of any longer list are the
    # same n, and they do not depend on the training grid's seed offset.
    assert pc.heldout_positions(scenario, 16)[:5] == pc.heldout_positions(scenario, 5)
    assert pc.heldout_positions(scenario, 8) != pc.condition_positions(scenario, 8)
    # Their own seed: another scenario seed moves them, the same one repeats them.
    other = pc.condition_scenario(scenario, (0.6, -0.2, 90.0))
    assert pc.heldout_positions(scenario, 8) == pc.heldout_positions(scenario, 8)
    other.random_seed = scenario.random_seed + 1
    other.objects = scenario.objects
    assert pc.heldout_positions(other, 8) != pc.heldout_positions(scenario, 8)


def test_nearest_distance_is_the_plane_distance_to_the_closest_position():
    spots = [(0.6, -0.2, 90.0), (0.7, -0.1, 10.0)]
    assert pc.nearest_distance_m((0.6, -0.23, 0.0), spots) == pytest.approx(0.03)
    assert pc.nearest_distance_m((0.7, -0.1, 0.0), spots) == 0.0
    assert pc.nearest_distance_m((0.7, -0.1, 0.0), []) is None


def test_evaluate_rolls_out_at_exactly_the_held_out_positions(scenario, monkeypatch):
    """evaluate_policy's jobs, captured before simulating: one per (mug,
    held-out position), in order, the mug fixed at that position."""
    jobs = []

    def fake_map_jobs(fn, items, *, workers, on_done=None, groups=None):
        jobs.extend(items)
        return [{"mug": j.mug, "position": j.position, "success": 1.0, "in_mug": 8,
                 "spilled": 0, "in_bottle": 0, "realtime_factor": 1.0} for j in items]

    monkeypatch.setattr("drake_objattn.executor.map_jobs", fake_map_jobs)
    result = evaluate_policy(ROOT / "policies" / "pour_novision.pt", scenario,
                             mugs=["brown", "pink"], positions=3, progress=False)
    held_out = pc.heldout_positions(scenario, 3)
    assert result["positions"] == 3 and len(jobs) == 6
    assert [(j.mug, j.position) for j in jobs] == [(m, k) for m in ("brown", "pink")
                                                   for k in range(3)]
    for job in jobs:
        expected = held_out[job.position]
        assert job.mug_xy_yaw == expected
        mug = next(p for p in job.scenario.objects if p.name == "mug")
        assert mug.region is None and mug.variant == job.mug
        np.testing.assert_allclose(mug.xy_yaw, expected)
    # Each row's distance to the policy's own training positions.
    trained_at = [c["mug_xy_yaw"] for c in load_policy(ROOT / "policies" / "pour_novision.pt")
                  .extra["gps"]["conditions"]]
    for job in jobs:
        expected_mm = 1000 * pc.nearest_distance_m(job.mug_xy_yaw, trained_at)
        assert job.nearest_training_mm == pytest.approx(expected_mm, abs=0.06)
    assert result["nearest_training_mm"]["min"] == pytest.approx(
        min(j.nearest_training_mm for j in jobs), abs=0.06)


def test_condition_scenario_fixes_the_mug_and_checks_the_preset(scenario):
    cond = pc.condition_scenario(scenario, (0.6, -0.2, 90.0), mug_variant="pink", num_almonds=0)
    mug = next(p for p in cond.objects if p.name == "mug")
    assert mug.region is None and mug.xy_yaw == [0.6, -0.2, 90.0] and mug.variant == "pink"
    assert cond.held.num_almonds == 0
    assert next(p for p in scenario.objects if p.name == "mug").region is not None  # a copy
    with pytest.raises(ValueError, match="unknown mug 'teal'.*brown"):
        pc.condition_scenario(scenario, (0.6, -0.2, 90.0), mug_variant="teal")
    with pytest.raises(ValueError, match="positive integer"):
        pc.condition_positions(scenario, 0)


def test_nominal_passes_through_the_keyframes_with_inverse_dynamics_torques(problem):
    cond = problem.conditions[0]
    nominal = cond.nominal
    assert nominal.x.shape == (pg.HORIZON, 14) and nominal.u.shape == (pg.HORIZON, 7)
    np.testing.assert_allclose(nominal.x[0, :7], problem.x0[:7], atol=2e-4)
    np.testing.assert_allclose(nominal.x[0, 7:], 0.0, atol=1e-6)
    # The mouth path ends over the mug's rim (the cost's last target).
    mug = next(p for p in cond.scenario.objects if p.name == "mug")
    rim = shapes.MUG_PRESETS[mug.variant].height + 0.66
    end = cond.cost.p_target[-1]
    assert np.hypot(end[0] - mug.xy_yaw[0], end[1] - mug.xy_yaw[1]) < 0.02
    assert 0.02 < end[2] - rim < 0.06
    assert np.all(np.abs(nominal.u) < problem.dynamics.effort_limits)
    # It ends with the bottle upside down (tilt pi: its axis within 3 degrees
    # of straight down; the earlier 3.0 rad left almonds lodged in it).
    axis = problem.kinematics.mouth_and_axis(nominal.x[-1, :7])[1]
    assert axis[2] < -np.cos(np.radians(3.0))


def test_initial_lqr_controller_tracks_the_nominal_in_the_drake_sampler(problem):
    policy = problem.initial_controller(0, init_var=0.2)
    X, U = problem.sample(0, policy)
    err = problem.conditions[0].cost.mouth_error(X)
    assert err.max() < 0.03 and err[-1] < 0.01
    assert np.all(np.abs(U) <= problem.dynamics.effort_limits)
    # The largest mean diagonal of the covariance is init_var.
    assert np.isclose(np.diagonal(policy.cov, axis1=1, axis2=2).mean(0).max(), 0.2)


def test_cost_expansion_gradient_matches_finite_differences(problem):
    cond = problem.conditions[1]
    rng = np.random.default_rng(0)
    X = cond.nominal.x + 0.02 * rng.standard_normal(cond.nominal.x.shape)
    U = cond.nominal.u + 0.1 * rng.standard_normal(cond.nominal.u.shape)
    C, c = cond.cost.expand(X, U)
    for t in (10, 80):
        xu = np.concatenate([X[t], U[t]])
        grad = C[t] @ xu + c[t]
        numeric = np.zeros(21)
        for j in range(21):
            d = np.zeros(21)
            d[j] = 1e-6
            Xp, Xm, Up, Um = X.copy(), X.copy(), U.copy(), U.copy()
            Xp[t], Up[t] = (xu + d)[:14], (xu + d)[14:]
            Xm[t], Um[t] = (xu - d)[:14], (xu - d)[14:]
            numeric[j] = (cond.cost.evaluate(Xp, Up)[t] - cond.cost.evaluate(Xm, Um)[t]) / 2e-6
        np.testing.assert_allclose(grad, numeric, rtol=1e-4, atol=1e-4)
        assert np.all(np.linalg.eigvalsh(C[t]) > -1e-9)  # Gauss-Newton: PSD


def test_observation_jacobian_matches_finite_differences(problem):
    X = problem.conditions[0].nominal.x[40:41].repeat(problem.T, 0)
    obs, D = problem.observations(0, X)
    assert obs.shape == (problem.T, 20) and D.shape == (problem.T, 20, 14)
    for j in range(7):  # positions: exact Jacobian of the tool position
        d = np.zeros(14)
        d[j] = 1e-6
        plus, _ = problem.observations(0, (X[0] + d)[None].repeat(problem.T, 0))
        minus, _ = problem.observations(0, (X[0] - d)[None].repeat(problem.T, 0))
        np.testing.assert_allclose((plus[0, 14:17] - minus[0, 14:17]) / 2e-6, D[0, 14:17, j],
                                   atol=1e-5)


def test_policy_rollout_rejects_a_nan_torque(problem):
    with pytest.raises(FloatingPointError, match="non-finite torque at step 0 of condition 1"):
        problem.sample_policy(1, lambda o: np.full(7, np.nan))
