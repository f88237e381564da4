"""tests/browser.py: headless-Chromium screenshots of Drake Meshcat
StaticHtml() replays show the rendered WebGL scene, and the blank check
tells a rendered scene from an empty page.

Browser tests skip when chromium, chromedriver or selenium is missing,
unless CI is set (CI=true), in which case they fail.
"""


import numpy as np
import pytest

from browser import (
    BrowserError,
    blank_stats,
    image_is_blank,
    load_rgb,
    require_browser,
    screenshot_html,
)

W, H = 640, 480


def _red_pixels(rgb: np.ndarray) -> int:
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return int(((r > 180) & (g < 70) & (b < 70)).sum())


@pytest.fixture(scope="module")
def meshcat():
    from pydrake.geometry import Meshcat
    m = Meshcat()
    yield m
    del m


def test_meshcat_box_screenshot_not_blank(meshcat, tmp_path):
    require_browser()
    from pydrake.geometry import Box, Rgba
    meshcat.Delete()
    meshcat.SetObject("/box", Box(0.2, 0.2, 0.2), Rgba(1, 0, 0, 1))
    html = tmp_path / "box.html"
    html.write_text(meshcat.StaticHtml())
    meshcat.Delete()
    png = tmp_path / "box.png"
    assert screenshot_html(html, png, width=W, height=H) == png
    rgb = load_rgb(png)
    assert rgb.shape == (H, W, 3)
    stats = blank_stats(rgb)
    assert not image_is_blank(rgb), stats
    assert _red_pixels(rgb) >= 100, f"red box not visible: {_red_pixels(rgb)} red pixels, {stats}"


def test_multibody_recording_screenshot(meshcat, tmp_path):
    """MultibodyPlant + MeshcatVisualizer with a published recording."""
    require_browser()
    from pydrake.geometry import Box, MeshcatVisualizer
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.multibody.tree import SpatialInertia
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    meshcat.Delete()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    body = plant.AddRigidBody("box", SpatialInertia.SolidBoxWithMass(1.0, 0.2, 0.2, 0.2))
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

    rgb = load_rgb(screenshot_html(html, tmp_path / "mbp.png", width=W, height=H))
    assert not image_is_blank(rgb), blank_stats(rgb)
    assert _red_pixels(rgb) >= 100, blank_stats(rgb)


def test_blank_html_page_is_judged_blank(tmp_path):
    """The blank check can fail: an empty page screenshots as blank, and a
    page without WebGL is refused when a WebGL scene is required."""
    require_browser()
    html = tmp_path / "blank.html"
    html.write_text("<!doctype html><html><body style='margin:0;background:#ffffff'></body></html>")
    rgb = load_rgb(screenshot_html(html, tmp_path / "blank.png", width=W, height=H, wait_s=0.2,
                                   require_webgl=False))
    assert rgb.shape == (H, W, 3)
    assert image_is_blank(rgb), blank_stats(rgb)
    assert _red_pixels(rgb) == 0
    with pytest.raises(BrowserError, match="no WebGL canvas"):
        screenshot_html(html, tmp_path / "blank2.png", width=W, height=H, timeout_s=2.0)
    assert not (tmp_path / "blank2.png").exists()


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


def test_missing_chromedriver_gives_a_clear_error(monkeypatch, tmp_path):
    html = tmp_path / "x.html"
    html.write_text("<html></html>")
    monkeypatch.setenv("CHROMEDRIVER_BIN", str(tmp_path / "no-such-driver"))
    with pytest.raises(BrowserError, match="chromedriver.* not installed"):
        screenshot_html(html, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
