"""Every notebook runs top to bottom in its fast mode (code cells exec'd in
order in one namespace, no Jupyter needed; nbclient is not installed), and
what it computes is checked against what the notebook claims to show."""

import json

import matplotlib
import numpy as np
import pytest

from conftest import ROOT

NOTEBOOKS = {p.name: p for p in sorted((ROOT / "notebooks").glob("*.ipynb"))}


def _iou(a, b):
    from drake_objattn.perception.boxes import box_iou_np

    return float(box_iou_np(np.asarray(a, float).reshape(1, 4), np.asarray(b, float).reshape(1, 4))[0, 0])


def run_notebook(name, monkeypatch) -> dict:
    """Executes notebooks/<name> in fast mode; returns its namespace."""
    matplotlib.use("Agg")
    monkeypatch.setenv("OBJATTN_NOTEBOOK_FAST", "1")
    monkeypatch.chdir(ROOT / "notebooks")
    path = NOTEBOOKS[name]
    cells = json.loads(path.read_text())["cells"]
    assert any(c["cell_type"] == "code" for c in cells), f"{name} has no code"
    namespace = {"__name__": "__notebook__"}
    for i, cell in enumerate(cells):
        if cell["cell_type"] == "code":
            source = "".join(cell["source"])
            exec(compile(source, f"{name}[cell {i}]", "exec"), namespace)  # noqa: S102
    assert namespace["FAST"] is True  # the fast mode really was on
    return namespace


def test_the_notebooks_are_the_tested_ones():
    assert set(NOTEBOOKS) == {"pour_world.ipynb", "pour_closed_loop.ipynb"}


def test_pour_world_notebook(monkeypatch):
    ns = run_notebook("pour_world.ipynb", monkeypatch)
    station, scenario = ns["station"], ns["scenario"]
    assert station.diagram.get_name() == "objattn_pour"
    ports = {station.diagram.get_output_port(i).get_name()
             for i in range(station.diagram.num_output_ports())}
    assert {"camera.rgb_image", "camera.label_image", "pr2.state"} <= ports
    h, w = scenario.camera.height, scenario.camera.width
    assert ns["rgb"].shape[:2] == (h, w) == ns["label"].shape[:2] == (240, 320)
    assert ns["rgb"].std() > 5  # not a blank frame
    # The brown mug is in view: a few thousand pixels, inside the frame.
    mug_pixels = int((ns["label"] == int(ns["mug"].body.index())).sum())
    assert 500 < mug_pixels < 0.25 * h * w, mug_pixels
    # Zero torques, arm gravity-free: after 0.2 s the arm still holds q0.
    assert ns["context"].get_time() == pytest.approx(0.2)
    np.testing.assert_allclose(ns["q"], scenario.pr2.right_arm_q0, atol=1e-4)


def test_pour_closed_loop_notebook(monkeypatch):
    from drake_objattn.systems.task_attention import nu_from_vector
    from drake_objattn.perception.boxes import gt_boxes_from_label
    from drake_objattn.tasks.pour.conditions import heldout_positions

    ns = run_notebook("pour_closed_loop.ipynb", monkeypatch)
    scenario, episode = ns["scenario"], ns["episode"]
    # The pink mug at held-out position 0.
    assert ns["spot"] == heldout_positions(scenario, 8)[0]
    mug = next(p for p in episode.objects if p.name == "mug")
    assert mug.variant == "pink" and mug.xy_yaw == list(ns["spot"])
    assert len(ns["policy"].extra["gps"]["conditions"]) == 16
    # The attention puts most of its mass on one box (with depth occlusion a
    # second box on the mug, 5 cm or more deeper, survives NMS and takes the rest).
    hypotheses, probs = ns["hypotheses"], ns["probs"]
    assert len(hypotheses) >= 1 and probs.shape == (1, len(hypotheses))
    assert probs.max() > 0.6
    # In the closed loop, nu's box lies on the mug's visible pixels.
    loop, context = ns["loop"], ns["context"]
    assert context.get_time() == pytest.approx(0.5)
    nu = nu_from_vector(loop.diagram.GetOutputPort("attention.nu").Eval(context), 1)[0]
    label = np.asarray(loop.diagram.GetOutputPort("camera.label_image").Eval(context).data)[..., 0]
    gt = gt_boxes_from_label(label, {"mug": loop.station.world.objects["mug"]})["mug"]
    w, h = episode.camera.width, episode.camera.height
    assert _iou(nu[:4] * [w, h, w, h], gt) >= 0.5, (nu, gt)
    # ... and that box is the one on the mug (the mug has not moved at 0.5 s).
    assert _iou(hypotheses.boxes[int(np.argmax(probs[0]))], gt) >= 0.5
    # Half a second in, the almonds are all still counted somewhere, in the bottle.
    counts = ns["counts"]
    assert counts.in_mug + counts.spilled + counts.in_bottle == episode.held.num_almonds == 8
    assert counts.in_bottle == 8 and not counts.success
