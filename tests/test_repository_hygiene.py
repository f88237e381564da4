"""The repository speaks only of itself: no numbered work sessions, no
absolute paths of the machine a file was made on, no issue numbers and no
folders beside the checkout, neither in a tracked text file nor in the
metadata of a tracked weights file (.pt)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: a numbered work session, or a range of them ("sessions" followed by two
#: numbers and a dash); not "sessionid" nor pytest's scope="session".
SESSION = re.compile(r"\bsessions?\s+\d+(?:\s*[-\u2013]\s*\d+)?", re.IGNORECASE)
#: the work and root folders, a user's home folder, a file in the temporary
#: folder, a Windows drive; only where a path starts (not inside a word, a
#: URL or a relative path).
MACHINE_PATH = re.compile(
    r"(?<![\w./~-])(?:/(?:work|root)/|/home/[\w.-]+/|/tmp/[\w.-]|[A-Za-z]:\\[\w.-])")
#: a numbered issue of a tracker, one or several: the repository speaks of
#: itself, not of how it was planned.
ISSUE = re.compile(r"\bissues?\s+#?\d+", re.IGNORECASE)
#: a folder beside the checkout, which a user of the repository does not have
OUTSIDE = re.compile(r"(?<![\w.])(?:\.\./)+(?:shared|paper)/")
PATTERNS = (("a work session", SESSION), ("a machine path", MACHINE_PATH),
            ("an issue number", ISSUE), ("a path outside the repository", OUTSIDE))


def scan_text(text: str) -> list[tuple[int, str, str]]:
    """(line number, what, the matched text) of every finding in `text`."""
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        for what, pattern in PATTERNS:
            found += [(number, what, m.group(0)) for m in pattern.finditer(line)]
    return found


def metadata_strings(value, where: str = ""):
    """(key path, string) of every string in a loaded .pt payload, tensors skipped."""
    if isinstance(value, str):
        yield where, value
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from metadata_strings(key, f"{where}[key]") if isinstance(key, str) else ()
            yield from metadata_strings(item, f"{where}[{key!r}]")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from metadata_strings(item, f"{where}[{i}]")


def _tracked(*patterns: str) -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--", *patterns], cwd=ROOT,
                             capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / p for p in out.decode().split("\0") if p]


def test_scan_finds_planted_lines_and_spares_look_alikes():
    planted = "\n".join([
        "fine",
        "measured in Sess" + "ion 14 on two cores",
        "# see sess" + "ions 16-18",
        "cd /wo" + "rk/exp/s9 && python x.py",
        "cache at /tm" + "p/objattn_cache",
        "home /ho" + "me/alice/data",
        "root /ro" + "ot/.cache/x",
        "windows " + "C:" + "\\Users\\x",
        "as iss" + "ue 12 reports",
        "see ../sha" + "red/design/ARCHITECTURE.md",
    ])
    found = scan_text(planted)
    assert [n for n, _, _ in found] == [2, 3, 4, 5, 6, 7, 8, 9, 10]
    assert found[7][1:] == ("an issue number", "iss" + "ue 12")
    assert found[8][1] == "a path outside the repository"
    assert found[0] == (2, "a work session", "Sess" + "ion 14")
    assert found[1][2] == "sess" + "ions 16-18"
    assert {what for _, what, _ in found[2:7]} == {"a machine path"}
    segment = "wo" + "rk"
    benign = "\n".join([
        '@pytest.fixture(scope="session")',
        "sessionid 3, a session-scoped fixture, session_4",
        # a URL's and a relative folder's "work/" are no machine path (built
        # from parts so that this file holds none of the strings it tests)
        " and ".join(["https://example.org/" + segment + "/x", "docs/" + segment + "/",
                      "~/" + "tmp/x"]),
        "a bare /tmp/ is not a path; /tmpfile neither",
        "objattn --x 1e-3",
        "tissue 3, an issue of 2 lines, [up](../README.md)",
    ])
    assert scan_text(benign) == []


def test_metadata_strings_reach_nested_values():
    payload = {"format": "x/1", "extra": {"demos": ["a.hdf5", "/wo" + "rk/b.hdf5"],
                                           "n": 3, "nested": {"k": ("session " + "2",)}}}
    strings = dict(metadata_strings(payload))
    assert strings["['extra']['demos'][1]"] == "/wo" + "rk/b.hdf5"
    assert strings["['extra']['nested']['k'][0]"] == "session " + "2"


def test_tracked_text_files_speak_only_of_the_repository():
    problems = []
    for path in _tracked():
        if path.suffix == ".pt" or not path.is_file():
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue  # binary
        for number, what, text in scan_text(data.decode("utf-8", errors="replace")):
            problems.append(f"{path.relative_to(ROOT)}:{number}: {what}: {text!r}")
    assert not problems, "\n".join(problems)


def test_tracked_weight_files_metadata_speaks_only_of_the_repository():
    import torch

    problems = []
    for path in _tracked("*.pt"):
        payload = torch.load(path, map_location="cpu", weights_only=True)
        for where, text in metadata_strings(payload):
            for _, what, match in scan_text(text):
                problems.append(f"{path.relative_to(ROOT)} {where}: {what}: {match!r}")
    assert not problems, "\n".join(problems)
