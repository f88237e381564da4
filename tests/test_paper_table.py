"""objattn paper-table: rows run once and are cached (resume), a row whose
command does not exist here is "not available", the table and the pouring
figure are written."""

import json

import cv2
import pytest

from drake_objattn import paper_table as pt

#: A real command that prints an evaluate-shaped JSON (two mugs).
PRINT_CELLS = ("-c", "import json; print('progress', file=__import__('sys').stderr); "
                     "print(json.dumps({'position_seed': [1, 17], 'cells': {"
                     "'brown': {'k': 15, 'n': 16, 'ci95': [0.72, 0.99], 'in_mug_mean': 6.2, "
                     "'spilled_mean': 1.0, 'in_bottle_mean': 0.8}, "
                     "'pink': {'k': 4, 'n': 16, 'ci95': [0.10, 0.50], 'in_mug_mean': 1.0, "
                     "'spilled_mean': 6.0, 'in_bottle_mean': 1.0}}}))")


@pytest.fixture
def rows(monkeypatch):
    table = (
        pt.Row("ours", "pour, ours", PRINT_CELLS,
               pt.per_mug("", {"*": "high"}, {"*": ">= 0.9"}, "ours"), group="pour"),
        # a subcommand this checkout does not have: argparse exits 2
        pt.Row("future", "pour, raw pixels", ("-m", "drake_objattn.cli", "no-such-command"),
               pt.per_mug("raw: ", {}, {}, "raw pixels"), group="pour"),
        # its input is missing and the command that makes it does not exist
        pt.Row("needs", "sweep, ours", PRINT_CELLS, pt.sweep_cells("sweep", "77%", ">= 0.85"),
               needs=("policies/nothing_here.pt",), group="sweep"),
    )
    monkeypatch.setattr(pt, "ROWS", table)
    monkeypatch.setitem(pt.MAKE, "policies/nothing_here.pt",
                        [("-m", "drake_objattn.cli", "train-policy", "--task", "no_such_task",
                          "--no_vision", "--out", "policies/nothing_here.pt")])
    return table


def test_rows_are_cached_and_missing_ones_not_available(rows, tmp_path):
    calls = []

    def run(argv, root, log):
        calls.append(argv)
        return pt.run_command(argv, root, log)

    table = pt.paper_table(tmp_path, run=run, log=lambda m: None, progress=False)
    by_row = {r["row"]: r for r in table["rows"]}
    assert by_row["ours"]["status"] == "measured"
    brown, pink = by_row["ours"]["cells"]
    assert (brown["label"], brown["k"], brown["n"], brown["rate"]) == ("brown", 15, 16, 0.9375)
    assert pink["ci95"] == [0.10, 0.50] and pink["series"] == "ours"
    assert by_row["ours"]["seeds"] == {"position_seed": [1, 17]}
    assert by_row["future"]["status"] == "not available"
    assert "invalid choice" in by_row["future"]["reason"]
    assert by_row["needs"]["status"] == "not available"
    assert "no_such_task" in by_row["needs"]["reason"]
    assert len(calls) == 3
    entry = json.loads((tmp_path / pt.ROWS_DIR / "ours.json").read_text())
    assert entry["command"] == list(PRINT_CELLS) and entry["commit"]
    assert not (tmp_path / pt.ROWS_DIR / "future.json").exists()  # never cached
    # second run: the measured row comes from its cache, the others are probed again
    calls.clear()
    again = pt.paper_table(tmp_path, run=run, log=lambda m: None, progress=False)
    assert PRINT_CELLS not in calls and len(calls) == 2
    assert again["rows"][0]["cells"] == table["rows"][0]["cells"]
    # --force reruns it; --rows picks rows
    calls.clear()
    pt.paper_table(tmp_path, rows=["ours"], force=True, run=run, log=lambda m: None,
                   progress=False)
    assert calls == [PRINT_CELLS]
    with pytest.raises(ValueError, match="unknown row"):
        pt.paper_table(tmp_path, rows=["nope"], run=run, progress=False)


def test_changed_command_is_not_taken_from_the_cache(rows, tmp_path, monkeypatch):
    pt.paper_table(tmp_path, rows=["ours"], log=lambda m: None, progress=False)
    changed = pt.Row("ours", "pour, ours", PRINT_CELLS + ("--x",), rows[0].parse)
    assert pt.cached(tmp_path, rows[0]) is not None and pt.cached(tmp_path, changed) is None


