"""Post-processing of the meta-attention's proposals before they become
object hypotheses o_i (numpy in, numpy out):

* :func:`suppress_parts` -- drop boxes that are parts of a better-scoring
  object box (a mug's handle next to its body), which NMS keeps;
* :func:`nms_with_voting` -- greedy NMS whose kept boxes are refined by box
  voting, optionally keeping boxes at different depths apart.
"""

from __future__ import annotations

import numpy as np

from drake_objattn.perception.boxes import box_iou_np

__all__ = ["nms_with_voting", "suppress_parts"]


def suppress_parts(boxes, scores, *, area_ratio: float = 2.0, margin: float = 0.1,
                   inside: float = 0.6, behind: np.ndarray | None = None) -> np.ndarray:
    """Indices of the boxes that are not parts of a better-scoring object box.

    A box is a part when a higher-scoring box at least `area_ratio` times its
    area, grown by `margin` of its own size on every side, holds its centre
    and `inside` of its area (a mug's handle next to the mug's body). NMS does not remove these:
    their IoU with the whole is small. `behind` (N, N) bools
    (perception/occlusion.py): a box that lies behind the candidate whole,
    behind[whole, box], is another object seen behind it, not its part.
    Numpy in, numpy out; keeps the order.
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(b) == 0:
        return np.zeros(0, np.int64)
    area = np.prod(b[:, 2:] - b[:, :2], axis=1)
    size = b[:, 2:] - b[:, :2]
    grown = np.hstack([b[:, :2] - margin * size, b[:, 2:] + margin * size])
    keep = []
    for i in range(len(b)):
        lt = np.maximum(b[i, :2], grown[:, :2])
        rb = np.minimum(b[i, 2:], grown[:, 2:])
        covered = np.prod(np.clip(rb - lt, 0, None), axis=1) / max(area[i], 1e-9)
        centre = (b[i, :2] + b[i, 2:]) / 2
        holds_centre = np.all((grown[:, :2] <= centre) & (centre <= grown[:, 2:]), axis=1)
        part_of = ((s > s[i]) & (area >= area_ratio * area[i]) & (covered >= inside)
                   & holds_centre)
        if behind is not None:
            part_of &= ~behind[:, i]
        if not part_of.any():
            keep.append(i)
    return np.asarray(keep, np.int64)


def nms_with_voting(boxes, scores, *, iou: float, vote_iou: float = 0.5, top_n: int = 30,
                    near: np.ndarray | None = None, depth_gap: float = 0.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Greedy NMS at `iou` whose kept boxes are refined by box voting: each
    becomes the score-weighted mean of all boxes overlapping it by at least
    `vote_iou` (itself included), which localises an object better than any
    single anchor's regression. Numpy; inputs sorted or not.

    With `near` (N,) near-surface depths (perception/occlusion.py) and
    `depth_gap` > 0, two boxes whose near surfaces lie `depth_gap` or more
    apart neither suppress nor vote for each other: one sees an object, or
    the inside of an open one, behind the other's."""
    from drake_objattn.perception.occlusion import behind as behind_of

    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    d = (np.full(len(b), np.inf) if near is None
         else np.asarray(near, dtype=np.float64).reshape(-1))
    if d.shape != s.shape:
        raise ValueError(f"near has shape {d.shape}, expected {s.shape}")
    order = np.argsort(-s, kind="stable")
    b, s, d = b[order], s[order], d[order]
    if len(b) == 0:
        return np.zeros((0, 4), np.float32), np.zeros(0, np.float32)
    overlap = box_iou_np(b, b)
    layered = behind_of(d, depth_gap)  # [i, k]: k lies behind i
    apart = layered | layered.T  # symmetric
    alive = np.ones(len(b), bool)
    kept_boxes, kept_scores = [], []
    for i in range(len(b)):
        if not alive[i]:
            continue
        voters = (overlap[i] >= vote_iou) & ~apart[i]
        w = s[voters][:, None]
        kept_boxes.append((b[voters] * w).sum(axis=0) / w.sum())
        kept_scores.append(s[i])
        alive &= (overlap[i] < iou) | apart[i]
        if len(kept_boxes) == top_n:
            break
    return np.asarray(kept_boxes, np.float32), np.asarray(kept_scores, np.float32)
