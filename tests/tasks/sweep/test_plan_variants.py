"""The searching sweep teacher (tasks/sweep/plan_variants.py): its plan
variants, the search's choice, and the flags that select it."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import DIAGRAMS, ROOT
from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.sweep.conditions import heldout_poses, sweep_scenario
from drake_objattn.tasks.sweep.plan_variants import (
    PLAN,
    SEARCH_VARIANTS,
    VARIANTS,
    PlanSearch,
    SweepPlanVariant,
    search_teacher,
)

#: An orange far to the right with the pan to its left and ahead: the
#: square brush's wrist would lie about 0.5 m right of the robot.
FAR_RIGHT = {"orange": (0.655, -0.328, 0.0), "dustpan": (0.862, 0.021, 167.6)}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(filename=DIAGRAMS / "sweep.yaml")


def _world(cond):
    from drake_objattn.diagram import MakeObjAttnDiagram

    return MakeObjAttnDiagram(cond).world


def test_the_plain_variant_is_the_cleared_plan_bit_for_bit(scenario):
    from drake_objattn.tasks.collect_demos import plan_for

    cond = sweep_scenario(scenario, heldout_poses(scenario, 1)[0])
    world = _world(cond)
    plain = plan_for(cond, world, clear_table=True)
    variant = plan_for(cond, world, sweep_variant=PLAN)
    np.testing.assert_array_equal(plain.q_knots, variant.q_knots)
    np.testing.assert_array_equal(plain.times, variant.times)


def test_the_oblique_brush_reaches_a_layout_the_square_one_cannot(scenario):
    """The far-right orange: the square brush's IK fails; 30 % of the turn
    made before the brush goes down plans it, and the brush then goes down
    turned that far toward the pan."""
    from pydrake.math import RollPitchYaw

    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.planning import PlanningError
    from drake_objattn.world.counterbalance import make_counterbalance_plant
    from drake_objattn.world.pr2 import TOOL_FRAME

    cond = sweep_scenario(scenario, FAR_RIGHT)
    world = _world(cond)
    with pytest.raises(PlanningError, match="inverse kinematics failed for sweep approach"):
        plan_for(cond, world, clear_table=True)
    plan = plan_for(cond, world, sweep_variant=VARIANTS["oblique30"])
    u = plan.targets["direction"]
    yaw_push = np.arctan2(u[1], u[0])
    plant, pr2 = make_counterbalance_plant(cond, payload=False)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, plan.q_knots[3])  # the brush down behind the orange
    X = plant.CalcRelativeTransform(context, plant.world_frame(), pr2.frame(TOOL_FRAME))
    yaw_down = RollPitchYaw(X.rotation()).yaw_angle()
    # The brush faces into the pan at the push's end (the pan's -x, its yaw
    # 167.6 deg); it goes down turned 0.3 of the way there from the push's yaw.
    yaw_pan = np.deg2rad(167.6 - 180.0)
    assert yaw_push > 1.0
    # (within the IK's orientation tolerance, 0.02 rad)
    np.testing.assert_allclose(yaw_down, yaw_push + 0.3 * (yaw_pan - yaw_push), atol=0.025)
    assert abs(yaw_down - yaw_push) > 0.3


def test_the_search_keeps_the_first_variant_that_sweeps(scenario):
    """Layout 0 is swept by the plain plan: the search stops there. Before
    it, a plan aimed 15 cm beside the orange (it plans, the push misses)
    and one a metre behind it (out of reach) are tried and passed over;
    with no variant that sweeps, the search keeps the first that plans, and
    with none that plans, none."""
    cond = sweep_scenario(scenario, heldout_poses(scenario, 1)[0])
    found = search_teacher(cond, (PLAN, *SEARCH_VARIANTS))
    assert found.success and found.variant == PLAN, found.tried
    assert [t["variant"] for t in found.tried] == ["plan"]
    miss = SweepPlanVariant("miss", across=0.15)
    unreachable = SweepPlanVariant("unreachable", start_behind=1.0)
    found = search_teacher(cond, (unreachable, miss, PLAN))
    assert found.variant == PLAN and found.success
    assert [t["variant"] for t in found.tried] == ["unreachable", "miss", "plan"]
    assert "unreachable" in found.tried[0] and not found.tried[1]["success"]
    assert found.tried[1]["to_pan_m"] > 0.0
    fallback = search_teacher(cond, (unreachable, miss))
    assert fallback.variant == miss and not fallback.success
    none = search_teacher(cond, (unreachable,))
    assert none.variant is None and not none.success and "unreachable" in none.outcome
    with pytest.raises(ValueError, match="at least one plan variant"):
        search_teacher(cond, ())


def test_the_robust_search_keeps_the_sweep_that_survives_noise_best(scenario):
    """With draws, every variant that sweeps is rolled out again under
    torque noise and the one whose noisy rollouts sweep most is kept (ties
    to the earlier); a variant that misses gets no noisy rollouts; the same
    seed gives the same draws, and bad settings are refused by name."""
    cond = sweep_scenario(scenario, heldout_poses(scenario, 1)[0])
    miss = SweepPlanVariant("miss", across=0.15)
    search = PlanSearch((miss, PLAN, VARIANTS["left20"]), noise=0.01, draws=2)
    found = search_teacher(cond, search, seed=5)
    assert [t["variant"] for t in found.tried] == ["miss", "plan", "left20"]
    assert "noisy_swept" not in found.tried[0] and not found.tried[0]["success"]
    swept = [t for t in found.tried if t["success"]]
    assert swept, found.tried
    best = max(t["noisy_swept"] for t in swept)
    assert all(0 <= t["noisy_swept"] <= 2 for t in swept)
    first_best = next(t for t in swept if t["noisy_swept"] == best)
    assert found.success and found.variant.name == first_best["variant"]
    assert found.outcome["noisy_swept"] == best
    again = search_teacher(cond, search, seed=5)
    assert [t.get("noisy_swept") for t in again.tried] == [t.get("noisy_swept")
                                                          for t in found.tried]
    for kwargs, match in (({"variants": ()}, "at least one"), ({"noise": 0.7}, "noise"),
                          ({"draws": 11, "noise": 0.01}, "draws"), ({"draws": 2}, "noise > 0")):
        with pytest.raises(ValueError, match=match):
            PlanSearch(**{"variants": (PLAN,), **kwargs})


def _benchmark(*flags):
    return subprocess.run([sys.executable, str(ROOT / "benchmarks" / "expert_sweep.py"), *flags],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_the_benchmark_refuses_unknown_variants_and_variants_without_the_search():
    run = _benchmark("--teacher", "search", "--variants", "plan,sideways")
    assert run.returncode == 2
    last = run.stderr.strip().splitlines()[-1]
    assert "--variants 'plan,sideways': unknown ['sideways']" in last and "left10" in last
    run = _benchmark("--variants", "plan")
    assert run.returncode == 2
    assert "--variants is the search teacher's" in run.stderr.strip().splitlines()[-1]


def test_torque_noise_is_seeded_and_moves_the_outcome(scenario):
    """plan_rollout's torque noise (benchmarks/sweep_plan_noise.py): the same
    seed gives the same rollout, another seed another, and no noise is the
    plain rollout."""
    from drake_objattn.tasks.sweep.plan_variants import plan_rollout

    cond = sweep_scenario(scenario, heldout_poses(scenario, 1)[0])
    plain = plan_rollout(cond, PLAN)
    assert plan_rollout(cond, PLAN, torque_noise=0.0, seed=5) == plain
    a, again = (plan_rollout(cond, PLAN, torque_noise=0.05, seed=1) for _ in range(2))
    other = plan_rollout(cond, PLAN, torque_noise=0.05, seed=2)
    assert a == again
    assert a["fruit_in_pan_m"] != plain["fruit_in_pan_m"]
    assert other["fruit_in_pan_m"] != a["fruit_in_pan_m"]


def test_the_noise_benchmark_refuses_unknown_variants():
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "sweep_plan_noise.py"),
                          "--variants", "sideways"], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert run.returncode == 2
    assert "--variants 'sideways': unknown ['sideways']" in run.stderr.strip().splitlines()[-1]