def test_markdown_json_and_figure(rows, tmp_path):
    pt.paper_table(tmp_path, log=lambda m: None, progress=False)
    md = (tmp_path / "docs/results/paper_table.md").read_text()
    assert "| brown | high | >= 0.9 | 15/16 = 0.94 [0.72, 0.99] |" in md
    assert "| pour, raw pixels | | | **not available** |" in md
    assert "| sweep, ours | | | **not available** |" in md
    data = json.loads((tmp_path / "docs/results/paper_table.json").read_text())
    assert data["rows_measured"] == 1 and data["rows_total"] == 3
    image = cv2.imread(str(tmp_path / "docs/results/paper_figure.png"))
    assert image is not None and image.shape[0] > 100 and image.shape[1] > 200
    assert image.std() > 10  # bars drawn, not a blank canvas


def test_declared_rows_parse_their_commands_json():
    """The shipped ROWS: unique keys; every parser reads the JSON shape its
    command prints (one real evaluate cell shape, one eval-attention)."""
    keys = [row.key for row in pt.ROWS]
    assert len(keys) == len(set(keys))
    for row in pt.ROWS:
        assert row.command[0] == "-m" or row.command[0].endswith(".py")
        for need in row.needs:
            assert need in pt.MAKE, need
    cell = {"k": 3, "n": 16, "ci95": [0.07, 0.43], "in_mug_mean": 1.0, "spilled_mean": 6.0,
            "in_bottle_mean": 1.0, "in_distractor_mean": 4.0, "in_others_mean": {"pink_mug": 4.0},
            "correct_mug": {"k": 5, "n": 16, "ci95": [0.14, 0.56]},
            "received": {"mug": 5, "pink_mug": 9, "none": 2}}
    rollouts = [{}] * 16
    by_key = {row.key: row for row in pt.ROWS}
    (d,) = by_key["distractor_pink_before"].parse({"cells": {"brown": cell}})
    assert (d["k"], d["n"], d["correct_mug"], d["paper"]) == (3, 16, "5/16", "50%")
    four = by_key["four_mugs"].parse({"cells": {"brown": cell}, "rollouts": rollouts})
    got = {c["label"].split("received by ")[1]: c["k"] for c in four}
    assert got == {"brown_mug": 5, "pink_mug": 9, "none": 2}
    citrus = by_key["citrus"].parse({"cells": {k: {"k": 50, "n": 55, "ci95": [0.8, 0.96]}
                                               for k in ("fruit:lemon", "fruit:lime",
                                                         "fruit:orange")}})
    assert [c["label"] for c in citrus][:2] == ["citrus attention: lemon",
                                                "citrus attention: lime"]


def test_a_failing_row_is_shown_failed_and_the_table_goes_on(rows, tmp_path, monkeypatch):
    boom = pt.Row("boom", "pour, broken", ("-c", "import sys; sys.exit('simulation went NaN')"),
                  rows[0].parse)
    monkeypatch.setattr(pt, "ROWS", (boom, rows[0]))
    table = pt.paper_table(tmp_path, log=lambda m: None, progress=False)
    status = {r["row"]: (r["status"], r["reason"]) for r in table["rows"]}
    assert status["boom"] == ("failed", status["boom"][1]) and "NaN" in status["boom"][1]
    assert status["ours"][0] == "measured"
    assert not (tmp_path / pt.ROWS_DIR / "boom.json").exists()
    assert "| pour, broken | | | **failed** |" in (tmp_path / "docs/results/paper_table.md"
                                                   ).read_text()


