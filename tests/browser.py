"""Test helper: screenshot a local HTML page (a Meshcat ``StaticHtml()``
replay) in headless Chromium through Selenium, and judge whether an image is
blank.

Needs ``chromium`` and ``chromedriver`` (.ci/install_chromium.sh) and the
``selenium`` test extra. There is no GPU here: WebGL runs on SwiftShader,
opted in by ``--enable-unsafe-swiftshader`` (the implicit software fallback
is deprecated). Never pass ``--disable-software-rasterizer``: WebGL then gets
no context and a Meshcat page renders white.

    from browser import require_browser, screenshot_html, load_rgb, image_is_blank
    require_browser()
    assert not image_is_blank(load_rgb(screenshot_html("replay.html", "replay.png")))
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",  # WebGL still gets a SwiftShader context
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--no-first-run",
    "--disable-quic",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--force-device-scale-factor=1",
)

# Debian's /usr/bin/chromium is a shell wrapper that adds flags of its own
# (e.g. --enable-gpu-rasterization); the binary behind it is used directly.
_DEBIAN_CHROMIUM = "/usr/lib/chromium/chromium"

# The biggest live WebGL canvas on the page, as {w, h}, or null.
_JS_WEBGL_CANVAS = r"""
let best = null;
for (const c of document.querySelectorAll('canvas')) {
  let gl = null;
  try { gl = c.getContext('webgl2') || c.getContext('webgl'); } catch (e) {}
  if (gl && !gl.isContextLost() && (!best || c.width * c.height > best.w * best.h))
    best = {w: c.width, h: c.height};
}
return best;
"""

# Async: call back after n animation frames.
_JS_FRAMES = r"""
const done = arguments[arguments.length - 1];
let n = arguments[0];
(function step() { if (--n <= 0) done(true); else requestAnimationFrame(step); })();
"""


class BrowserError(RuntimeError):
    """The browser is missing, or it did not render the page."""


def chromium_binary() -> str | None:
    """$CHROMIUM_BIN, else Debian's chromium binary, else chromium on PATH."""
    if "CHROMIUM_BIN" in os.environ:
        path = os.environ["CHROMIUM_BIN"]
        return path if os.access(path, os.X_OK) else None
    if os.access(_DEBIAN_CHROMIUM, os.X_OK):
        return _DEBIAN_CHROMIUM
    return shutil.which("chromium") or shutil.which("chromium-browser")


def chromedriver_binary() -> str | None:
    """$CHROMEDRIVER_BIN, else chromedriver on PATH."""
    if "CHROMEDRIVER_BIN" in os.environ:
        path = os.environ["CHROMEDRIVER_BIN"]
        return path if os.access(path, os.X_OK) else None
    return shutil.which("chromedriver") or (
        "/usr/bin/chromedriver" if os.access("/usr/bin/chromedriver", os.X_OK) else None)


def missing_browser() -> str | None:
    """What of chromium, chromedriver, selenium is missing, or None."""
    missing = [name for name, found in (("chromium", chromium_binary()),
                                        ("chromedriver", chromedriver_binary())) if not found]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("selenium")
    if not missing:
        return None
    return (f"{' and '.join(missing)} not installed (run .ci/install_chromium.sh; "
            "pip install -e .[test])")


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def require_browser() -> None:
    """Skip the calling test without a browser; in CI (CI=true), fail it."""
    msg = missing_browser()
    if msg is None:
        return
    if _in_ci():
        pytest.fail(f"CI is set but {msg}")
    pytest.skip(msg)


#: Seconds a page may take to load, or a script to finish, on a loaded machine.
PAGE_TIMEOUT_S = 120.0


