"""Every shipped model file names the repository command that made it (and
the commit whose code ran it), a command that a script in scripts/ runs; a
file saved by an `objattn` run records that run's command, with no folder of
the machine in it."""

import re
import shlex
import subprocess
from pathlib import Path

import pytest
import torch

from drake_objattn import provenance
from drake_objattn.cli import build_parser
from drake_objattn.torch_io import save_payload

ROOT = Path(__file__).resolve().parent.parent


def shipped_models() -> list[str]:
    out = subprocess.run(["git", "ls-files", "*.pt"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.split()
    return [p for p in out if not p.startswith("tests/")]


def script_commands() -> set[str]:
    """`objattn ...` lines of scripts/*.sh, with `$O` spelled out."""
    lines = set()
    for script in (ROOT / "scripts").glob("*.sh"):
        text = script.read_text().replace("\\\n", " ")
        for line in text.splitlines():
            line = line.strip()
            if line.startswith("$O "):
                lines.add(" ".join(shlex.split("objattn " + line[3:])))
    return lines


def test_the_repository_ships_model_files():
    assert len(shipped_models()) >= 10  # the test below would pass on none


@pytest.mark.parametrize("path", shipped_models())
def test_each_shipped_model_names_the_script_command_that_made_it(path):
    payload = torch.load(ROOT / path, map_location="cpu", weights_only=True)
    made_by = payload["extra"].get("made_by")
    assert made_by, f"{path}: no extra['made_by']"
    command = " ".join(shlex.split(made_by["command"]))
    assert command in script_commands(), f"{path}: {command!r} is in no scripts/*.sh"
    assert re.fullmatch(r"[0-9a-f]{40}", made_by["commit"] or ""), made_by
    # the command's --out is this file, and the command parses with today's parser
    args = build_parser().parse_args(shlex.split(command)[1:])
    assert str(args.out) == path
    known = subprocess.run(["git", "cat-file", "-t", made_by["commit"]], cwd=ROOT,
                           capture_output=True, text=True)
    assert known.stdout.strip() == "commit", f"{path}: {made_by['commit']} is not a commit here"


def test_a_saved_artifact_records_this_runs_command_without_machine_folders(tmp_path):
    out = tmp_path / "policy.pt"
    provenance.record_command(["train-policy", "--out", str(out), "--attention",
                               "attention/pour_brown.pt"])
    try:
        save_payload({"format": 1, "extra": {"made_by": {"command": "stale"}, "a": 1}}, out)
    finally:
        provenance._RECORDED.clear()
    made_by = torch.load(out, weights_only=True)["extra"]["made_by"]
    assert made_by["command"].startswith("objattn train-policy --out ")
    assert str(tmp_path) not in made_by["command"]  # an absolute path keeps its name only
    assert "policy.pt" in made_by["command"] and "attention/pour_brown.pt" in made_by["command"]
    assert made_by["commit"] is None or re.fullmatch(r"[0-9a-f]{40}", made_by["commit"])
    # outside an objattn run nothing is recorded
    save_payload({"format": 1, "extra": {}}, out)
    assert "made_by" not in torch.load(out, weights_only=True)["extra"]


def test_every_result_json_names_the_command_and_commit_that_made_it():
    """docs/results/: a row of the paper table records its command and commit;
    any other JSON there its made_by (the command a script runs)."""
    import json

    files = subprocess.run(["git", "ls-files", "docs/results/*.json", "docs/results/**/*.json"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    assert files
    scripted = {c.replace(".venv/bin/python ", "python ") for c in script_commands()}
    for text in (ROOT / "scripts").glob("*.sh"):
        for line in text.read_text().splitlines():
            if line.strip().startswith("$P ") or line.strip().startswith(".venv/bin/python "):
                # the command, without the file its output is redirected to
                command = re.sub(r"\s+>\s*\S+$", "", line.strip().split(" ", 1)[1])
                scripted.add("python " + command)
    for path in files:
        data = json.loads((ROOT / path).read_text())
        if path.startswith("docs/results/rows/"):
            assert data["command"] and re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", data["commit"]), path
        elif path.endswith("paper_table.json"):
            for row in data["rows"]:
                assert row["command"], (path, row["row"])
        else:
            made_by = data.get("made_by") or {}
            assert made_by.get("command") in scripted, (path, made_by)
            assert re.fullmatch(r"[0-9a-f]{40}", made_by.get("commit") or ""), (path, made_by)


def test_a_finished_command_stamps_nothing_saved_after_it(tmp_path):
    """main() run inside a process that goes on (a test, a notebook): files
    saved after it returned name no command."""
    from drake_objattn.cli import main

    assert main(["robot-info", "--json"]) == 0
    out = tmp_path / "later.pt"
    save_payload({"format": 1, "extra": {}}, out)
    assert "made_by" not in torch.load(out, weights_only=True)["extra"]