def test_a_changed_input_file_re_measures_the_row(tmp_path, monkeypatch):
    """The cache is keyed by the hashes of the files a row reads: the policy
    its command names, the attention file the policy's metadata names, the
    scenario and the mesh folder the scenario names."""
    import torch

    (tmp_path / "diagrams").mkdir()
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "box.obj").write_text("v 0 0 0\n")
    (tmp_path / "meshes" / "box.png").write_bytes(b"png")
    (tmp_path / "diagrams" / "s.yaml").write_text(
        "objects:\n  - {name: box, kind: mesh, mesh: {path: ../meshes/box.obj}}\n")
    torch.save({"state": torch.zeros(2), "extra": {"gps": {"attention": "att.pt"}}},
               tmp_path / "policy.pt")
    torch.save({"w": torch.ones(2)}, tmp_path / "att.pt")
    command = ("-c", "import json; print(json.dumps({'positions': 2, 'cells': {'brown': "
                     "{'k': 1, 'n': 2, 'ci95': [0.1, 0.9]}}}))",
               "evaluate", "--policy", "policy.pt", "--scenario_file", "diagrams/s.yaml")
    row = pt.Row("r", "a row", command, pt.per_mug("", {}, {}, "ours"))
    inputs = pt.row_inputs(row, tmp_path)
    assert set(inputs) == {"policy.pt", "att.pt", "diagrams/s.yaml", "meshes/box.obj",
                           "meshes/box.png"}
    entry = pt.run_row(row, tmp_path, log=lambda m: None)
    assert entry["status"] == "measured" and entry["inputs"] == inputs
    (tmp_path / pt.ROWS_DIR).mkdir(parents=True)
    (tmp_path / pt.ROWS_DIR / "r.json").write_text(json.dumps(entry))
    assert pt.cached(tmp_path, row) is not None
    for changed in ("att.pt", "meshes/box.png", "diagrams/s.yaml", "policy.pt"):
        before = (tmp_path / changed).read_bytes()
        (tmp_path / changed).write_bytes(before + b" ")
        assert pt.cached(tmp_path, row) is None, changed  # any input changed: re-measured
        (tmp_path / changed).write_bytes(before)
        assert pt.cached(tmp_path, row) is not None
    # another code version: re-measured too
    stale = {**entry, "code_version": {**entry["code_version"], "drake_objattn": "0.0.0"}}
    (tmp_path / pt.ROWS_DIR / "r.json").write_text(json.dumps(stale))
    assert pt.cached(tmp_path, row) is None
    # ... but shown, marked with its version, until then (not with other inputs)
    monkeypatch.setattr(pt, "ROWS", (row,))
    table = pt.write_outputs(tmp_path, pt._all_entries(tmp_path, {}))
    shown = table["rows"][0]
    assert (shown["status"], shown["older_code"], shown["code_version"]) == \
        ("measured", True, "0.0.0")
    assert "(code 0.0.0, older)" in (tmp_path / "docs/results/paper_table.md").read_text()
    (tmp_path / "policy.pt").write_bytes((tmp_path / "policy.pt").read_bytes() + b" ")
    assert pt._all_entries(tmp_path, {})["r"]["status"] == "not run"


def test_a_row_short_of_rollouts_or_with_a_failed_job_fails_loudly(tmp_path):
    short = {"positions": 4, "cells": {"brown": {"k": 1, "n": 3, "ci95": [0.0, 1.0]}},
             "failed_jobs": []}
    assert "holds 3 rollouts, the row asked for 4" in pt.incomplete(short)
    failed = {"positions": 4, "cells": {"brown": {"k": 1, "n": 4, "ci95": [0.0, 1.0]}},
              "failed_jobs": [{"index": 2, "reason": "worker process died"}]}
    assert "1 rollout job(s) failed" in pt.incomplete(failed)
    whole = {**failed, "failed_jobs": []}
    assert pt.incomplete(whole) is None
    mesh = {"positions": 4, "policy": {"pink": {"mesh": {"k": 2, "n": 2}, "failed_jobs": []}}}
    assert "mesh mug 'pink' holds 2 rollouts" in pt.incomplete(mesh)
    # a sweep split by the fruit drawn: the variants share the positions
    split = {"positions": 4, "failed_jobs": [], "overall": {"k": 2, "n": 4},
             "cells": {"lemon": {"k": 1, "n": 1}, "lime": {"k": 1, "n": 3}}}
    assert pt.incomplete(split) is None
    split_short = {**split, "overall": {"k": 2, "n": 3},
                   "cells": {"lemon": {"k": 1, "n": 1}, "lime": {"k": 1, "n": 2}}}
    assert "hold 3 rollouts (all: 3), the row asked for 4" in pt.incomplete(split_short)
    text = json.dumps(short)
    row = pt.Row("s", "short", ("-c", f"print({text!r})"), pt.per_mug("", {}, {}, "ours"))
    entry = pt.run_row(row, tmp_path, log=lambda m: None)
    assert entry["status"] == "failed" and "asked for 4" in entry["reason"]


def test_real_evaluate_json_passes_and_a_parser_error_keeps_the_output(tmp_path):
    """`objattn evaluate` names its policy as a string ("policy": path) and
    the mesh benchmark per mug (a dict): both are read; a row whose parser
    fails is "failed" with its JSON kept, not a crash that loses it."""
    evaluate = {"benchmark": "evaluate_policy", "policy": "policies/pour.pt", "positions": 2,
                "cells": {"brown": {"k": 2, "n": 2, "ci95": [0.34, 1.0]}}, "failed_jobs": [],
                "rollouts": [{}, {}]}
    assert pt.incomplete(evaluate) is None
    text = json.dumps(evaluate)
    broken = pt.Row("b", "broken parser", ("-c", f"print({text!r})"),
                    lambda result: result["no such key"])
    entry = pt.run_row(broken, tmp_path, log=lambda m: None)
    assert entry["status"] == "failed" and "KeyError" in entry["reason"]
    kept = tmp_path / pt.RAW_DIR / "b.json"
    assert json.loads(kept.read_text()) == evaluate
