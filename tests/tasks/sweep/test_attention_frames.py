"""The sweep's attention judged at every frame its policy reads, along the
policy's own closed-loop rollout; judging it changes nothing in the rollout."""

import numpy as np

from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.loaded_policy import loaded_policy
from drake_objattn.tasks.rollout import attention_frames_cell, rollout
from drake_objattn.tasks.sweep.conditions import heldout_poses, sweep_scenario
from drake_objattn.tasks.sweep.success import vector_targets


def test_vectors_follow_the_objects_their_names_say():
    assert vector_targets(["citrus", "dustpan"], "lemon", "pan", 2) == ["lemon", "pan"]
    assert vector_targets(["dustpan", "orange"], "orange", "pan", 2) == ["pan", "orange"]
    assert vector_targets(None, "orange", "pan", 2) == ["orange", "pan"]
    assert vector_targets(["vector0"], "orange", "pan", 2) == ["orange", "pan"]


def test_the_frames_cell_pools_seen_frames_and_keeps_the_worst_rollout():
    rows = [{"attention_frames": {"orange": {"on": 40, "seen": 50, "hidden": 50}}},
            {"attention_frames": {"orange": {"on": 10, "seen": 50, "hidden": 50}}},
            {"success": True}]
    cell = attention_frames_cell(rows)["orange"]
    assert (cell["on"], cell["seen"], cell["hidden"]) == (50, 100, 100)
    assert cell["share"] == 0.5 and cell["lowest_rollout_share"] == 0.2
    assert attention_frames_cell([{"success": False}]) is None


def test_attention_is_judged_at_every_step_without_changing_the_rollout():
    base = load_scenario(filename="diagrams/sweep.yaml")
    scenario = sweep_scenario(base, heldout_poses(base, 1)[0])
    loaded = loaded_policy("policies/sweep.pt", "attention/sweep_orange_dustpan.pt")
    kw = dict(policy=loaded.policy, attention_model=loaded.attention_model,
              perception=loaded.perception, duration=1.5)
    judged = rollout(scenario, **kw)
    plain = rollout(scenario, judge_attention=False, **kw)
    assert "attention_frames" not in plain
    np.testing.assert_array_equal(judged["fruit_in_pan_m"], plain["fruit_in_pan_m"])
    assert judged["nu"] == plain["nu"]
    frames = judged["attention_frames"]
    assert set(frames) == {"orange", "dustpan"}
    for name, c in frames.items():
        assert c["seen"] + c["hidden"] == 30, (name, c)  # 1.5 s at the 0.05 s control period
        assert 0 <= c["on"] <= c["seen"]
    # at the start the arm is away from both: both seen and attended
    assert frames["dustpan"]["seen"] >= 20 and frames["dustpan"]["on"] >= 0.8 * frames["dustpan"]["seen"]


def test_eval_attention_judges_the_frames_along_a_policys_rollouts():
    import json
    import subprocess
    import sys

    from conftest import ROOT

    base = [sys.executable, "-m", "drake_objattn.cli", "eval-attention", "--attention",
            "attention/sweep_orange_dustpan.pt", "--episodes", "1", "--quiet", "--json"]
    out = subprocess.run([*base, "--scenario_file", "diagrams/sweep.yaml", "--along_policy",
                          "policies/sweep.pt"], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout)
    along = result["along_policy"]
    assert along["layouts"] == 1 and along["split"] == "heldout"
    frames = along["attention_frames"]
    assert set(frames) == {"orange", "dustpan"}
    assert all(f["seen"] + f["hidden"] == 100 for f in frames.values())  # 5 s at 20 Hz
    assert "cells" in result  # the first-frame figure beside it
    # a pour scenario: one line naming the option
    bad = subprocess.run([*base, "--scenario_file", "diagrams/pour.yaml", "--along_policy",
                          "policies/sweep.pt"], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "--along_policy" in bad.stderr
