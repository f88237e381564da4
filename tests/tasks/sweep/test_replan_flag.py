"""benchmarks/expert_sweep.py --teacher: the plan teacher's flags are refused with the replan one."""

import subprocess
import sys

from conftest import ROOT


def test_replan_teacher_refuses_the_plan_teachers_flags():
    for flags in (["--clear_table"], ["--orange_error", "0,0.01"]):
        run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "expert_sweep.py"),
                              "--teacher", "replan", *flags], capture_output=True, text=True,
                             timeout=120)
        assert run.returncode == 2
        last = run.stderr.strip().splitlines()[-1]
        assert "--clear_table and --orange_error are the plan teacher's" in last, run.stderr


def test_unknown_teacher_is_an_argparse_error():
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "expert_sweep.py"),
                          "--teacher", "mpc"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "invalid choice: 'mpc'" in run.stderr


def test_the_test_split_is_refused_with_the_training_layouts():
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "expert_sweep.py"),
                          "--split", "test", "--training_layouts", "policies/sweep.pt"],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert run.returncode == 2
    assert "--split chooses held-out layouts" in run.stderr.strip().splitlines()[-1], run.stderr


def test_the_split_names_its_layouts_and_changes_them():
    """--split test draws the paper table's layouts, not the design ones."""
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.sweep.conditions import heldout_poses

    scenario = load_scenario(filename=ROOT / "diagrams" / "sweep.yaml")
    assert heldout_poses(scenario, 2, split="test") != heldout_poses(scenario, 2)
