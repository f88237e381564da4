"""The objattn command: robot-info figures, simulate artifacts, clear errors."""

import json

import cv2
import numpy as np

from drake_objattn.cli import main

from browser import image_is_blank, load_rgb, require_browser, screenshot_html
from conftest import DIAGRAMS


def test_robot_info_json(capsys):
    assert main(["robot-info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    names = [j["name"] for j in info["actuated_joints"]]
    assert names == ["r_shoulder_pan_joint", "r_shoulder_lift_joint", "r_upper_arm_roll_joint",
                     "r_elbow_flex_joint", "r_forearm_roll_joint", "r_wrist_flex_joint",
                     "r_wrist_roll_joint"]
    assert [j["effort_limit"] for j in info["actuated_joints"]] == [30, 30, 30, 30, 30, 10, 10]
    assert info["actuated_joints"][4]["lower"] is None  # continuous forearm roll
    np.testing.assert_allclose(info["tool_frame_in_torso_at_q0"]["xyz"], [1.001, -0.188, 0.0], atol=1e-6)
    camera = info["head_camera"]
    assert (camera["width"], camera["height"]) == (320, 240)
    np.testing.assert_allclose(camera["horizontal_fov_deg"], 45.0, atol=1e-6)
    np.testing.assert_allclose(camera["fx"], 160 / np.tan(np.deg2rad(22.5)), rtol=1e-9)
    # The camera is above the table, looking down at it.
    assert camera["X_WC"]["xyz"][2] > 1.0


def test_simulate_writes_replay_and_image(tmp_path, capsys):
    html, png = tmp_path / "replay.html", tmp_path / "rgb.png"
    code = main(["simulate", "--scenario_file", str(DIAGRAMS / "pour.yaml"), "--duration", "0.3",
                 "--record", str(html), "--save_image", str(png), "--quiet", "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["meshcat_html"] == str(html) and summary["rgb_image"] == str(png)
    assert html.stat().st_size > 100_000  # three.js and the scene are inlined
    image = cv2.imread(str(png))
    assert image.shape == (240, 320, 3) and image.std() > 10
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temp files


def test_recorded_replay_renders_in_headless_chromium(tmp_path):
    require_browser()
    html = tmp_path / "replay.html"
    assert main(["simulate", "--duration", "0.2", "--record", str(html), "--quiet"]) == 0
    shot = screenshot_html(html, tmp_path / "shot.png", width=640, height=480, wait_s=2.0)
    rgb = load_rgb(shot)
    assert not image_is_blank(rgb)
    # The table top colour (0.82, 0.78, 0.70) or its shading shows somewhere.
    beige = (np.abs(rgb.astype(int) - [200, 190, 170]).max(axis=-1) < 45).sum()
    assert beige > 500, f"only {beige} table-coloured pixels in the replay screenshot"


def test_bad_scenario_is_a_clear_cli_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera: {widht: 3}\n")
    assert main(["simulate", "--scenario_file", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "camera.widht" in err


def test_train_policy_gives_the_sweep_its_own_recipe(tmp_path, monkeypatch, capsys):
    """--task sweep trains with SWEEP_RECIPE (layouts, samples, iterations,
    network, S-step) unless a flag says otherwise; the pour with 8 conditions,
    MdgpsConfig's defaults and the paper's 4x80 (train_policy itself
    replaced: only what it receives is checked)."""
    import drake_objattn.tasks.train_policy as tp
    from drake_objattn.gps.mdgps_state import MdgpsConfig
    from drake_objattn.tasks.sweep.gps import SWEEP_RECIPE

    seen = []
    monkeypatch.setattr(tp, "train_policy", lambda scenario, **kw: seen.append(kw) or {})
    out = str(tmp_path / "p.pt")
    assert main(["train-policy", "--task", "sweep", "--no_vision", "--out", out, "--json"]) == 0
    assert main(["train-policy", "--task", "sweep", "--no_vision", "--train_steps", "7",
                 "--conditions", "3", "--hidden", "20,20", "--keep_iterations",
                 "--dynamics_mean_residual", "--out", out, "--json"]) == 0
    assert main(["train-policy", "--task", "pour", "--no_vision", "--out", out, "--json"]) == 0
    assert main(["train-policy", "--task", "sweep", "--no_vision", "--teacher", "plan",
                 "--init_var", "0.5", "--out", out, "--json"]) == 0
    capsys.readouterr()

    def recipe(kw):
        c = kw["config"]
        return (kw["conditions"], c.samples, c.iterations, kw["hidden"], c.first_train_steps,
                c.train_steps)

    defaults = MdgpsConfig()
    sweep = tuple(SWEEP_RECIPE[k] for k in ("conditions", "samples", "iterations", "hidden",
                                            "first_train_steps", "train_steps"))
    assert sweep == (60, 5, 1, (160, 160, 160, 160), 20000, 5000)
    assert [recipe(kw) for kw in seen] == [
        sweep, (3, *sweep[1:3], (20, 20), 20000, 7),
        (8, defaults.samples, defaults.iterations, None, defaults.first_train_steps,
         defaults.train_steps), sweep]
    assert [kw["keep_iterations"] for kw in seen] == [False, True, False, False]
    assert [kw["config"].dynamics_mean_residual for kw in seen] == [False, True, False, False]
    # The sweep's nominal: the searching teacher's (SWEEP_RECIPE), the plan's with --teacher plan.
    from drake_objattn.tasks.sweep.plan_variants import ROBUST_SEARCH, PlanSearch

    assert SWEEP_RECIPE["teacher"] == "search"
    assert [kw["plan_search"] for kw in seen] == [PlanSearch(), PlanSearch(), None, None]
    assert [kw["config"].init_var for kw in seen] == [defaults.init_var] * 3 + [0.5]
    # --teacher robust: the variants that sweep ranked by their noisy rollouts.
    seen.clear()
    assert main(["train-policy", "--task", "sweep", "--no_vision", "--teacher", "robust",
                 "--freeze_controllers", "--out", out, "--json"]) == 0
    assert [kw["plan_search"] for kw in seen] == [ROBUST_SEARCH]
    assert seen[0]["config"].freeze_controllers and not defaults.freeze_controllers
    assert ROBUST_SEARCH.draws > 0 and ROBUST_SEARCH.noise > 0


def test_every_subcommand_has_its_function():
    """Each subcommand's parser names the function that runs it (a parser
    without one would end `objattn X` in an AttributeError)."""
    from drake_objattn.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    missing = [name for name, p in sub.choices.items() if not callable(p.get_default("func"))]
    assert not missing and len(sub.choices) >= 14, missing


def test_the_command_ends_after_its_exit_handlers_with_its_exit_code(tmp_path):
    """cli.entry (`objattn`, `python -m drake_objattn.cli`) skips the
    interpreter's teardown but not the exit handlers (the kept workers are
    ended there), and keeps the exit code and every line printed."""
    import subprocess
    import sys

    marker = tmp_path / "exit_handler_ran"
    script = (f"import atexit, pathlib, sys\n"
              f"atexit.register(pathlib.Path({str(marker)!r}).touch)\n"
              "from drake_objattn import cli\n"
              "sys.argv = ['objattn', *sys.argv[1:]]\n"
              "print('before', flush=False)\n"
              "cli.entry()\n"
              "print('never printed')\n")
    done = subprocess.run([sys.executable, "-c", script, "evaluate", "--policy",
                           str(tmp_path / "missing.pt")], capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 2
    assert done.stdout == "before\n"
    assert "objattn evaluate: error" in done.stderr and "missing.pt" in done.stderr
    assert marker.exists()
