"""The README and docs/ stay true to the code: every `objattn ...` line in
their code blocks parses with the real argument parser, every relative link
resolves to a file of the repository, and the README stays a short guide."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from drake_objattn.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
README_MAX_LINES = 300

FENCE = re.compile(r"^\s*(```|~~~)\s*([\w-]*)")
#: the code blocks whose lines are commands (others hold YAML, output, pictures)
SHELL = {"", "bash", "sh", "shell", "console"}
#: [text](target) links; images too. Not inside inline code.
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def code_block_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) of every line inside a fenced shell code block,
    with backslash continuations joined onto their first line."""
    out, inside, shell, pending, start = [], False, False, "", 0
    for number, line in enumerate(text.splitlines(), start=1):
        fence = FENCE.match(line)
        if fence:
            inside, pending = not inside, ""
            shell = inside and fence.group(2).lower() in SHELL
            continue
        if not shell:
            continue
        if pending:
            line = pending + " " + line.strip()
        else:
            start = number
        if line.rstrip().endswith("\\"):
            pending = line.rstrip()[:-1].rstrip()
            continue
        pending = ""
        out.append((start, line))
    return out


#: Tokens after which a command line is the shell's, not objattn's.
SHELL_TOKENS = (">", ">>", "2>", "2>&1", "|", "&&", "||", ";", "&")


def objattn_commands(text: str) -> list[tuple[int, list[str]]]:
    """(line number, argv after `objattn`) of every objattn command in code blocks."""
    commands = []
    for number, line in code_block_lines(text):
        stripped = line.strip()
        if stripped.startswith("objattn ") or stripped == "objattn":
            argv = shlex.split(stripped, comments=True)[1:]
            # the shell's part of the line (a redirection, a pipe, a second command)
            cut = next((i for i, a in enumerate(argv) if a in SHELL_TOKENS), len(argv))
            commands.append((number, argv[:cut]))
    return commands


def relative_links(text: str) -> list[tuple[int, str]]:
    """(line number, target) of every link that is not a URL or an anchor,
    outside code blocks and inline code."""
    links, inside = [], False
    for number, line in enumerate(text.splitlines(), start=1):
        if FENCE.match(line):
            inside = not inside
            continue
        if inside:
            continue
        for target in LINK.findall(re.sub(r"`[^`]*`", "", line)):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue
            links.append((number, target))
    return links


def _parse(argv: list[str]) -> str | None:
    """None if the parser accepts argv, else what it said."""
    try:
        build_parser().parse_args(argv)
    except SystemExit as exit_:
        return f"argparse exit {exit_.code}"
    return None


def test_the_helpers_catch_what_they_are_for(capsys):
    text = "\n".join([
        "```bash",
        "objattn evaluate --policy policies/pour.pt \\",
        "    --positions 8   # a comment",
        "objattn evaluate --no_such_flag 3",
        "```",
        "```text",
        "objattn evaluate: error: an example of output",
        "```",
        "objattn simulate --outside_a_block",
        "[ok](docs/architecture.md) [gone](docs/nowhere.md) [web](https://x.org) [here](#top)",
        "`[inline](not/a/link.md)`",
    ])
    commands = objattn_commands(text)
    assert commands == [(2, ["evaluate", "--policy", "policies/pour.pt", "--positions", "8"]),
                        (4, ["evaluate", "--no_such_flag", "3"])]
    assert _parse(commands[0][1]) is None
    assert _parse(commands[1][1]) is not None
    capsys.readouterr()
    assert relative_links(text) == [(10, "docs/architecture.md"), (10, "docs/nowhere.md")]


@pytest.mark.parametrize("path", [README, *DOCS], ids=lambda p: str(p.relative_to(ROOT)))
def test_every_objattn_line_parses(path, capsys):
    bad = []
    for number, argv in objattn_commands(path.read_text()):
        error = _parse(argv)
        if error is not None:
            message = capsys.readouterr().err.strip().splitlines()
            bad.append(f"{path.name}:{number}: objattn {shlex.join(argv)}: "
                       f"{message[-1] if message else error}")
    assert not bad, "\n".join(bad)


def test_the_readme_shows_objattn_commands():
    assert len(objattn_commands(README.read_text())) >= 10


@pytest.mark.parametrize("path", [README, *DOCS], ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(path):
    missing = []
    for number, target in relative_links(path.read_text()):
        file = target.split("#", 1)[0]
        if file and not (path.parent / file).exists():
            missing.append(f"{path.relative_to(ROOT)}:{number}: {target}")
    assert not missing, "\n".join(missing)


def test_the_readme_stays_short():
    lines = len(README.read_text().splitlines())
    assert lines <= README_MAX_LINES, f"README.md has {lines} lines (at most {README_MAX_LINES})"


#: `path/to/file.py`, `script.sh`, `tests/x.py::test_name` named in prose
SOURCE = re.compile(r"`([\w./-]+\.(?:py|sh))(?:::(\w+))?`")


def named_sources(text: str) -> list[tuple[int, str, str | None]]:
    """(line number, path, test name or None) of every source file named in
    inline code outside code blocks."""
    found, inside = [], False
    for number, line in enumerate(text.splitlines(), start=1):
        if FENCE.match(line):
            inside = not inside
            continue
        if not inside:
            found += [(number, path, name or None) for path, name in SOURCE.findall(line)]
    return found


def _resolve(path: str, tracked: set[str]) -> Path | None:
    """A path with a folder from the repository's root or the package's; a
    bare file name anywhere in the repository."""
    if "/" in path:
        for base in (ROOT, ROOT / "drake_objattn"):
            if (base / path).is_file():
                return base / path
        return None
    matches = sorted(p for p in tracked if Path(p).name == path)
    return ROOT / matches[0] if matches else None


def test_named_source_files_and_tests_exist():
    tracked = {str(p.relative_to(ROOT)) for folder in ("drake_objattn", "tests", "benchmarks",
                                                         "scripts")
               for p in (ROOT / folder).rglob("*") if p.suffix in (".py", ".sh")}
    assert named_sources("see `gps/lqr.py` and `tests/a.py::test_b`\n```\n`x.py`\n```") == [
        (1, "gps/lqr.py", None), (1, "tests/a.py", "test_b")]
    missing = []
    for doc in (README, *DOCS):
        for number, path, name in named_sources(doc.read_text()):
            file = _resolve(path, tracked)
            where = f"{doc.relative_to(ROOT)}:{number}: {path}"
            if file is None:
                missing.append(f"{where}: no such file")
            elif name and not re.search(rf"^def {name}\b", file.read_text(), re.MULTILINE):
                missing.append(f"{where}: no {name} in it")
    assert not missing, "\n".join(missing)
