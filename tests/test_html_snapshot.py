"""Tests for drake_objattn.html_snapshot: headless-Chromium screenshots of
Drake Meshcat StaticHtml() replays actually contain the rendered scene.

Browser tests skip when chromium is not installed, unless the CI environment
variable is set (CI=true etc.), in which case they fail instead.
"""

import os
import time

import numpy as np
import pytest

from drake_objattn import html_snapshot as hs
from drake_objattn.html_snapshot import (
    ChromiumNotFoundError,
    blank_stats,
    image_is_blank,
    load_rgb,
    snapshot_html,
)

W, H = 640, 480


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def _require(backend: str) -> None:
    missing = []
    if hs.find_chromium() is None:
        missing.append("chromium")
    if backend == "selenium" and hs.find_chromedriver() is None:
        missing.append("chromedriver")
    if not missing:
        return
    msg = (f"{' and '.join(missing)} not installed (run .ci/install_chromium.sh"
           " or apt-get install -y chromium chromium-driver)")
    if _in_ci():
        pytest.fail(f"CI is set but {msg}")
    pytest.skip(msg)


def _red_pixels(rgb: np.ndarray) -> int:
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return int(((r > 180) & (g < 70) & (b < 70)).sum())


@pytest.fixture(scope="module")
def meshcat():
    from pydrake.geometry import Meshcat
    m = Meshcat()
    yield m
    del m


@pytest.fixture(scope="module")
def box_html(meshcat, tmp_path_factory):
    from pydrake.geometry import Box, Rgba
    meshcat.Delete()
    meshcat.SetObject("/box", Box(0.2, 0.2, 0.2), Rgba(1, 0, 0, 1))
    path = tmp_path_factory.mktemp("html") / "box.html"
    path.write_text(meshcat.StaticHtml())
    meshcat.Delete()
    return path


@pytest.mark.parametrize("backend", ["selenium", "cli"])
def test_meshcat_box_snapshot_not_blank(box_html, tmp_path, backend):
    _require(backend)
    png = tmp_path / "box.png"
    t0 = time.monotonic()
    out = snapshot_html(box_html, png, width=W, height=H, backend=backend)
    dt = time.monotonic() - t0
    print(f"{backend} snapshot took {dt:.2f}s")
    assert out == png and png.is_file()
    # Atomic write: no temp files left next to the PNG.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["box.png"]
    rgb = load_rgb(png)
    assert rgb.shape == (H, W, 3)
    stats = blank_stats(rgb)
    assert not image_is_blank(rgb), stats
    assert _red_pixels(rgb) >= 100, (
        f"red box not visible: {_red_pixels(rgb)} red pixels, {stats}")
    assert dt < 15, f"snapshot too slow: {dt:.1f}s"


def test_multibody_recording_snapshot(meshcat, tmp_path):
    """MultibodyPlant + MeshcatVisualizer with a published recording."""
    _require("auto")
    from pydrake.geometry import Box, MeshcatVisualizer
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.multibody.tree import SpatialInertia
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    meshcat.Delete()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    body = plant.AddRigidBody(
        "box", SpatialInertia.SolidBoxWithMass(1.0, 0.2, 0.2, 0.2))
    plant.RegisterVisualGeometry(body, RigidTransform(), Box(0.2, 0.2, 0.2),
                                 "box_visual", np.array([1.0, 0.0, 0.0, 1.0]))
    plant.WeldFrames(plant.world_frame(), body.body_frame())
    plant.Finalize()
    vis = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    diagram = builder.Build()
    sim = Simulator(diagram)
    vis.StartRecording()
    sim.AdvanceTo(0.1)
    vis.StopRecording()
    vis.PublishRecording()
    html = tmp_path / "mbp.html"
    html.write_text(meshcat.StaticHtml())
    meshcat.Delete()

    png = tmp_path / "mbp.png"
    snapshot_html(html, png, width=W, height=H)
    rgb = load_rgb(png)
    assert not image_is_blank(rgb), blank_stats(rgb)
    assert _red_pixels(rgb) >= 100, blank_stats(rgb)


def test_blank_html_page_is_judged_blank(tmp_path):
    """The blank check can fail: an empty page screenshots as blank."""
    _require("auto")
    html = tmp_path / "blank.html"
    html.write_text("<!doctype html><html><body style='margin:0;"
                    "background:#ffffff'></body></html>")
    png = tmp_path / "blank.png"
    snapshot_html(html, png, width=W, height=H, wait_s=0.2,
                  require_webgl=False)
    rgb = load_rgb(png)
    assert rgb.shape == (H, W, 3)
    assert image_is_blank(rgb), blank_stats(rgb)
    assert _red_pixels(rgb) == 0


def test_image_is_blank_synthetic():
    flat = np.full((60, 80, 3), 200, np.uint8)
    assert image_is_blank(flat)
    assert image_is_blank(np.zeros((60, 80, 4), np.uint8))  # RGBA black
    noisy = flat.copy()
    noisy += np.random.default_rng(0).integers(0, 3, flat.shape, dtype=np.uint8)
    assert image_is_blank(noisy)  # sensor-level noise is still blank
    drawn = flat.copy()
    drawn[20:40, 30:50] = (255, 0, 0)  # ~8% of pixels
    assert not image_is_blank(drawn)
    assert blank_stats(drawn)["dominant"] == (200, 200, 200)
    assert not image_is_blank(np.linspace(0, 1, 60 * 80 * 3).reshape(60, 80, 3))


def test_missing_binaries_raise_clear_error(monkeypatch, tmp_path):
    html = tmp_path / "x.html"
    html.write_text("<html></html>")
    monkeypatch.setenv("CHROMIUM_BIN", str(tmp_path / "no-such-chromium"))
    with pytest.raises(ChromiumNotFoundError, match="chromium not found"):
        snapshot_html(html, tmp_path / "x.png")
    monkeypatch.delenv("CHROMIUM_BIN")
    if hs.find_chromium() is None:
        return
    monkeypatch.setenv("CHROMEDRIVER_BIN", str(tmp_path / "no-such-driver"))
    with pytest.raises(ChromiumNotFoundError, match="chromedriver not found"):
        snapshot_html(html, tmp_path / "x.png", backend="selenium")
    assert not (tmp_path / "x.png").exists()
