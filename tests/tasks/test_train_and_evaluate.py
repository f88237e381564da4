"""`objattn train-policy` / `objattn evaluate` end to end, tiny: one mug
position, no vision, two MDGPS iterations, one closed-loop rollout."""

import dataclasses
import json

import pytest
import torch

from conftest import DIAGRAMS
from drake_objattn.cli import main
from drake_objattn.gps.mdgps_state import MdgpsConfig
from drake_objattn.gps.policy_net import load_policy
from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.train_policy import iteration_path, state_path, train_policy

TINY = MdgpsConfig(iterations=2, samples=2, first_train_steps=100, train_steps=50)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("policy") / "pour_novision.pt"
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    logs = []
    summary = train_policy(scenario, out=out, conditions=1, config=TINY, progress=False,
                           log=logs.append)
    return out, scenario, summary, logs


def test_train_policy_writes_a_policy_and_its_resumable_state(trained):
    out, _, summary, logs = trained
    assert out.exists() and state_path(out).exists()
    assert summary["iterations"] == 2 and summary["no_vision"]
    assert [row["iteration"] for row in summary["history"]] == [0, 1]
    assert "kl" in summary["history"][1] and "kl" not in summary["history"][0]
    assert len(logs) == 2 and json.loads(logs[0])["iteration"] == 0
    policy = load_policy(out)
    assert policy.config.num_vectors == 0
    assert policy.extra["gps"]["iterations"] == 2


def test_resume_continues_and_equals_a_straight_run(trained, tmp_path):
    out, scenario, _, _ = trained
    three = dataclasses.replace(TINY, iterations=3)
    resumed = tmp_path / "resumed.pt"
    resumed.write_bytes(out.read_bytes())
    state_path(resumed).write_bytes(state_path(out).read_bytes())
    logs = []
    train_policy(scenario, out=resumed, conditions=1, config=three, progress=False,
                 log=logs.append)
    assert logs[0].startswith("resuming") and "iteration 2" in logs[0]
    straight = tmp_path / "straight.pt"
    train_policy(scenario, out=straight, conditions=1, config=three, progress=False,
                 log=lambda m: None)
    a, b = load_policy(resumed).state_dict(), load_policy(straight).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_state_for_other_conditions_is_refused(trained, tmp_path):
    out, scenario, _, _ = trained
    other = tmp_path / "other.pt"
    state_path(other).write_bytes(state_path(out).read_bytes())
    with pytest.raises(ValueError, match="other conditions"):
        train_policy(scenario, out=other, conditions=2, config=TINY, progress=False)


def test_hidden_widths_shape_the_policy_and_a_state_of_other_widths_is_refused(trained,
                                                                               tmp_path):
    out, scenario, _, _ = trained
    one = dataclasses.replace(TINY, iterations=1)
    wide = tmp_path / "wide.pt"
    train_policy(scenario, out=wide, conditions=1, config=one, progress=False,
                 hidden=(16, 16, 16), log=lambda m: None)
    policy = load_policy(wide)
    assert policy.config.hidden == (16, 16, 16)
    assert [m.out_features for m in policy.mlp if isinstance(m, torch.nn.Linear)] == [16, 16, 16, 7]
    other = tmp_path / "other.pt"
    state_path(other).write_bytes(state_path(out).read_bytes())  # a 4x80 state
    with pytest.raises(ValueError, match=r"hidden widths \[80, 80, 80, 80\], not \[16, 16, 16\]"):
        train_policy(scenario, out=other, conditions=1, config=TINY, progress=False,
                     hidden=(16, 16, 16))


def test_keep_iterations_writes_each_iterations_policy_as_it_was(trained, tmp_path):
    """--keep_iterations: the checkpoint after 1 iteration is the policy a
    1-iteration run writes, the one after 2 the final policy; both load and
    say how many iterations made them."""
    out, scenario, _, _ = trained
    kept = tmp_path / "kept.pt"
    train_policy(scenario, out=kept, conditions=1, config=TINY, progress=False,
                 log=lambda m: None, keep_iterations=True)
    assert sorted(p.name for p in tmp_path.glob("kept.it*.pt")) == ["kept.it1.pt", "kept.it2.pt"]
    one = tmp_path / "one.pt"
    train_policy(scenario, out=one, conditions=1, config=dataclasses.replace(TINY, iterations=1),
                 progress=False, log=lambda m: None)
    for checkpoint, reference, iterations in ((iteration_path(kept, 1), one, 1),
                                              (iteration_path(kept, 2), kept, 2)):
        policy = load_policy(checkpoint)
        assert policy.extra["gps"]["iterations"] == iterations
        assert policy.extra["gps"]["config"]["iterations"] == iterations  # as a run that long
        assert policy.extra["task"] == "pour" and policy.extra["gps"]["no_vision"]
        a, b = policy.state_dict(), load_policy(reference).state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a), checkpoint


