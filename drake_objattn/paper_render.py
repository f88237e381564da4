"""The paper table as Markdown: one line per cell, a scene summarised by its
worst cell (never by k/n added over cells that share their placements), and
each row's command."""

from __future__ import annotations

import json

from drake_objattn.paper_rows import SPLIT


def _meets(goal: str, rate: float) -> bool | None:
    """Does `rate` meet a goal written ">= x"? None for other goals."""
    goal = (goal or "").strip()
    if not goal.startswith(">="):
        return None
    try:
        return rate >= float(goal[2:])
    except ValueError:
        return None


def summaries(table: dict) -> list[dict]:
    """Per (row group, method series): the worst cell and how many cells
    meet their goal (no k/n summed over cells)."""
    groups: dict = {}
    for row in table["rows"]:
        if row["status"] != "measured":
            continue
        for c in row["cells"]:
            if c.get("series") and c.get("mug") and c.get("k") is not None and c.get("n"):
                groups.setdefault((row["group"], c["series"]), []).append(c)
    out = []
    for (scene, series), cells in groups.items():
        worst = min(cells, key=lambda c: (c["k"] / c["n"], c["ci95"][1]))
        met = [_meets(c["goal"], c["k"] / c["n"]) for c in cells]
        out.append({"scene": scene, "series": series, "cells": len(cells),
                    "worst_label": worst["label"], "worst_k": worst["k"], "worst_n": worst["n"],
                    "worst_rate": worst["k"] / worst["n"], "worst_ci95": worst["ci95"],
                    "at_goal": None if all(m is None for m in met)
                    else f"{sum(bool(m) for m in met)}/{len(cells)}"})
    return out


def _fmt_cell(c: dict) -> str:
    if c.get("failed"):
        return f"**failed**: {c['failed']}"
    lo, hi = c["ci95"]
    return f"{c['k']}/{c['n']} = {c['rate']:.2f} [{lo:.2f}, {hi:.2f}]"


def _extras(c: dict) -> str:
    parts = []
    if "in_mug_mean" in c:
        parts.append(f"almonds {c['in_mug_mean']:g} in / {c['spilled_mean']:g} spilled / "
                     f"{c['in_bottle_mean']:g} in bottle")
    if "in_distractor_mean" in c:
        parts.append(f"{c['in_distractor_mean']:g} in the distractor")
    if "correct_mug" in c:
        lo, hi = c["correct_mug_ci95"]
        parts.append(f"correct mug {c['correct_mug']} [{lo:.2f}, {hi:.2f}]")
    for name, f in (c.get("attention_frames") or {}).items():
        if f.get("share") is not None:
            parts.append(f"attention on the {name} in {f['share']:.0%} of {f['seen']} seen frames "
                         f"(lowest rollout {f['lowest_rollout_share']:.0%}; hidden in "
                         f"{f['hidden']})")
    if "almonds_mean" in c:
        parts.append(f"{c['almonds_mean']:g} almonds on average")
    if c.get("diverged"):
        parts.append(f"{c['diverged']} rollout(s) diverged (a non-finite simulation; counted "
                     "as failed, left out of the almond means)")
    return "; ".join(parts)


def render_markdown(table: dict) -> str:
    lines = [
        "# The paper's experiment table, measured",
        "",
        "Written by `objattn paper-table` (`bash scripts/reproduce_paper.sh`); "
        "each row's result is cached in `docs/results/rows/<row>.json`. "
        f"Measured rows: {table['rows_measured']} of {table['rows_total']}; "
        f"their wall time summed: {table['wall_s_sum_of_rows'] / 60:.1f} min. k/n with the "
        "Wilson 95 % interval; pour success = more almonds in the target mug than spilled "
        "(almonds in another mug count as spilled). Pour and sweep rows run on the test split "
        f"(`objattn evaluate --split {table.get('split', SPLIT)}`): placements uniform over "
        "each region from a seed stream that no other command uses by default and on which "
        "nothing was designed or tuned; clutter, distractors and the other mugs are drawn "
        "afresh at every placement (`--redraw_layout`). A cached row is reused only while "
        "its command, the hashes of every file it reads and the code version are unchanged; "
        "a row measured by an older code version on the same inputs is shown with that "
        "version (\"older\") until `objattn paper-table` re-measures it.",
        "",
        "| row | paper | goal | measured: k/n = rate [95 % CI] | details | commit |",
        "|---|---|---|---|---|---|",
    ]
    for r in table["rows"]:
        if r["status"] != "measured":
            lines.append(f"| {r['what']} | | | **{r['status']}** | {r['reason'] or ''} | |")
            continue
        older = f" (code {r.get('code_version')}, older)" if r.get("older_code") else ""
        for c in r["cells"]:
            lines.append(f"| {c['label']} | {c['paper']} | {c['goal']} | {_fmt_cell(c)} | "
                         f"{_extras(c)} | `{(r['commit'] or '')[:10]}`{older} |")
    summary = table.get("summaries") or summaries(table)
    if summary:
        lines += ["", "## Per scene and method: the worst cell", "",
                  "Cells of one scene share their placements, so their rollouts are not "
                  "independent and are never added up; a scene is summarised by its worst "
                  "cell (with its own interval) and the cells that reach the goal.", "",
                  "| scene | method | cells | worst cell | rate [95 % CI] | cells at the goal |",
                  "|---|---|---|---|---|---|"]
        for s_ in summary:
            lo, hi = s_["worst_ci95"]
            lines.append(f"| {s_['scene']} | {s_['series']} | {s_['cells']} | "
                         f"{s_['worst_label']} | {s_['worst_k']}/{s_['worst_n']} = "
                         f"{s_['worst_rate']:.2f} [{lo:.2f}, {hi:.2f}] | "
                         f"{s_['at_goal'] if s_['at_goal'] is not None else '-'} |")
    lines += ["", "## Commands", ""]
    for r in table["rows"]:
        took = f" ({r['wall_s'] / 60:.1f} min)" if r.get("wall_s") else ""
        seeds = f"; seeds {json.dumps(r['seeds'])}" if r.get("seeds") else ""
        lines.append(f"- `{r['row']}` ({r['status']}{took}{seeds}): `{r['command']}`")
    return "\n".join(lines) + "\n"
