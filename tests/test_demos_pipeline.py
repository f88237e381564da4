"""Scripted demonstrations end to end, and the attention commands on them."""

import json

import numpy as np
import pytest

from drake_objattn.cli import main
from drake_objattn.attention.demo_reader import read_demos
from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.planning import PlanningError
from drake_objattn.tasks.pour.expert import plan_pour
from drake_objattn.world.counterbalance import make_counterbalance_plant

from conftest import DIAGRAMS


@pytest.fixture(scope="module")
def pour_demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos") / "pour.hdf5"
    assert main(["collect-demos", "--scenario_file", str(DIAGRAMS / "pour.yaml"), "--num", "1",
                 "--out", str(out), "--quiet", "--json"]) == 0
    return out


def test_collected_demo_layout_and_motion(pour_demo):
    demos = read_demos(pour_demo)
    assert len(demos) == 1 and "pour.yaml" not in demos.scenario_text  # the text, not the name
    assert "kind: mug" in demos.scenario_text
    episode = demos.episodes[0]
    assert episode.q.shape == (100, 7) and episode.actions.shape == (100, 7)
    assert len(episode.hypotheses) == 100 and max(len(h) for h in episode.hypotheses) >= 1
    np.testing.assert_allclose(episode.next_ee_displacement[:-1], np.diff(episode.ee_pos, axis=0))
    # The tool moves from its start towards the mug (tens of centimetres).
    assert np.linalg.norm(episode.ee_pos[40] - episode.ee_pos[0]) > 0.1
    mug = episode.attrs["objects"]["mug"]
    assert mug["variant"] == "brown"
    assert np.isfinite(episode.gt_boxes["mug"][0]).all()
    # f(o) is recorded with the demos: the default context crops (1280-d pooled head).
    assert demos.env_meta["featurizer"] == {"mode": "context", "stages": ["head"],
                                            "crop_size": 224, "context": 1.3}
    assert max(h.features.shape[1] for h in episode.hypotheses) == 1280
    # The demonstration is judged at its end by the pour's success check, and
    # its sparse reward says so (attention/demo_robomimic.py).
    import h5py

    outcome = episode.attrs["outcome"]
    assert outcome["in_mug"] + outcome["spilled"] + outcome["in_bottle"] == 8
    assert episode.attrs["success"] is outcome["success"]
    with h5py.File(pour_demo, "r") as f:
        assert f["data/demo_0/rewards"][-1] == float(outcome["success"])
        assert f["data/demo_0/dones"][-1] == 1


def test_train_and_eval_attention_commands(pour_demo, tmp_path, capsys):
    out = tmp_path / "att.pt"
    assert main(["train-attention", "--scenario_file", str(DIAGRAMS / "pour.yaml"),
                 "--init_object", "mug", "--demos", str(pour_demo), "--steps", "50",
                 "--names", "mug", "--out", str(out), "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["frames"] == 100 and summary["vector_names"] == ["mug"]
    assert summary["featurizer"]["mode"] == "context"  # the demos' f(o), carried on
    from drake_objattn.attention.model import load_attention

    assert load_attention(out).config.objectness_prior == 1.0  # a new file's default
    assert load_attention(out).config.depth_occlusion is True  # likewise
    assert main(["eval-attention", "--attention", str(out), "--scenario_file",
                 str(DIAGRAMS / "pour.yaml"), "--episodes", "2", "--quiet", "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["accuracy"]["mug:brown"] == 1.0  # the init crop is the brown mug
    png = tmp_path / "att.png"
    assert main(["show-attention", "--scenario_file", str(DIAGRAMS / "pour.yaml"),
                 "--attention", str(out), "--out", str(png)]) == 0
    assert png.stat().st_size > 1000


def test_a_mug_just_beyond_the_reach_is_a_planning_error():
    """At y = -0.2 the pour's approach (the bottle's mouth over the rim)
    reaches a mug up to x = 0.935-0.94 m: 2 cm inside it plans, 2 cm
    beyond it is the approach's IK error, not a plan into the air."""
    from pydrake.math import RigidTransform

    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    q0 = np.asarray(scenario.pr2.right_arm_q0)
    plan = plan_pour(scenario, RigidTransform([0.92, -0.2, 0.66]), 0.095, q0)
    plant, _ = make_counterbalance_plant(scenario, payload=False)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, plan.q_knots[1])
    mouth = plant.GetFrameByName("bottle_mouth").CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(mouth, plan.targets["mouth_above"], atol=0.01)  # reached
    with pytest.raises(PlanningError, match="inverse kinematics failed for pour approach"):
        plan_pour(scenario, RigidTransform([0.96, -0.2, 0.66]), 0.095, q0)


def test_bad_demo_file_is_a_clear_cli_error(tmp_path, capsys):
    bad = tmp_path / "bad.hdf5"
    bad.write_bytes(b"not hdf5")
    assert main(["train-attention", "--demos", str(bad), "--out", str(tmp_path / "a.pt"),
                 "--quiet"]) == 2
    assert "bad.hdf5" in capsys.readouterr().err



def test_the_readme_attention_pair_runs_end_to_end(pour_demo, tmp_path, capsys):
    """train-attention --init_object mug without --names, then eval-attention
    on eval_mugs.yaml: the vector is named after its object and accepted."""
    out = tmp_path / "A.pt"
    assert main(["train-attention", "--scenario_file", str(DIAGRAMS / "pour.yaml"),
                 "--init_object", "mug", "--demos", str(pour_demo), "--vectors", "1",
                 "--steps", "20", "--out", str(out), "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["vector_names"] == ["mug"]
    assert main(["eval-attention", "--attention", str(out), "--scenario_file",
                 str(DIAGRAMS / "eval_mugs.yaml"), "--episodes", "1", "--quiet", "--json"]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.err
    assert json.loads(captured.out.strip().splitlines()[-1])["episodes"] == 1


def test_a_generic_vector_name_is_paired_by_position_with_a_warning():
    from drake_objattn.tasks.evaluate_attention import pair_targets

    scenario = load_scenario(filename=DIAGRAMS / "eval_mugs.yaml")
    warnings = []
    assert pair_targets("A.pt", ["vector0"], scenario, None, 1, warn=warnings.append) == ["mug"]
    assert len(warnings) == 1 and "generic name 'vector0'" in warnings[0]
    # A name that is neither generic nor the target's is still refused.
    with pytest.raises(ValueError, match="vector 0 is named 'vectorless'"):
        pair_targets("A.pt", ["vectorless"], scenario, None, 1, warn=warnings.append)
