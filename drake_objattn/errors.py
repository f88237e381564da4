"""User mistakes as one-line errors (no pydrake, no torch: imported first).

`UserError` is what a command raises for input it cannot use; `objattn`
prints it as one line and exits with 2 (argparse's convention). The checks
here run before any work starts: finiteness and ranges of command-line
numbers, and whether an output location can be written.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path


class UserError(ValueError):
    """Input the program cannot use; the message names the key or file, the
    value and what is allowed."""


def finite_float(text: str) -> float:
    """argparse type: a finite number (NaN and infinity are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def scale_list(text: str) -> tuple:
    """argparse type: comma-separated uniform scales, each in [0.5, 1.5]."""
    values = []
    for item in text.split(","):
        value = finite_float(item.strip())
        if not 0.5 <= value <= 1.5:
            raise argparse.ArgumentTypeError(f"scale {value!r} must be in [0.5, 1.5]")
        values.append(value)
    return tuple(values)


def layer_widths(text: str) -> tuple:
    """argparse type: comma-separated hidden-layer widths, each in [1, 4096]."""
    values = []
    for item in text.split(","):
        try:
            value = int(item.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"layer width {item.strip()!r} is not an "
                                             "integer") from None
        if not 1 <= value <= 4096:
            raise argparse.ArgumentTypeError(f"layer width {value} must be in [1, 4096]")
        values.append(value)
    return tuple(values)


def float_tuple(count: int, bound: float, what: str):
    """argparse type: `count` comma-separated finite numbers, each of
    magnitude below `bound`; `what` names them in the error."""

    def parse(text: str) -> tuple:
        items = text.split(",")
        if len(items) != count:
            raise argparse.ArgumentTypeError(f"{text!r} must be {count} comma-separated "
                                             f"numbers {what}")
        values = tuple(finite_float(item.strip()) for item in items)
        for value in values:
            if not abs(value) < bound:
                raise argparse.ArgumentTypeError(f"{value:g} in {text!r} must lie within "
                                                 f"{bound:g} ({what})")
        return values

    parse.__name__ = "numbers"
    return parse


def float_in(low: float, high: float):
    """argparse type: a finite number in [low, high]."""

    def parse(text: str) -> float:
        value = finite_float(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value:g} must be in [{low:g}, {high:g}]")
        return value

    parse.__name__ = "number"
    return parse


def int_at_least(low: int, high: int | None = None, why: str = ""):
    """argparse type: an integer in [low, high]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low or (high is not None and value > high):
            allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
            raise argparse.ArgumentTypeError(f"{value} must be {allowed}" + (f" ({why})" if why else ""))
        return value

    parse.__name__ = "integer"
    return parse


def check_output_file(path, option: str) -> Path:
    """Refuses an output file path that cannot be written: a directory, a
    parent that is a file, or a directory that cannot be created or written.
    Nothing is created."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{option} {path}: is a directory; give a file path")
    _check_writable_dir(path.parent if str(path.parent) else Path("."), option, path)
    if path.exists() and not os.access(path, os.W_OK):
        raise UserError(f"{option} {path}: the file exists and is not writable")
    return path


def check_output_dir(path, option: str) -> Path:
    """Refuses an output directory that is a file or cannot be created/written."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"{option} {path}: exists and is not a directory")
    _check_writable_dir(path, option, path)
    return path


def _check_writable_dir(directory: Path, option: str, target: Path) -> None:
    """The nearest existing ancestor of `directory` must be a writable directory."""
    probe = directory
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise UserError(f"{option} {target}: {probe} is a file, not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise UserError(f"{option} {target}: the directory {probe} is not writable")
    try:  # the real test (root passes os.access everywhere; /proc, read-only mounts)
        fd, tmp = tempfile.mkstemp(dir=probe, prefix=".objattn-probe-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise UserError(f"{option} {target}: cannot write in {probe} ({exc.strerror})") from None


def check_input_file(path, option: str) -> Path:
    """An input file must exist and be a regular file."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"{option} {path}: file not found")
    if not path.is_file():
        raise UserError(f"{option} {path}: is not a regular file")
    return path
