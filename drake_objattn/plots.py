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


#: The pouring figure's bar groups, in order, and their colours.
POURING_SERIES = (("ours", "#b5523b"), ("raw pixels", "#4a7ab5"), ("no vision", "#8c8c8c"))


def plot_pouring(table: dict, path) -> Path:
    """The paper's pouring figure from a paper_table.json: success per mug,
    one bar per series (ours, raw pixels, no vision), Wilson 95 % whiskers;
    a series that is not measured is marked "n/a" at its place."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    cells = {}
    for row in table["rows"]:
        for c in row.get("cells") or []:
            if c.get("series") and c.get("mug"):
                cells[(c["series"], c["mug"])] = c
    mugs = list(dict.fromkeys(m for _, m in cells)) or ["brown"]
    fig, ax = plt.subplots(figsize=(1.3 * len(mugs) + 2.5, 3.6))
    width = 0.8 / len(POURING_SERIES)
    x = np.arange(len(mugs))
    for s, (series, colour) in enumerate(POURING_SERIES):
        xs = x - 0.4 + width * (s + 0.5)
        have = [(xi, cells[(series, m)]) for xi, m in zip(xs, mugs) if (series, m) in cells]
        label = series if have else f"{series} (not available)"
        if have:
            rates = [c["k"] / c["n"] for _, c in have]
            lo = [r - c["ci95"][0] for r, (_, c) in zip(rates, have)]
            hi = [c["ci95"][1] - r for r, (_, c) in zip(rates, have)]
            ax.bar([xi for xi, _ in have], rates, width, color=colour, label=label,
                   yerr=[lo, hi], capsize=2, error_kw={"elinewidth": 0.8})
        else:
            ax.bar([], [], width, color=colour, label=label)
        for xi, m in zip(xs, mugs):
            if (series, m) not in cells:
                ax.text(xi, 0.02, "n/a", ha="center", va="bottom", fontsize=6, rotation=90,
                        color=colour)
    n = sorted({c["n"] for c in cells.values()})
    ax.set_xticks(x, [m.replace("_", " ") for m in mugs], rotation=20)
    ax.set_ylim(0, 1.25)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("pour success")
    ax.set_title("pouring into unseen mugs (only brown seen in training); "
                 f"{'/'.join(map(str, n)) or '?'} held-out positions per bar, Wilson 95 %",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper center", ncol=3, frameon=False)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)
