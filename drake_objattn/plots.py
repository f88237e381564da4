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
