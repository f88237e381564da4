"""The `objattn` command.

    objattn simulate --scenario_file diagrams/pour.yaml --duration 2 \\
        --record results/pour.html --save_image results/pour_rgb.png
    objattn robot-info --json
    objattn draw-diagram --scenario_file diagrams/pour.yaml --out diagrams/pour.svg
    objattn pretrain-proposals            # reproduces models/perception/region_proposer.pt
    objattn pretrain-rawpixels            # reproduces models/perception/rawpixels_brown.pt
    objattn eval-proposals --json         # recall@10/30 per family, vs a depth baseline
    objattn show-proposals --scenario_file diagrams/pour_clutter.yaml --out proposals.png

Every command takes the scenario as --scenario_file (YAML path), optionally
--scenario_name (a top-level key in that file) or --scenario_text (inline
YAML, overriding the file).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drake_objattn.errors import (
    UserError,
    check_input_file,
    check_output_dir,
    check_output_file,
)


def build_parser() -> argparse.ArgumentParser:
    from drake_objattn.commands import attention, perception, policy, scene

    parser = argparse.ArgumentParser(prog="objattn", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    for group in (scene, perception, attention, policy):
        group.add_parsers(sub)
    for p in sub.choices.values():
        p.add_argument("--debug", action="store_true",
                       help="show the Python traceback of an error (for bug reports)")
    return parser


#: (option attribute, "file" | "dir") of each command's outputs: checked
#: before any work starts, so that a bad location loses no results.
OUTPUTS = {
    "simulate": [("record", "file"), ("save_image", "file")],
    "draw-diagram": [("out", "file")],
    "pretrain-proposals": [("out", "file"), ("data_dir", "dir")],
    "pretrain-rawpixels": [("out", "file")],
    "show-proposals": [("out", "file")],
    "collect-demos": [("out", "file")],
    "train-attention": [("out", "file")],  # and its checkpoint <out>.checkpoint beside it
    "show-attention": [("out", "file"), ("record", "file")],
    "train-policy": [("out", "file"), ("plot", "file")],
    "evaluate": [("replay_dir", "dir"), ("overlay", "file"), ("plot", "file")],
}


#: Input files of each command (must exist and be files).
INPUTS = {
    "eval-proposals": ["weights"],
    "show-proposals": ["weights"],
    "train-attention": ["demos", "init", "init_crop"],
    "eval-attention": ["attention", "along_policy"],
    "show-attention": ["attention"],
    "train-policy": ["attention", "rawpixels"],
    "evaluate": ["policy", "attention"],
}


def _interrupted_note(args) -> str:
    """What a Ctrl-C kept, and how to go on (from what is on disk now)."""
    cmd = args.command
    if cmd == "train-attention":
        checkpoint = Path(f"{args.out}.checkpoint")
        if checkpoint.is_file():
            return (f"the training checkpoint {checkpoint} (saved every 500 steps) is kept; run "
                    "the same command again to resume from it")
        return (f"{args.out} was not written and no checkpoint was saved yet (one is saved "
                "every 500 steps); running the command again starts afresh")
    if cmd == "train-policy":
        state = Path(f"{args.out}.gps_state.pt")
        if state.is_file():
            return (f"the finished MDGPS iterations are kept in {state}; run the same command "
                    "again to continue")
        return f"{args.out} was not written and no iteration had finished; nothing to resume"
    if cmd == "pretrain-proposals":
        return (f"the rendered shards and the last epoch's checkpoint in {args.data_dir} (if any) "
                "are kept; run the same command again to resume")
    if cmd == "pretrain-rawpixels":
        return (f"the rendered images (in the cache) and the last epoch's checkpoint "
                f"{args.out}.checkpoint (if any) are kept; run the same command again to resume")
    if cmd == "collect-demos":
        return f"{args.out} was not written (the demos are written when all are recorded)"
    return "no output was written; run the command again to start over"


def precheck(args) -> None:
    """Checks that need no scenario and no model: option combinations, and
    that inputs exist and outputs can be written (before any work starts)."""
    from drake_objattn.commands.attention import feature_config, parse_box
    from drake_objattn.commands.policy import check_policy_inputs

    cmd = args.command
    if cmd == "evaluate" and str(args.replay_dir).lower() == "none":
        args.replay_dir = None
    if cmd == "simulate" and args.duration is not None:
        from drake_objattn.scenario import MAX_DURATION

        if not 0 <= args.duration <= MAX_DURATION:
            raise UserError(f"--duration {args.duration:g} must be in [0, {MAX_DURATION:g}] s")
    if cmd == "collect-demos":
        feature_config(args.features)
    if cmd == "pretrain-rawpixels" and not args.heldout < args.num_images:
        raise UserError(f"--heldout {args.heldout} must be below --num_images {args.num_images}")
    if cmd == "train-attention":
        if args.names is not None:
            names = args.names.split(",")
            if len(names) != args.vectors or not all(names) or len(set(names)) != len(names):
                raise UserError(f"--names {args.names!r} must be {args.vectors} distinct non-empty "
                                f"name(s), one per vector (--vectors {args.vectors})")
        if args.init_crop is not None:
            if args.box is None:
                raise UserError("--init_crop needs --box x0,y0,x1,y1")
            parse_box(args.box)
        elif args.box is not None:
            raise UserError(f"--box {args.box!r} is used with --init_crop only")
        wanted = (args.init_crop is not None) + len(args.init_object or [])
        if wanted > args.vectors:
            raise UserError(f"{wanted} init crops/objects for --vectors {args.vectors}")
    if cmd == "train-policy":
        from drake_objattn.tasks.train_policy import PROBLEMS

        if args.task not in PROBLEMS:
            raise UserError(f"--task {args.task!r} is not supported ({', '.join(PROBLEMS)})")
        check_policy_inputs(args)
    if cmd in ("eval-attention", "evaluate") and getattr(args, "targets", None) is not None:
        targets = args.targets.split(",")
        if not all(targets) or len(set(targets)) != len(targets):
            raise UserError(f"--targets {args.targets!r} must be distinct non-empty object names")
    if cmd == "paper-table" and args.rows is not None:
        from drake_objattn.paper_table import ROWS

        known = [row.key for row in ROWS]
        unknown = [k for k in args.rows.split(",") if k not in known]
        if unknown:
            raise UserError(f"--rows {args.rows!r}: unknown row(s) {', '.join(unknown)}; choose "
                            f"from {', '.join(known)}")
    if hasattr(args, "executor"):
        from drake_objattn import executor

        executor.configure(args.executor, args.ray_address)  # no Ray: one line, exit 2
    for attr in INPUTS.get(cmd, []):
        value = getattr(args, attr, None)
        for path in value if isinstance(value, list) else [value]:
            if path is not None:
                check_input_file(path, f"--{attr}")
    for attr, kind in OUTPUTS.get(cmd, []):
        value = getattr(args, attr, None)
        if value is not None:
            (check_output_file if kind == "file" else check_output_dir)(value, f"--{attr}")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    args = build_parser().parse_args(argv)
    from drake_objattn.provenance import record_command, recorded_command_ends

    record_command(argv)  # the made_by of every artifact this run saves
    try:
        return _run(args, debug)
    finally:  # main() called in a process that goes on (tests, notebooks) stamps nothing later
        recorded_command_ends()


def _run(args, debug: bool) -> int:
    from drake_objattn.scenario import ScenarioError

    if debug:  # tracebacks shown: nothing is caught
        precheck(args)
        _prestart(args)
        return args.func(args)
    try:
        precheck(args)
        _prestart(args)
        return args.func(args)
    except KeyboardInterrupt:
        print(f"\nobjattn {args.command}: interrupted: {_interrupted_note(args)}", file=sys.stderr)
        return 130
    except (ScenarioError, UserError, FileNotFoundError, ValueError) as e:
        print(f"objattn {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:  # permission, disk full, ... while writing or reading a file
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"objattn {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


def _prestart(args) -> None:
    """A command's work that may start once its inputs passed `precheck`,
    beside its own (evaluate: the rollout workers' start-up)."""
    prestart = getattr(args, "prestart", None)
    if prestart is not None:
        prestart(args)


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def entry() -> None:
    """The `objattn` command (and ``python -m drake_objattn.cli``): `main`,
    then the process ends once its exit handlers ran (the kept workers
    ended, logs flushed), without the interpreter's own teardown of torch
    and pydrake, which takes another 0.5-1 s after the work is done."""
    import atexit
    import os

    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    entry()
