"""Plots a person would rather look at than read (matplotlib, Agg, atomic PNGs)."""

from __future__ import annotations

import io
from pathlib import Path


def _save(fig, path) -> Path:
    import matplotlib.pyplot as plt

    from drake_objattn.atomic_io import atomic_write

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return atomic_write(path, buffer.getvalue())


def plot_gps_history(history: list[dict], path, *, title: str = "MDGPS") -> Path:
    """Mean sample cost (log scale), KL and step multiplier per iteration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its = [row["iteration"] for row in history]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    axes[0].semilogy(its, [row["cost"] for row in history], "o-")
    axes[0].set_title("mean sample cost\n(iteration 0: local controllers; then the policy)",
                      fontsize=9)
    later = [row for row in history if "kl" in row]
    axes[1].plot([r["iteration"] for r in later], [r["kl"] for r in later], "o-")
    axes[1].set_title("C-step KL(p_i || policy), mean over conditions", fontsize=9)
    axes[2].plot([r["iteration"] for r in later], [r["step_multiplier"] for r in later], "o-")
    axes[2].set_title("step multiplier", fontsize=9)
    for ax in axes:
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    fig.suptitle(title, y=1.08)
    return _save(fig, path)


def plot_success(result: dict, path) -> Path:
    """Success per mug of an `objattn evaluate` result, as bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mugs = list(result["success"])
    fig, ax = plt.subplots(figsize=(1.2 * len(mugs) + 2, 3.2))
    ax.bar(mugs, [result["success"][m] for m in mugs], color="#b5523b")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    kind = "no vision" if result["no_vision"] else "with attention"
    ax.set_title(f"pour success over {result['positions']} held-out positions ({kind})")
    ax.tick_params(axis="x", rotation=30)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


#: The paper figure's methods, in bar order, and their colours.
POURING_SERIES = (("ours", "#b5523b"), ("raw pixels", "#4a7ab5"),
                  ("raw pixels, clutter-trained", "#86b4e0"), ("no vision", "#8c8c8c"))
#: The per-mug panels: the paper table's row groups (paper_table.SCENES).
MUG_PANELS = ("plain table", "own clutter", "foreign clutter")


def _bars(ax, cells: dict, groups: list, *, xlabels=None) -> None:
    """One bar per (method, group) of `cells` {(series, group): cell}, Wilson
    whiskers; a method not measured there is marked n/a."""
    import numpy as np

    width = 0.8 / len(POURING_SERIES)
    x = np.arange(len(groups))
    for s, (series, colour) in enumerate(POURING_SERIES):
        xs = x - 0.4 + width * (s + 0.5)
        have = [(xi, cells[(series, g)]) for xi, g in zip(xs, groups) if (series, g) in cells]
        if have:
            rates = [c["k"] / c["n"] for _, c in have]
            lo = [r - c["ci95"][0] for r, (_, c) in zip(rates, have)]
            hi = [c["ci95"][1] - r for r, (_, c) in zip(rates, have)]
            ax.bar([xi for xi, _ in have], rates, width, color=colour, label=series,
                   yerr=[lo, hi], capsize=1.5, error_kw={"elinewidth": 0.7})
        else:
            ax.bar([], [], width, color=colour, label=f"{series} (not measured)")
        for xi, g in zip(xs, groups):
            if (series, g) not in cells:
                ax.text(xi, 0.02, "n/a", ha="center", va="bottom", fontsize=5, rotation=90,
                        color=colour)
    ax.set_xticks(x, xlabels or [g.replace("_", " ") for g in groups], rotation=25,
                  fontsize=7)
    ax.set_ylim(0, 1.1)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.grid(axis="y", alpha=0.3)


def plot_paper_figure(table: dict, path) -> Path:
    """The paper's comparison from a paper_table.json, one panel per scene:
    pour success per mug on the plain table, in our own clutter and in
    foreign clutter; the distractor and four-mug scenes (the pour into the
    target); the sweep. Bars per method (ours, raw pixels, raw pixels
    trained in clutter, no vision) with Wilson 95 % whiskers; a method not
    measured in a panel is marked n/a."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per_mug: dict = {g: {} for g in MUG_PANELS}
    scenes: dict = {}
    sweep: dict = {}
    for row in table["rows"]:
        for c in row.get("cells") or []:
            series = c.get("series")
            if not series or c.get("k") is None:
                continue
            if row.get("group") in per_mug and c.get("mug"):
                per_mug[row["group"]][(series, c["mug"])] = c
            elif c.get("scene"):
                scenes[(series, c["scene"])] = c
            elif row.get("group") == "sweep":
                sweep[(series, "sweep")] = c
    mugs = list(dict.fromkeys(m for cells in per_mug.values() for _, m in cells)) or ["brown"]
    fig, axes = plt.subplots(1, 5, figsize=(22, 3.8),
                             gridspec_kw={"width_ratios": [len(mugs)] * 3 + [3, 1.2]})
    for ax, group in zip(axes, MUG_PANELS):
        _bars(ax, per_mug[group], mugs)
        ns = sorted({c["n"] for c in per_mug[group].values()})
        ax.set_title(f"pour, {group} (n={'/'.join(map(str, ns)) or '-'} per bar)", fontsize=9)
    axes[0].set_ylabel("success (only brown seen in training)")
    scene_names = list(dict.fromkeys(g for _, g in scenes)) or ["distractor"]
    _bars(axes[3], scenes, scene_names)
    axes[3].set_title("pour with other mugs present", fontsize=9)
    _bars(axes[4], sweep, ["sweep"])
    axes[4].set_title("sweep (orange into dustpan)", fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(POURING_SERIES), frameon=False,
               fontsize=9, bbox_to_anchor=(0.5, 1.06))
    return _save(fig, path)
