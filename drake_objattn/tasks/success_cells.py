"""Success cells: k/n with the Wilson 95 % interval and the means a row of
rollouts reports (almonds in the mug, spilled, in the bottle, in other
containers), shared by evaluation, the benchmarks and the paper table."""

from __future__ import annotations

import numpy as np


def wilson_interval(k: int, n: int, z: float = 1.959964) -> list[float]:
    """The Wilson score interval (95 % by default) of k successes in n trials."""
    if n <= 0:
        raise ValueError(f"n={n!r} trials: an interval needs at least one")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [round(float(max(0.0, centre - half)), 4), round(float(min(1.0, centre + half)), 4)]


def success_cell(rows) -> dict:
    """k/n successes with their Wilson 95 % interval and the mean almond counts.

    With other containers on the table (rows with `in_others`, e.g. a
    distractor mug) also: `in_distractor_mean`, the mean almonds per
    container (`in_others_mean`, by name), `correct_mug` (k/n and ci95 of the
    rollouts whose target got strictly more almonds than every other mug) and
    `received` (how many rollouts each container got the most almonds in;
    "none" for no almonds anywhere or a tie).

    A rollout whose simulation went non-finite (`diverged`, see
    diverged_outcome) is a failure in k/n and every k/n above, is left out of
    the means, and is counted in `diverged`."""
    k, n = int(sum(bool(r["success"]) for r in rows)), len(rows)
    cell = {"k": k, "n": n, "ci95": wilson_interval(k, n),
            **{f"{key}_mean": mean_of(rows, key)
               for key in ("in_mug", "spilled", "in_bottle") if rows and key in rows[0]}}
    diverged = sum(bool(r.get("diverged")) for r in rows)
    if diverged:
        cell["diverged"] = diverged
    if rows and all("in_others" in r for r in rows if not r.get("diverged")) and any(
            "in_others" in r for r in rows):
        rows = [r for r in rows if not r.get("diverged")]
        names = sorted({name for r in rows for name in r["in_others"]})
        cell["in_distractor_mean"] = round(float(np.mean([r["in_distractor"] for r in rows])), 2)
        cell["in_others_mean"] = {name: round(float(np.mean([r["in_others"].get(name, 0)
                                                             for r in rows])), 2)
                                  for name in names}
        kc = int(sum(bool(r["correct_mug"]) for r in rows))
        cell["correct_mug"] = {"k": kc, "n": n, "ci95": wilson_interval(kc, n)}
        received: dict = {}
        for r in rows:
            key = r.get("received") or "none"
            received[key] = received.get(key, 0) + 1
        if diverged:
            received["diverged"] = diverged
        cell["received"] = dict(sorted(received.items()))
    return cell



def summary(values, scale: float = 1.0) -> dict | None:
    """min / median / max of `values` x `scale`, rounded (None when empty)."""
    if not values:
        return None
    v = np.asarray(values, float) * scale
    return {"min": round(float(v.min()), 1), "median": round(float(np.median(v)), 1),
            "max": round(float(v.max()), 1)}



def mean_of(rows, key, digits: int = 2):
    """Mean of `key` over the rows that have a number there (None: none has)."""
    values = [r[key] for r in rows if r.get(key) is not None]
    return round(float(np.mean(values)), digits) if values else None



def diverged_outcome(task: str, error) -> dict:
    """The row of a rollout whose simulation went non-finite (a SceneGraph
    NaN): a failed rollout, marked `diverged`, its almond counts unknown
    (None; the cell's means leave it out and count it in `diverged`)."""
    counts = {} if task == "sweep" else {"in_mug": None, "spilled": None, "in_bottle": None}
    return {**counts, "success": False, "diverged": True,
            "error": " ".join(str(error).split())[:200]}

