"""The sweep's attention judged at every frame its policy reads, along the
policy's own closed-loop rollout; judging it changes nothing in the rollout."""

import numpy as np

from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.evaluate_policy import _models, attention_frames_cell, rollout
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
    policy, attention, perception = _models("policies/sweep.pt", "attention/sweep_orange_dustpan.pt")
    kw = dict(policy=policy, attention_model=attention, perception=perception, duration=1.5)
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
