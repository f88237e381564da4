"""The Gymnasium environments (drake_objattn/envs/): registration without
pydrake, Gymnasium's own checker, reproducible resets, the step timing,
one-line errors for bad arguments, and the shipped pour policy through
Pour-v0 with `objattn evaluate`'s outcome at the same placements."""

from __future__ import annotations

import inspect
import subprocess
import sys

import gymnasium
import numpy as np
import pytest

import drake_objattn  # noqa: F401  (registers the environments)
from conftest import ROOT
from drake_objattn.errors import UserError

POUR, SWEEP = "drake_objattn/Pour-v0", "drake_objattn/Sweep-v0"


def test_importing_the_package_registers_both_without_pydrake_or_torch():
    code = ("import sys, gymnasium, drake_objattn\n"
            "assert {'drake_objattn/Pour-v0', 'drake_objattn/Sweep-v0'} <= set(gymnasium.registry)\n"
            "heavy = sorted(m for m in ('pydrake', 'torch') if m in sys.modules)\n"
            "print('heavy:', heavy)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         check=True).stdout
    assert out.strip() == "heavy: []"


def test_the_package_imports_gymnasium_only_when_asked_and_registers_both_then():
    code = ("import sys, drake_objattn\n"
            "print('gymnasium' in sys.modules)\n"
            "from gymnasium import spaces, registry\n"
            "print({'drake_objattn/Pour-v0', 'drake_objattn/Sweep-v0'} <= set(registry))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         check=True).stdout
    assert out.split() == ["False", "True"]


def test_the_action_hold_steps_at_the_policys_offset():
    from drake_objattn.envs.action_hold import POLICY_OFFSET
    from drake_objattn.systems.policy_mlp import PolicyMlp

    assert inspect.signature(PolicyMlp.__init__).parameters["offset"].default == POLICY_OFFSET


@pytest.mark.parametrize("kwargs, names", [
    ({"scenario_file": "no/such/scenario.yaml"}, "scenario_file"),
    ({"obs_mode": "depth"}, "obs_mode"),
    ({"placement": float("nan")}, "placement"),
    ({"placement": -1}, "placement"),
    ({"obs_mode": "attention"}, "attention"),
    ({"render_mode": "ansi"}, "render_mode"),
    ({"duration": float("nan")}, "duration"),
    ({"hold_below": 0.5}, "hold_below"),
    ({"seed": float("nan")}, "seed"),
    ({"scenario_file": str(ROOT / "diagrams/sweep.yaml")}, "scenario_file"),
])
def test_bad_arguments_to_make_are_one_line_errors_naming_them(kwargs, names):
    with pytest.raises(UserError) as caught:
        gymnasium.make(POUR, **kwargs)
    message = str(caught.value)
    assert "\n" not in message and names in message, message


@pytest.fixture(scope="module")
def pour_env():
    env = gymnasium.make(POUR, render_mode="rgb_array")
    yield env
    env.close()


def test_a_bad_seed_or_reset_option_is_a_one_line_error(pour_env):
    for seed, name in ((float("nan"), "seed"), (-3, "seed"), (1.5, "seed")):
        with pytest.raises(UserError, match=name) as caught:
            pour_env.reset(seed=seed)
        assert "\n" not in str(caught.value)
    with pytest.raises(UserError, match=r"options\['placement'\]"):
        pour_env.reset(options={"placement": float("nan")})
    with pytest.raises(UserError, match="mug_at"):
        pour_env.reset(options={"mug_at": 1})


def test_the_same_seed_gives_the_same_layout_and_first_observation(pour_env):
    first, info = pour_env.reset(seed=11)
    again, info_again = pour_env.reset(seed=11)
    other, info_other = pour_env.reset(seed=12)
    assert info["layout"] == info_again["layout"] != info_other["layout"]
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
    assert not np.array_equal(first["head_rgb"], other["head_rgb"])  # the mug moved
    # A fixed placement ignores the seed: held-out layout k of objattn evaluate.
    _, a = pour_env.reset(seed=1, options={"placement": 2})
    _, b = pour_env.reset(seed=2, options={"placement": 2})
    from drake_objattn.tasks.pour.conditions import heldout_positions

    assert a["layout"] == b["layout"] == {
        "mug": list(heldout_positions(pour_env.unwrapped.scenario, 3)[2])}


def test_steps_follow_the_policy_ticks_and_end_truncated_at_a_short_duration():
    env = gymnasium.make(POUR, duration=0.12, render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    assert info["time"] == pytest.approx(0.004)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == obs["head_rgb"].shape
    times, ends = [], []
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(np.zeros(7))
        times.append(info["time"])
        ends.append((terminated, truncated))
    assert times == pytest.approx([0.054, 0.104, 0.12])
    assert ends == [(False, False), (False, False), (False, True)]
    assert info["in_bottle"] + info["in_mug"] + info["spilled"] == 8
    # A non-finite action zeroes the torques and ends the episode (TorqueOutput's guard).
    env.reset(seed=0)
    *_, terminated, truncated, info = env.step(np.full(7, np.nan))
    assert terminated and not truncated


@pytest.mark.parametrize("env_id, kwargs", [(POUR, {}), (SWEEP, {}),
                                             (POUR, {"obs_mode": "rgbd"})])
def test_gymnasiums_env_checker_passes(env_id, kwargs):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(env_id, render_mode="rgb_array", duration=0.3, **kwargs)
    check_env(env.unwrapped)  # raises on a failed check
    env.close()


def test_a_reset_moves_the_mug_as_a_fresh_build_places_it():
    """The world built at layout 0 and reset to layout 1 gives the first
    observation of a world built at layout 1."""
    moved, fresh = gymnasium.make(POUR, placement=0), gymnasium.make(POUR, placement=1)
    assert moved.unwrapped._layouts.movable
    a, _ = moved.reset(options={"placement": 1})
    b, _ = fresh.reset()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    X = [env.unwrapped._station.plant.EvalBodyPoseInWorld(
        env.unwrapped._plant_context, env.unwrapped._station.world.objects["mug"].body)
         for env in (moved, fresh)]
    np.testing.assert_array_equal(X[0].GetAsMatrix4(), X[1].GetAsMatrix4())


def test_a_scenario_that_redraws_around_the_mug_is_rebuilt_at_a_new_layout():
    env = gymnasium.make(POUR, scenario_file=str(ROOT / "diagrams/pour_distractor.yaml"),
                         placement=0)
    assert not env.unwrapped._layouts.movable  # the distractor is drawn around the mug
    env.reset()
    first = env.unwrapped._station.diagram
    env.reset()
    assert env.unwrapped._station.diagram is first  # the same layout: the context is reset
    env.reset(options={"placement": 1})
    assert env.unwrapped._station.diagram is not first


def run_episode(env, adapter, placement):
    obs, info = env.reset(options={"placement": placement})
    adapter.reset()
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(adapter(obs))
        total += reward
        done = terminated or truncated
    assert terminated and not truncated
    return info, total, adapter.nu(obs)


POLICY, ATTENTION = ROOT / "policies/pour.pt", ROOT / "attention/pour_brown.pt"
OUTCOME = ("success", "in_mug", "spilled", "in_bottle")


@pytest.fixture(scope="module")
def evaluated():
    """`objattn evaluate --policy policies/pour.pt --positions 4`'s rows."""
    from drake_objattn.resources import scenario_path
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.evaluate_policy import evaluate_policy

    result = evaluate_policy(POLICY, load_scenario(filename=scenario_path("pour")), positions=4,
                             attention=str(ATTENTION), progress=False)
    assert sum(r["success"] for r in result["rollouts"]) >= 3  # the policy does pour here
    return result["rollouts"]


def check_rows(env, rows):
    from drake_objattn.envs.policy_adapter import PolicyAdapter

    adapter = PolicyAdapter(POLICY, env)
    for row in rows:
        info, total, nu = run_episode(env, adapter, row["position"])
        assert {k: info[k] for k in OUTCOME} == {k: row[k] for k in OUTCOME}, row["position"]
        assert total == row["in_mug"] - row["spilled"]  # the return is the outcome
        assert np.round(nu.astype(np.float64).reshape(-1), 3).tolist() == row["nu"]


def test_the_shipped_pour_policy_through_pour_v0_matches_objattn_evaluate(evaluated):
    """Exact outcome match at 4 placements: success and every almond count,
    and the latched nu, with the environment's own attention chain."""
    env = gymnasium.make(POUR, obs_mode="attention", attention=str(ATTENTION))
    check_rows(env, evaluated)


def test_the_adapter_computing_nu_from_the_frames_matches_too(evaluated):
    """The adapter runs the proposer, f(o) and the attention on the
    observation's frames itself. The shipped attention's perception reads
    depth, so the frames come with it (obs_mode "rgbd"); plain "rgb" is refused."""
    from drake_objattn.envs.policy_adapter import PolicyAdapter

    with pytest.raises(UserError, match="rgbd"):
        PolicyAdapter(POLICY, gymnasium.make(POUR))
    check_rows(gymnasium.make(POUR, obs_mode="rgbd"), evaluated[:2])


def test_the_shipped_sweep_policy_through_sweep_v0_matches_objattn_evaluate():
    """One held-out layout, the adapter computing nu from the frames with the
    sweep's hold rule (nu follows every frame): the orange ends where the
    closed loop leaves it, and the last nu is the closed loop's."""
    from drake_objattn.envs.policy_adapter import PolicyAdapter
    from drake_objattn.resources import scenario_path
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.evaluate_policy import evaluate_policy

    policy = ROOT / "policies/sweep.pt"
    [row] = evaluate_policy(policy, load_scenario(filename=scenario_path("sweep")), positions=1,
                            progress=False)["rollouts"]
    env = gymnasium.make(SWEEP, obs_mode="rgbd")
    info, total, nu = run_episode(env, PolicyAdapter(policy, env), row["position"])
    keys = ("success", "fruit_in_pan_m", "behind_lip_m")
    assert {k: info[k] for k in keys} == {k: row[k] for k in keys}
    assert total == float(row["success"])
    assert np.round(nu.astype(np.float64).reshape(-1), 3).tolist() == row["nu"]
