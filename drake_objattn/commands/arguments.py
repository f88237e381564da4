"""The arguments every `objattn` command group shares: the scenario
(--scenario_file / --scenario_name / --scenario_text) and where rollouts run
(--workers / --executor / --ray_address). The argument types (bounded
numbers, lists, files) are in errors.py."""

from __future__ import annotations

import argparse
from pathlib import Path

from drake_objattn.errors import int_at_least


def add_scenario_args(parser: argparse.ArgumentParser) -> None:
    from drake_objattn.resources import scenario_path

    parser.add_argument("--scenario_file", type=Path, default=scenario_path("pour"),
                        help="scenario YAML file, relative to the working directory "
                             "(default: the shipped diagrams/pour.yaml)")
    parser.add_argument("--scenario_name", default=None,
                        help="top-level key of the scenario inside the file, if it holds several")
    parser.add_argument("--scenario_text", default=None,
                        help="inline YAML scenario; replaces --scenario_file")


def add_executor_args(parser: argparse.ArgumentParser, *, workers: bool = True) -> None:
    """--workers, --executor, --ray_address of the commands that run rollouts."""
    if workers:
        parser.add_argument("--workers", type=int_at_least(1, 64), default=1,
                            help="run the jobs in this many processes (2 on this machine's "
                                 "2 cores)")
    parser.add_argument("--executor", choices=("inprocess", "spawn", "ray"), default=None,
                        help="how the jobs run: in this process, in spawned processes, or as "
                             "Ray tasks (default: in-process for 1 worker, spawned for more)")
    parser.add_argument("--ray_address", default=None,
                        help="with --executor ray: join this Ray cluster (e.g. HEAD:6379, or "
                             "'auto'); without it a local Ray starts with --workers CPUs")


def add_report_args(parser: argparse.ArgumentParser) -> None:
    """--json (the result as one line of JSON on stdout) and --quiet (no
    progress bars)."""
    parser.add_argument("--json", action="store_true", help="one-line JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def load_scenario_args(args):
    """The Scenario the command's scenario arguments name."""
    from drake_objattn.scenario import load_scenario

    if args.scenario_text is not None:
        return load_scenario(text=args.scenario_text, name=args.scenario_name)
    return load_scenario(filename=args.scenario_file, name=args.scenario_name)
