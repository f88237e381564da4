"""Pictures of what perception sees: proposals in blue on the head camera."""

from __future__ import annotations

from pathlib import Path

import numpy as np

BLUE = (40, 90, 255)  # RGB


def draw_boxes(rgb: np.ndarray, boxes: np.ndarray, *, color=BLUE, thickness: int = 1,
               scale: int = 2) -> np.ndarray:
    """A copy of `rgb`, upscaled `scale` times, with `boxes` outlined."""
    import cv2

    image = cv2.resize(rgb, (rgb.shape[1] * scale, rgb.shape[0] * scale),
                       interpolation=cv2.INTER_NEAREST)
    for x0, y0, x1, y1 in np.round(np.asarray(boxes).reshape(-1, 4) * scale).astype(int):
        cv2.rectangle(image, (x0, y0), (x1 - 1, y1 - 1), color, thickness)
    return image


def show_proposals(scenario, *, out: Path, weights: Path | None = None) -> Path:
    """Renders the scenario's initial head-camera frame and draws its proposals."""
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.simulate import render_now, write_png
    from drake_objattn.systems.perception import Perception, PerceptionConfig

    station = MakeObjAttnDiagram(scenario)
    rgb, _ = render_now(station, station.diagram.CreateDefaultContext())
    perception = Perception(PerceptionConfig(proposer_weights=str(weights or "")))
    maps = perception.backbone_maps(rgb)
    boxes, _ = perception.propose(maps, (rgb.shape[1], rgb.shape[0]))
    return write_png(out, draw_boxes(rgb, boxes))