def test_evaluate_shipped_policy_pours_into_the_brown_mug_at_a_held_out_position(capsys,
                                                                               tmp_path):
    """The shipped policy with its attention, closed loop, brown mug at
    held-out position 0 (32 mm from the nearest training position): more
    almonds in the mug than spilled (measured: 7 in the mug, 1 spilled), and
    a row that adds up."""
    from drake_objattn.tasks.pour.conditions import heldout_positions
    from drake_objattn.timing import EPISODE_S

    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    code = main(["evaluate", "--policy", str(DIAGRAMS.parent / "policies" / "pour.pt"),
                 "--mugs", "brown", "--positions", "1", "--replay_dir", str(tmp_path),
                 "--json", "--quiet"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert not result["no_vision"] and result["attention"].endswith("pour_brown.pt")
    assert result["positions"] == 1 and len(result["rollouts"]) == 1
    row = result["rollouts"][0]
    assert row["mug"] == "brown" and row["position"] == 0
    held_out = heldout_positions(scenario, 1)[0]
    assert row["mug_xy_yaw"] == pytest.approx(held_out, abs=1e-4)
    assert row["in_mug"] + row["spilled"] + row["in_bottle"] == scenario.held.num_almonds == 8
    assert row["in_mug"] > row["spilled"], row
    assert row["success"] is True and not row["terminated"]
    assert result["success"] == {"brown": 1.0} and result["success_overall"] == 1.0
    assert result["almonds_in_mug_mean"] == row["in_mug"]
    assert row["simulated_s"] == pytest.approx(EPISODE_S)
    assert (tmp_path / "pour_brown.html").stat().st_size > 10_000


def test_train_policy_cli_needs_attention_or_no_vision(tmp_path, capsys):
    assert main(["train-policy", "--out", str(tmp_path / "p.pt")]) == 2
    assert "--attention FILE, --rawpixels FILE" in capsys.readouterr().err
    assert main(["train-policy", "--task", "fly", "--no_vision",
                 "--out", str(tmp_path / "p.pt")]) == 2
    assert "not supported (pour, sweep)" in capsys.readouterr().err


def test_shipped_policy_pours_into_the_unseen_pink_mug(capsys, tmp_path):
    """The main job (scripts/run_main.sh): the shipped vision policy and
    attention, closed loop with the real perception, pink mug, held-out
    position 0; writes the replay and the attention overlay."""
    overlay = tmp_path / "att.png"
    code = main(["evaluate", "--policy", str(DIAGRAMS.parent / "policies" / "pour.pt"),
                 "--mugs", "pink", "--positions", "1", "--replay_dir", str(tmp_path),
                 "--overlay", str(overlay), "--quiet"])
    assert code == 0
    out = capsys.readouterr().out
    assert "pour, pink mug at position 0" in out and "success: pink" in out
    assert "SUCCESS" in out, out
    assert overlay.stat().st_size > 1000 and (tmp_path / "pour_pink.html").exists()


def test_evaluate_rejects_bad_inputs_before_simulating(tmp_path, capsys):
    shipped = str(DIAGRAMS.parent / "policies" / "pour_novision.pt")
    assert main(["evaluate", "--policy", shipped, "--mugs", "brown,teal", "--quiet"]) == 2
    assert "unknown mug(s) ['teal']; choose from brown" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:  # argparse's own error
        main(["evaluate", "--policy", shipped, "--positions", "0", "--quiet"])
    assert exit_info.value.code == 2
    assert "--positions: 0 must be in [1, 1000]" in capsys.readouterr().err
    assert main(["evaluate", "--policy", str(tmp_path / "nope.pt"), "--quiet"]) == 2
    assert "nope.pt: file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a policy")
    assert main(["evaluate", "--policy", str(bad), "--quiet"]) == 2
    assert "could not be read" in capsys.readouterr().err


def test_evaluate_rows_do_not_depend_on_the_number_of_workers(trained):
    from drake_objattn.tasks.evaluate_policy import evaluate_policy

    out, scenario, _, _ = trained
    kwargs = dict(mugs=["brown"], positions=2, progress=False)
    one = evaluate_policy(out, scenario, workers=1, **kwargs)
    two = evaluate_policy(out, scenario, workers=2, **kwargs)
    keys = ("mug", "position", "in_mug", "spilled", "in_bottle", "simulated_s")
    assert [[r[k] for k in keys] for r in one["rollouts"]] == \
        [[r[k] for k in keys] for r in two["rollouts"]]
    assert two["workers"] == 2
    # --first_position 1: position 1 of the same draw, the same row
    later = evaluate_policy(out, scenario, workers=1, **{**kwargs, "positions": 1},
                            first_position=1)
    assert later["first_position"] == 1 and later["positions"] == 1
    assert [[r[k] for k in keys + ("mug_xy_yaw",)] for r in later["rollouts"]] == \
        [[r[k] for k in keys + ("mug_xy_yaw",)] for r in one["rollouts"][1:]]
    for row in one["rollouts"]:  # the tiny policy's rows add up too
        assert row["in_mug"] + row["spilled"] + row["in_bottle"] == scenario.held.num_almonds
        assert row["success"] == (row["in_mug"] > row["spilled"])


def test_plots_of_the_gps_history_and_the_success(trained, tmp_path):
    from browser import image_is_blank, load_rgb
    from drake_objattn.plots import plot_gps_history, plot_success

    _, _, summary, _ = trained
    history = plot_gps_history(summary["history"], tmp_path / "gps.png")
    result = {"success": {"brown": 1.0, "pink": 0.5}, "no_vision": False, "positions": 8}
    bars = plot_success(result, tmp_path / "success.png")
    for path in (history, bars):
        assert not image_is_blank(load_rgb(path)), path


def test_evaluate_pours_into_a_container_mesh_without_mugs(capsys, tmp_path):
    """A scenario whose target is a mesh (the brown mug written as OBJ,
    `container: true`): `objattn evaluate` takes that target, no --mugs;
    rows and cells are keyed by its name; --mugs is refused."""
    import yaml

    from drake_objattn.world import shapes
    from drake_objattn.world.objects import write_object_mesh

    raw = yaml.safe_load((DIAGRAMS / "pour.yaml").read_text())
    (target,) = [o for o in raw["objects"] if o.get("role", "target") == "target"]
    target.update(kind="mesh", name="vessel")
    target.pop("variant", None)
    target["mesh"] = {"path": str(write_object_mesh(shapes.make_mug("brown"))),
                      "container": True, "mass": 0.32}
    path = tmp_path / "pour_mesh.yaml"
    path.write_text(yaml.safe_dump(raw))
    shipped = str(DIAGRAMS.parent / "policies" / "pour.pt")
    code = main(["evaluate", "--policy", shipped, "--scenario_file", str(path),
                 "--positions", "1", "--json", "--quiet"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    (row,) = result["rollouts"]
    assert row["mug"] == "vessel" and list(result["cells"]) == ["vessel"]
    assert row["in_mug"] + row["spilled"] + row["in_bottle"] == 8
    assert row["in_mug"] > row["spilled"], row  # the shipped pour fills the mesh's cavity
    assert main(["evaluate", "--policy", shipped, "--scenario_file", str(path),
                 "--mugs", "pink", "--quiet"]) == 2
    assert "target 'vessel' is a mesh, not a mug" in capsys.readouterr().err


def test_gps_rollouts_in_workers_give_the_same_policy(trained, tmp_path):
    """Each iteration's rollouts (local controllers, then the global policy
    on policy) through executor.map_jobs in 2 spawned workers: the noise is
    drawn in the parent in the serial order, so the policy is the same."""
    out, scenario, summary, _ = trained
    two = tmp_path / "two_workers.pt"
    parallel = train_policy(scenario, out=two, conditions=1, config=TINY, progress=False,
                            log=lambda m: None, workers=2)
    assert parallel["executor"] == "spawn" and parallel["workers"] == 2
    assert [r["cost"] for r in parallel["history"]] == [r["cost"] for r in summary["history"]]
    a, b = load_policy(out).state_dict(), load_policy(two).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_raw_pixel_policy_trains_on_the_first_frames_points_and_evaluates(tmp_path, capsys):
    """train-policy --rawpixels, tiny: the condition's held observation is the
    shipped conv layers' feature points of its first frame; the policy file
    carries those layers and `evaluate` runs it closed loop from the file alone."""
    import numpy as np

    from conftest import ROOT
    from drake_objattn.gps.policy_net import PolicyConfig
    from drake_objattn.perception.raw_pixels import load_rawpixels
    from drake_objattn.pretraining.mug_renderer import MugRenderer

    raw = ROOT / "models" / "perception" / "rawpixels_brown.pt"
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    out = tmp_path / "raw.pt"
    summary = train_policy(scenario, out=out, rawpixels=raw, conditions=1, config=TINY,
                           progress=False, log=lambda m: None)
    assert not summary["no_vision"] and summary["rawpixels"] == str(raw)
    policy = load_policy(out)
    assert policy.config == PolicyConfig(num_vectors=0, hidden=(40, 40), feature_dim=64)
    from drake_objattn.tasks.pour.conditions import condition_positions

    spot = condition_positions(scenario, 1)[0]  # exact (the summary's is rounded)
    renderer = MugRenderer(scenario)  # the same first frame, rendered independently
    expected = load_rawpixels(raw).points_of_frame(renderer.render(*spot))
    np.testing.assert_allclose(summary["conditions"][0]["nu_first"], expected, atol=1e-3)
    assert main(["evaluate", "--policy", str(out), "--mugs", "brown", "--positions", "1",
                 "--replay_dir", "none", "--quiet", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["raw_pixels"] and not result["no_vision"] and result["attention"] is None
    assert result["cells"]["brown"]["n"] == 1


def test_evaluate_with_a_distractor_counts_its_almonds_and_redraws_it(tmp_path):
    """--redraw_layout: the distractor moves with each position (its own
    seed per position, recorded); rows count the almonds in it; the replay
    opens on the target mug."""
    import numpy as np

    from drake_objattn.replay_view import camera_pose_in_html
    from drake_objattn.tasks.evaluate_policy import evaluate_policy
    from drake_objattn.tasks.pour.conditions import layout_seed

    scenario = load_scenario(filename=DIAGRAMS / "pour_distractor_bw.yaml")
    result = evaluate_policy(DIAGRAMS.parent / "policies" / "pour_novision.pt", scenario,
                             positions=2, replay_dir=tmp_path, progress=False,
                             redraw_layout=True)
    rows = result["rollouts"]
    assert [r["layout_seed"] for r in rows] == [layout_seed(1, 0), layout_seed(1, 1)]
    assert len({r["layout_seed"] for r in rows} | {1}) == 3 and result["redraw_layout"]
    for r in rows:
        assert set(r["in_others"]) == {"distractor_mug"}
        assert r["in_distractor"] == r["in_others"]["distractor_mug"] <= r["spilled"]
        assert r["in_mug"] + r["spilled"] + r["in_bottle"] == 8
        assert r["received"] in ("mug", "distractor_mug", None)
    cell = result["cells"]["brown"]
    assert cell["correct_mug"]["n"] == 2 and sum(cell["received"].values()) == 2
    camera, target = camera_pose_in_html((tmp_path / "pour_brown.html").read_text())
    np.testing.assert_allclose(target[:2], rows[0]["mug_xy_yaw"][:2], atol=0.03)


def test_evaluate_on_the_sweep_policys_own_training_layout(capsys):
    """--training_layouts evaluates at the layouts the policy's file records
    for its GPS conditions: layout 0 of the shipped sweep policy, which it
    sweeps (measured: the orange's centre 13.7 cm behind the lip)."""
    policy = DIAGRAMS.parent / "policies" / "sweep.pt"
    recorded = load_policy(policy).extra["gps"]["conditions"][0]["layout"]
    assert main(["evaluate", "--policy", str(policy), "--scenario_file",
                 str(DIAGRAMS / "sweep.yaml"), "--training_layouts", "--positions", "1",
                 "--replay_dir", "none", "--json", "--quiet"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["layouts"] == "training" and result["position_seed"] is None
    row = result["rollouts"][0]
    assert row["layout"] == pytest.approx(recorded, abs=1e-4)
    assert row["nearest_training_mm"] == 0.0
    assert row["success"] is True and row["behind_lip_m"] > 0.0