def screenshot_html(html_path, png_path, *, width: int = 800, height: int = 600,
                    wait_s: float = 1.0, timeout_s: float = 60.0,
                    require_webgl: bool = True) -> Path:
    """Load local ``html_path`` in headless Chromium and save a ``width`` x
    ``height`` PNG of the viewport to ``png_path`` (returned).

    With ``require_webgl`` it waits (up to ``timeout_s``) for a WebGL canvas
    and raises :class:`BrowserError` if none appears. Then it waits
    ``wait_s`` for Meshcat to decode its embedded scene and a few animation
    frames to be drawn.
    """
    from selenium import webdriver
    from selenium.common.exceptions import TimeoutException, WebDriverException
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.support.ui import WebDriverWait

    html_path, png_path = Path(html_path).resolve(), Path(png_path)
    if not html_path.is_file():
        raise FileNotFoundError(f"HTML file not found: {html_path}")
    if (msg := missing_browser()) is not None:
        raise BrowserError(msg)
    with tempfile.TemporaryDirectory(prefix="objattn_chromium_",
                                     ignore_cleanup_errors=True) as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = chromium_binary()
        for flag in (*CHROMIUM_FLAGS, f"--window-size={width},{height}",
                     f"--user-data-dir={profile}"):
            options.add_argument(flag)
        service = Service(executable_path=chromedriver_binary(), log_output=subprocess.DEVNULL)
        try:
            driver = webdriver.Chrome(options=options, service=service)
        except WebDriverException as e:
            raise BrowserError(f"could not start headless chromium: {e.msg}") from e
        try:
            # The page and script limits stay generous whatever the WebGL
            # wait: a loaded machine loads even a blank page slowly.
            driver.set_page_load_timeout(max(timeout_s, PAGE_TIMEOUT_S))
            driver.set_script_timeout(max(timeout_s, PAGE_TIMEOUT_S))
            # The viewport itself is width x height (a window size may include
            # browser decorations); selenium passes this DevTools command on.
            driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
                "width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
            driver.get(html_path.as_uri())  # returns once the page has loaded
            if require_webgl:
                try:
                    WebDriverWait(driver, timeout_s, poll_frequency=0.05).until(
                        lambda d: d.execute_script(_JS_WEBGL_CANVAS))
                except TimeoutException:
                    raise BrowserError(
                        f"no WebGL canvas in {html_path} after {timeout_s} s (is SwiftShader "
                        "disabled, e.g. by --disable-software-rasterizer?)") from None
            time.sleep(wait_s)
            driver.execute_async_script(_JS_FRAMES, 3)
            png = driver.get_screenshot_as_png()
        except WebDriverException as e:
            raise BrowserError(f"chromium failed on {html_path}: {e.msg}") from e
        finally:
            driver.quit()
    png_path.write_bytes(png)
    return png_path


def load_rgb(path) -> np.ndarray:
    """An image file as an (H, W, 3) uint8 RGB array."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise FileNotFoundError(f"cannot read an image from {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def blank_stats(rgb, *, tol: int = 16) -> dict:
    """What :func:`image_is_blank` looks at: ``dominant`` (the most common
    colour), ``fraction_off`` (the fraction of pixels farther than ``tol`` from
    it in some channel) and ``std`` (per-channel std, averaged)."""
    a = np.asarray(rgb)
    if a.ndim == 2:
        a = np.stack([a] * 3, axis=-1)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"expected an (H, W, 3) or (H, W, 4) image, got {a.shape}")
    a = a[..., :3]
    if np.issubdtype(a.dtype, np.floating) and a.size and a.max() <= 1.0:
        a = a * 255.0
    flat = np.clip(a, 0, 255).astype(np.uint8).reshape(-1, 3)
    if flat.shape[0] == 0:
        return {"dominant": (0, 0, 0), "fraction_off": 0.0, "std": 0.0}
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    dominant = colours[counts.argmax()].astype(np.int16)
    off = np.abs(flat.astype(np.int16) - dominant).max(axis=1) > tol
    return {"dominant": tuple(int(v) for v in dominant), "fraction_off": float(off.mean()),
            "std": float(flat.astype(np.float32).std(axis=0).mean())}


def image_is_blank(rgb, *, tol: int = 16, min_fraction: float = 0.005,
                   min_std: float = 2.0) -> bool:
    """True if the image is (nearly) one flat colour: fewer than
    ``min_fraction`` of its pixels differ from the dominant colour by more
    than ``tol``, or its colour std is below ``min_std``. A white page, a
    black failed-WebGL canvas or a bare clear colour are blank; a Meshcat
    scene (background gradient, grid, objects) is not."""
    s = blank_stats(rgb, tol=tol)
    return s["fraction_off"] < min_fraction or s["std"] < min_std
