"""Where a learned artifact came from: the repository command that made it.

`objattn` records its own command line once per run (`record_command`, from
cli.main); every artifact saved through torch_io.save_payload in that run
carries it as ``extra["made_by"] = {"command": "objattn ...", "commit": ...}``.
The command keeps paths as the user gave them, relative ones as they are and
absolute ones by their file name alone, so no file names a machine's
folders; the commit is the checkout's HEAD (None outside a git checkout).
"""

from __future__ import annotations

import os
import shlex
import subprocess
from pathlib import Path

_RECORDED: dict = {}


def portable_path(arg) -> str:
    """`arg` as it may be written down: an absolute path relative to the
    working folder when it lies inside it, else its last component (no
    machine's folders in what is saved or printed)."""
    arg = str(arg)
    if os.path.isabs(arg):
        try:
            rel = os.path.relpath(arg)
        except ValueError:
            return os.path.basename(arg)
        return rel if not rel.startswith("..") else os.path.basename(arg)
    return arg


def record_command(argv: list[str], program: str = "objattn") -> None:
    """Remembers `program argv...` as this process's command."""
    _RECORDED["command"] = shlex.join([program, *(portable_path(a) for a in argv)])
    _RECORDED.pop("commit", None)


def recorded_command_ends() -> None:
    """Forgets the recorded command: what this process saves from now on
    names no command."""
    _RECORDED.clear()


def checkout_commit() -> str | None:
    """HEAD of the git checkout this package runs from, or None."""
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return out or None


def made_by() -> dict | None:
    """{"command", "commit"} of this process's recorded command, or None."""
    if "command" not in _RECORDED:
        return None
    if "commit" not in _RECORDED:
        _RECORDED["commit"] = checkout_commit()
    return {"command": _RECORDED["command"], "commit": _RECORDED["commit"]}


def script_made_by(script: str | Path, argv: list[str]) -> dict:
    """{"command", "commit"} of a repository script run as `python SCRIPT
    argv...` (a benchmark printing a result JSON): the script by its path in
    the checkout, the arguments as portable as record_command keeps them."""
    root = Path(__file__).resolve().parent.parent
    path = Path(script).resolve()
    try:
        name = path.relative_to(root).as_posix()
    except ValueError:
        name = path.name
    return {"command": shlex.join(["python", name, *(portable_path(a) for a in argv)]),
            "commit": checkout_commit()}
