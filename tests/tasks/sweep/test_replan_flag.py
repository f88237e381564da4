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
