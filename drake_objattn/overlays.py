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
    from drake_objattn.perception.loaded_models import Perception, PerceptionConfig
    from drake_objattn.simulate import render_now, write_png

    station = MakeObjAttnDiagram(scenario)
    rgb, _ = render_now(station, station.diagram.CreateDefaultContext())
    perception = Perception(PerceptionConfig(proposer_weights=str(weights or "")))
    maps = perception.backbone_maps(rgb)
    boxes, _ = perception.propose(maps, (rgb.shape[1], rgb.shape[0]))
    return write_png(out, draw_boxes(rgb, boxes))


RED = (235, 30, 30)


def draw_attention(rgb: np.ndarray, boxes: np.ndarray, probs: np.ndarray, *,
                   scale: int = 2) -> np.ndarray:
    """The paper's figure style: every proposal outlined in blue, and the soft
    attention p(o_i|w_j) as red fills whose opacity is the probability (the
    argmax box also outlined in red)."""
    import cv2

    image = draw_boxes(rgb, boxes, scale=scale).astype(np.float32)
    boxes_px = np.round(np.asarray(boxes).reshape(-1, 4) * scale).astype(int)
    for row in np.atleast_2d(probs):
        if row.size == 0:
            continue
        for (x0, y0, x1, y1), p in zip(boxes_px, row / max(float(row.max()), 1e-9)):
            region = image[y0:y1, x0:x1]
            region[:] = (1 - 0.55 * p) * region + 0.55 * p * np.asarray(RED, np.float32)
        x0, y0, x1, y1 = boxes_px[int(np.argmax(row))]
        image = np.ascontiguousarray(image)
        cv2.rectangle(image, (x0, y0), (x1 - 1, y1 - 1), RED, 2)
    return image.clip(0, 255).astype(np.uint8)


def show_attention(scenario, *, attention: Path, out: Path, meshcat=None) -> Path:
    """Renders the scenario's first frame, runs perception and the attention,
    writes the overlay PNG and, with a Meshcat, draws the same in 3D (each
    proposal as a flat box at its depth: blue, the attended ones red with the
    probability as opacity)."""
    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.simulate import write_png
    from drake_objattn.tasks.evaluate_attention import scene_frame

    model = load_attention(attention)
    rgb, _, station, hypotheses = scene_frame(scenario, perception_for(model))
    _, _, _, probs = model.hard_attention(hypotheses.features, hypotheses.normalized_boxes(),
                                          hypotheses.scores)
    path = write_png(out, draw_attention(rgb, hypotheses.boxes, probs))
    if meshcat is not None:
        _meshcat_overlay(meshcat, station, hypotheses, probs)
    return path


def _meshcat_overlay(meshcat, station, hypotheses, probs) -> None:
    from pydrake.geometry import Box, Rgba
    from pydrake.math import RigidTransform

    from drake_objattn.simulate import render_depth

    depth = render_depth(station)
    info, X_WC = station.camera_info, station.X_WC
    fx, fy, cx, cy = info.focal_x(), info.focal_y(), info.center_x(), info.center_y()
    weight = probs.max(axis=0) / max(float(probs.max()), 1e-9) if probs.size else []
    meshcat.Delete("/attention")
    best, framed = int(np.argmax(weight)) if len(weight) else -1, False
    for i, (x0, y0, x1, y1) in enumerate(hypotheses.boxes):
        u, v = int((x0 + x1) / 2), int((y0 + y1) / 2)
        z = float(depth[min(v, depth.shape[0] - 1), min(u, depth.shape[1] - 1)])
        if not np.isfinite(z) or z <= 0:
            continue
        p_C = np.array([(u - cx) / fx * z, (v - cy) / fy * z, z])
        size = [max((x1 - x0) / fx * z, 0.005), max((y1 - y0) / fy * z, 0.005), 0.002]
        w = float(weight[i]) if len(weight) else 0.0
        color = Rgba(0.9, 0.1, 0.1, 0.2 + 0.7 * w) if w > 0.2 else Rgba(0.15, 0.35, 1.0, 0.35)
        meshcat.SetObject(f"/attention/box{i}", Box(*size), color)
        meshcat.SetTransform(f"/attention/box{i}",
                             X_WC @ RigidTransform(p_C - [0, 0, 0.01]))
        if i == best:  # the replay opens on the attended object
            from drake_objattn.replay_view import frame_on

            frame_on(meshcat, X_WC.multiply(p_C))
            framed = True
    if not framed:
        from drake_objattn.replay_view import frame_on_object

        frame_on_object(meshcat, station.world)
