"""A closed-loop diagram reused across placements (tasks/built_loops.py)
gives each rollout the outcome of a diagram built for its placement: the
same final state bit for bit, also after another placement ran on it first,
and the same result rows from run_rollout_job."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from conftest import DIAGRAMS, ROOT
from drake_objattn.scenario import load_scenario
from drake_objattn.tasks import built_loops, rollout
from drake_objattn.tasks.pour.conditions import condition_scenario, heldout_positions

POLICY = str(ROOT / "policies" / "pour.pt")
ATTENTION = str(ROOT / "attention" / "pour_brown.pt")


@pytest.fixture(scope="module")
def loaded():
    from drake_objattn.tasks.loaded_policy import loaded_policy

    return loaded_policy(POLICY, ATTENTION)


@pytest.fixture(scope="module")
def scenarios():
    base = load_scenario(filename=DIAGRAMS / "pour.yaml")
    spots = heldout_positions(base, 2)
    return base, [condition_scenario(base, spot, mug_variant="brown") for spot in spots]


@pytest.fixture(autouse=True)
def _fresh_cache():
    built_loops.clear()
    yield
    built_loops.clear()


def _run(scenario, loaded, *, reuse, duration=1.5):
    """Every discrete state, nu and the proposals after `duration` s."""
    loop, station, context = built_loops.closed_loop_and_context(
        scenario, policy=loaded.policy, attention_model=loaded.attention_model,
        perception=loaded.perception, reuse=reuse)
    simulator = Simulator(station.diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    x = np.concatenate([context.get_discrete_state(i).value()
                        for i in range(context.num_discrete_state_groups())])
    nu = np.array(station.diagram.GetOutputPort("attention.nu").Eval(context))
    boxes = station.diagram.GetOutputPort("perception.object_hypotheses").Eval(context).boxes
    return loop, station, x, nu, np.array(boxes)


def test_reused_diagram_ends_in_the_state_of_one_built_for_the_placement(loaded, scenarios):
    _, (first, second) = scenarios
    _, _, x_built, nu_built, boxes_built = _run(second, loaded, reuse=False)
    assert built_loops.kept() == 0
    loop, _, x_first, _, _ = _run(first, loaded, reuse=True)  # another placement first
    assert built_loops.kept() == 1
    again, station, x, nu, boxes = _run(second, loaded, reuse=True)
    assert again is loop and built_loops.kept() == 1  # the same diagram, not a new one
    assert not np.array_equal(x_first, x_built)  # the placements differ
    np.testing.assert_array_equal(x, x_built)
    np.testing.assert_array_equal(nu, nu_built)
    np.testing.assert_array_equal(boxes, boxes_built)
    mug = station.world.objects["mug"].X_WO.translation()
    np.testing.assert_allclose(mug[:2], second.objects[0].xy_yaw[:2])  # the world's pose moved


def test_rollout_job_rows_are_those_of_a_diagram_built_per_rollout(monkeypatch, scenarios):
    _, (first, second) = scenarios
    jobs = [rollout.RolloutJob(policy=POLICY, attention=ATTENTION, scenario=s, mug="brown",
                               position=k, mug_xy_yaw=tuple(s.objects[0].xy_yaw))
            for k, s in enumerate((first, second))]
    timing = ("wall_s", "realtime_factor")
    monkeypatch.setattr(rollout, "REUSE_DIAGRAMS", False)
    built = rollout.run_rollout_job(jobs[1])
    assert built_loops.kept() == 0
    monkeypatch.setattr(rollout, "REUSE_DIAGRAMS", True)
    rollout.run_rollout_job(jobs[0])
    reused = rollout.run_rollout_job(jobs[1])
    assert built_loops.kept() == 1
    assert {k: v for k, v in reused.items() if k not in timing} == {
        k: v for k, v in built.items() if k not in timing}


def test_reuse_key_ignores_the_placement_alone(loaded, scenarios):
    base, (first, second) = scenarios
    models = (loaded.policy, loaded.attention_model, loaded.perception)

    def key(s, hold_below=None):
        return built_loops.reuse_key(s, models=models, hold_below=hold_below)

    assert key(first) is not None and key(first) == key(second)
    spot = first.objects[0].xy_yaw
    assert key(condition_scenario(base, spot, mug_variant="pink")) != key(first)
    assert key(first, hold_below=0.5) != key(first)
    assert built_loops.reuse_key(first, models=(loaded.policy, None, None),
                                 hold_below=None) != key(first)
    assert key(base) is None  # the mug still drawn from its region: no one placement


def test_a_world_drawn_around_the_target_is_never_reused(scenarios):
    import copy

    _, (first, _) = scenarios
    cluttered = copy.deepcopy(first)
    cluttered.clutter.count_max = 2  # clutter is placed around the mug
    assert built_loops.reuse_key(cluttered, models=(), hold_below=None) is None
    welded = copy.deepcopy(first)
    welded.objects[0].welded = True
    assert built_loops.reuse_key(welded, models=(), hold_below=None) is None


def test_a_warmed_up_worker_has_loaded_the_models_its_jobs_ask_for(monkeypatch, scenarios):
    """rollout.warm_rollout_worker (executor.prestart's warm-up of `objattn
    evaluate --workers N`) loads the policy and the attention file the
    jobs name, so a job's loaded_policy finds them and loads nothing."""
    from drake_objattn.tasks import loaded_policy as loaded_module

    base, _ = scenarios
    monkeypatch.setattr(loaded_module, "_LOADED", {})
    rollout.warm_rollout_worker(POLICY)  # the attention named by the policy file
    (warmed,) = loaded_module._LOADED.values()
    job_attention = loaded_module.load_policy_for(POLICY, base, with_perception=False
                                                  ).attention_path
    monkeypatch.setattr(loaded_module, "_load", None)  # a job that loaded again would fail
    assert loaded_module.loaded_policy(POLICY, job_attention) is warmed
    assert warmed.perception is not None and warmed.attention_model is not None
