"""`objattn paper-table`: the paper's experiment table from one command.

Each row is a declared command (an `objattn` subcommand or a benchmark
script, run as a subprocess from the project root, its JSON read from
stdout) and a parser that turns that JSON into cells (k/n with the Wilson
95 % interval, beside the paper's number and the goal). A row needs files
(policies, attention files); a missing one is made first by its declared
commands (`MAKE`), so the table trains whatever is missing.

A row whose command this checkout does not have (the command, or one that
makes its inputs, exits 2: an unknown subcommand or option, an unsupported
--task) is reported "not available" with that error line, never faked; when
the code arrives the same command fills it in. A row that runs and fails
(another exit code) is shown "failed" with its last error line and the
table goes on; neither is cached.

Resume: each measured row's result is cached in `docs/results/rows/<row>.json`
with its command, the commit that produced it, its wall time, the SHA-256 of
every input file it reads (`row_inputs`: the policy, the attention file the
policy names, the scenario YAML and every mesh or texture folder it names)
and the code version (`code_version`). A cached row is reused only while its
command, every input hash and the code version are unchanged (`--force`
reruns, `--rows` picks rows). A row fails loudly (status "failed", not
cached) when any rollout job failed or a cell holds fewer rollouts than the
row asked for.

The pour and sweep rows run on the TEST split (`objattn evaluate --split
test`, tasks/pour/conditions.TEST_STREAM): placements drawn from a seed
stream that no other command uses by default, so nothing in the design was
chosen on them; 32 per cell. `docs/results/paper_table.md` and `.json` are written from the
cache after every row, and `docs/results/paper_figure.png` (one panel per scene:
bars per mug and method with Wilson whiskers; plots.plot_paper_figure).

Summaries never add k/n over cells (the cells of one scene share their
placements, so their rollouts are not independent): each scene and method
is summarised by its worst cell and the number of cells that meet the goal
(`summaries`)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from drake_objattn.paper_render import render_markdown, summaries
from drake_objattn.paper_rows import (  # noqa: F401 - the table's public names
    MAKE,
    MAKE_NEEDS,
    MUGS,
    POSITIONS,
    ROWS,
    SPLIT,
    Row,
    attention_cells,
    distractor,
    four_mugs,
    mesh_mugs,
    objattn,
    per_mug,
    sweep_cells,
)
from drake_objattn.row_cache import (  # noqa: F401 - the table's public names
    ROWS_DIR,
    cached,
    code_version,
    content_digest,
    git_commit,
    incomplete,
    row_inputs,
)

OUT_DIR = Path("docs/results")
#: Each row's command output as printed, before it is parsed (not tracked).
RAW_DIR = Path("results/paper/raw")


@dataclasses.dataclass
class Outcome:
    returncode: int
    stdout: str
    stderr: str
    wall_s: float


def run_command(argv: tuple, root: Path, log: Callable[[str], None]) -> Outcome:
    """Runs `python argv...` in `root`; stderr (progress, logs) goes to the
    log and is kept (its last line names an error)."""
    log("$ python " + " ".join(argv))
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], cwd=root, capture_output=True, text=True)
    return Outcome(proc.returncode, proc.stdout, proc.stderr, time.perf_counter() - start)


class NotAvailable(Exception):
    """A row's command, or one that makes its inputs, is not in this checkout."""


def _last_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else ""


def _check(outcome: Outcome, argv: tuple) -> None:
    if outcome.returncode == 2:
        raise NotAvailable(_last_line(outcome.stderr) or f"exit 2: python {' '.join(argv)}")
    if outcome.returncode != 0:
        raise RuntimeError(f"python {' '.join(argv)} failed (exit {outcome.returncode}): "
                           f"{_last_line(outcome.stderr)}")


def make_file(path: str, root: Path, run, log, made: list, seen=()) -> None:
    """Makes `path` (and what it needs) with MAKE's commands when it is missing."""
    if (root / path).is_file():
        return
    if path in seen or path not in MAKE:
        raise NotAvailable(f"{path} is missing and the table knows no command that makes it")
    for need in MAKE_NEEDS.get(path, ()):
        make_file(need, root, run, log, made, (*seen, path))
    for argv in MAKE[path]:
        outcome = run(argv, root, log)
        _check(outcome, argv)
        made.append({"file": path, "command": " ".join(argv), "wall_s": round(outcome.wall_s, 1)})
    if not (root / path).is_file():
        raise RuntimeError(f"the commands that make {path} ran but did not write it")


def run_row(row: Row, root: Path, *, run=run_command, log=print) -> dict:
    """Runs one row (making its inputs first) -> its cache entry; a row that
    cannot run here -> {"status": "not available", "reason": ...}."""
    made: list = []
    start = time.perf_counter()
    try:
        for need in row.needs:
            make_file(need, root, run, log, made)
        outcome = run(row.command, root, log)
        _check(outcome, row.command)
    except NotAvailable as e:
        return {"row": row.key, "status": "not available", "reason": str(e),
                "command": list(row.command)}
    except RuntimeError as e:  # it ran and failed: shown in the table, not cached
        return {"row": row.key, "status": "failed", "reason": " ".join(str(e).split())[:500],
                "command": list(row.command)}
    # The command's JSON is kept before anything reads it: a row whose
    # parsing fails loses no measurement (rerun with the same command and
    # the parser fixed, or read it from there).
    from drake_objattn.atomic_io import atomic_write

    raw_line = outcome.stdout.strip().splitlines()[-1] if outcome.stdout.strip() else ""
    atomic_write(root / RAW_DIR / f"{row.key}.json", raw_line + "\n")
    try:
        result = json.loads(raw_line)
        short = incomplete(result)
        cells = row.parse(result)
    except (ValueError, KeyError, TypeError, AttributeError, IndexError) as e:
        return {"row": row.key, "status": "failed", "command": list(row.command),
                "reason": f"its JSON (kept in {RAW_DIR}/{row.key}.json) could not be read: "
                          f"{type(e).__name__}: {e}"}
    if short is not None:  # fewer rollouts than asked: shown, not cached
        return {"row": row.key, "status": "failed", "reason": short,
                "command": list(row.command)}
    return {"row": row.key, "status": "measured", "what": row.what,
            "command": list(row.command), "commit": git_commit(root),
            "inputs": row_inputs(row, root), "code_version": code_version(),
            "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "wall_s": round(time.perf_counter() - start, 1), "made": made,
            "cells": cells, "seeds": _seeds(result), "result": result}


def _seeds(result: dict) -> dict:
    keys = ("position_seed", "layout_seed", "redraw_layout", "episodes", "seed")
    return {k: result[k] for k in keys if k in result}


def paper_table(root: Path = Path("."), *, rows=None, force: bool = False, run=run_command,
                log=print, progress: bool = True) -> dict:
    """Runs the table's rows (cached ones skipped unless `force`), then
    writes docs/results/paper_table.{md,json} and paper_figure.png."""
    from tqdm import tqdm

    from drake_objattn.atomic_io import atomic_write

    root = Path(root)
    known = {row.key: row for row in ROWS}
    chosen = list(known) if not rows else list(rows)
    unknown = [k for k in chosen if k not in known]
    if unknown:
        raise ValueError(f"--rows {','.join(unknown)}: unknown row(s); choose from "
                         f"{', '.join(known)}")
    start = time.perf_counter()
    entries: dict = {}
    for key in tqdm(chosen, desc="paper table", unit="row", disable=not progress):
        row = known[key]
        entry = None if force else cached(root, row)
        if entry is None:
            entry = run_row(row, root, run=run, log=log)
            if entry["status"] == "measured":
                atomic_write(root / ROWS_DIR / f"{key}.json", json.dumps(entry, indent=1))
        entries[key] = entry
        write_outputs(root, _all_entries(root, entries))
    table = write_outputs(root, _all_entries(root, entries))
    table["this_run_wall_s"] = round(time.perf_counter() - start, 1)
    return table


def _all_entries(root: Path, fresh: dict) -> dict:
    """Every row of ROWS: this run's entry, else its cached one, else the one
    an older code version measured on the same inputs (marked `older_code`:
    shown, never taken as cached), else not run."""
    out = {}
    for row in ROWS:
        entry = fresh.get(row.key) or cached(root, row)
        if entry is None and (older := cached(root, row, any_code_version=True)):
            entry = {**older, "older_code": True}
        out[row.key] = entry or {"row": row.key, "status": "not run",
                                 "reason": "not run yet (objattn paper-table --rows "
                                           f"{row.key})", "command": list(row.command)}
    return out


def write_outputs(root: Path, entries: dict) -> dict:
    """paper_table.json, paper_table.md and paper_figure.png from the entries."""
    from drake_objattn.atomic_io import atomic_write

    rows = []
    for row in ROWS:
        e = entries[row.key]
        if "result" in e:  # cells from the cached JSON, by today's parser
            e = {**e, "cells": row.parse(e["result"])}
        rows.append({"row": row.key, "what": row.what, "group": row.group,
                     "status": e["status"], "reason": e.get("reason"),
                     "command": "python " + " ".join(row.command),
                     "commit": e.get("commit"), "wall_s": e.get("wall_s"),
                     "seeds": e.get("seeds"), "cells": e.get("cells", []),
                     "code_version": (e.get("code_version") or {}).get("drake_objattn"),
                     "older_code": bool(e.get("older_code"))})
    measured = [r for r in rows if r["status"] == "measured"]
    table = {"benchmark": "paper_table", "split": SPLIT, "rows": rows,
             "rows_measured": len(measured), "rows_total": len(rows),
             "wall_s_sum_of_rows": round(sum(r["wall_s"] or 0 for r in measured), 1)}
    table["summaries"] = summaries(table)
    out = root / OUT_DIR
    atomic_write(out / "paper_table.json", json.dumps(table, indent=1))
    atomic_write(out / "paper_table.md", render_markdown(table))
    from drake_objattn.plots import plot_paper_figure

    table["figure"] = str(plot_paper_figure(table, out / "paper_figure.png"))
    return table
