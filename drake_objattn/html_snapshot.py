"""Screenshot local HTML files (e.g. Drake Meshcat ``StaticHtml()`` replays)
with headless Chromium, and decide whether a screenshot is blank.

Works without a GPU: Chromium's WebGL runs on SwiftShader (software Vulkan
behind ANGLE).  ``--enable-unsafe-swiftshader`` is passed explicitly because
the implicit software-WebGL fallback is deprecated in current Chromium
(it logs "Automatic fallback to software WebGL has been deprecated").
Do NOT pass ``--disable-software-rasterizer``: that removes SwiftShader, WebGL
gets no context and a Meshcat page renders as a plain white page.

Two backends:

* ``"selenium"`` (needs ``chromedriver``): loads the page, waits until a
  WebGL canvas exists and has drawn at least a few animation frames, plus
  ``wait_s`` of settle time for Meshcat's asynchronously decoded scene
  commands, then screenshots the exact ``width`` x ``height`` viewport.  It
  raises :class:`SnapshotError` if the page never gets a WebGL context.
* ``"cli"`` (needs only ``chromium``): ``chromium --headless --screenshot
  --virtual-time-budget=<wait_s ms>``.  Virtual time does not advance while
  loads are pending, so the budget is counted after the page has loaded.

``backend="auto"`` (default) uses selenium when chromedriver is installed and
falls back to the CLI otherwise.

Example::

    from drake_objattn.html_snapshot import snapshot_html, load_rgb, image_is_blank
    snapshot_html("replay.html", "replay.png", width=800, height=600)
    assert not image_is_blank(load_rgb("replay.png"))
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drake_objattn.atomic_io import atomic_write

PathLike = str | os.PathLike

__all__ = [
    "SnapshotError",
    "ChromiumNotFoundError",
    "CHROMIUM_FLAGS",
    "find_chromium",
    "find_chromedriver",
    "chromium_available",
    "snapshot_html",
    "load_rgb",
    "blank_stats",
    "image_is_blank",
]

# Flags that work on this GPU-less machine.  --disable-gpu does not stop WebGL:
# Chromium still creates a SwiftShader-backed WebGL context (opted in by
# --enable-unsafe-swiftshader).
CHROMIUM_FLAGS: tuple = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--disable-extensions",
    "--hide-scrollbars",
    "--mute-audio",
    "--force-device-scale-factor=1",
)

_CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "chrome")
# Debian's /usr/bin/chromium is a shell wrapper (it prints a harmless
# "[: ...: unexpected operator" from its /dev/shm check); the real binary lives
# here and is what we prefer to exec.
_CHROMIUM_REAL = ("/usr/lib/chromium/chromium",)


class SnapshotError(RuntimeError):
    """Taking the screenshot failed."""


class ChromiumNotFoundError(SnapshotError, FileNotFoundError):
    """A required browser binary (chromium or chromedriver) is missing."""


def find_chromium() -> str | None:
    """Path of a Chromium executable, or None.  ``$CHROMIUM_BIN`` overrides."""
    env = os.environ.get("CHROMIUM_BIN")
    if env:
        return env if os.access(env, os.X_OK) else None
    for p in _CHROMIUM_REAL:
        if os.access(p, os.X_OK):
            return p
    for name in _CHROMIUM_NAMES:
        p = shutil.which(name)
        if p:
            return p
    return None


def find_chromedriver() -> str | None:
    """Path of chromedriver, or None.  ``$CHROMEDRIVER_BIN`` overrides."""
    env = os.environ.get("CHROMEDRIVER_BIN")
    if env:
        return env if os.access(env, os.X_OK) else None
    for p in ("/usr/bin/chromedriver", "/usr/lib/chromium/chromedriver"):
        if os.access(p, os.X_OK):
            return p
    return shutil.which("chromedriver")


def chromium_available(backend: str = "auto") -> bool:
    """True if the binaries needed by ``backend`` are installed."""
    if find_chromium() is None:
        return False
    if backend == "selenium":
        return find_chromedriver() is not None
    return True


def _require_chromium() -> str:
    path = find_chromium()
    if path is None:
        raise ChromiumNotFoundError(
            "chromium not found (looked for /usr/lib/chromium/chromium and "
            f"{', '.join(_CHROMIUM_NAMES)} on PATH; set $CHROMIUM_BIN to "
            "override). Install it with: sudo .ci/install_chromium.sh  "
            "(apt-get install -y chromium chromium-driver)")
    return path


def _require_chromedriver() -> str:
    path = find_chromedriver()
    if path is None:
        raise ChromiumNotFoundError(
            "chromedriver not found (looked for /usr/bin/chromedriver and "
            "chromedriver on PATH; set $CHROMEDRIVER_BIN to override). "
            "Install it with: sudo .ci/install_chromium.sh  "
            "(apt-get install -y chromium-driver), or use backend='cli'.")
    return path


def _atomic_write_png(png_bytes: bytes, png_path: Path) -> None:
    if not png_bytes.startswith(b"\x89PNG\r\n\x1a\n"):
        raise SnapshotError(f"browser did not return PNG data for {png_path}")
    atomic_write(png_path, png_bytes)


def snapshot_html(
    html_path: PathLike,
    png_path: PathLike,
    *,
    width: int = 800,
    height: int = 600,
    wait_s: float = 1.0,
    timeout_s: float = 60.0,
    backend: str = "auto",
    require_webgl: bool = True,
    extra_flags: Sequence[str] = (),
) -> Path:
    """Render local ``html_path`` in headless Chromium and write a PNG.

    Args:
      html_path: local HTML file (e.g. ``meshcat.StaticHtml()`` saved to disk).
      png_path: output PNG; written atomically (temp file + ``os.replace``).
      width, height: viewport size in CSS pixels == PNG size (scale 1).
      wait_s: settle time after the page (and, for selenium, its WebGL
        canvas) is ready; for the CLI backend it is the virtual-time budget.
      timeout_s: hard limit for browser start + load + render.
      backend: "auto" | "selenium" | "cli".
      require_webgl: selenium only: raise if no WebGL canvas appears.
      extra_flags: additional Chromium command-line flags.

    Returns:
      ``Path(png_path)``.

    Raises:
      ChromiumNotFoundError: chromium (or, for selenium, chromedriver) missing.
      SnapshotError: the browser failed, timed out or produced no WebGL.
      FileNotFoundError: ``html_path`` does not exist.
    """
    html_path = Path(html_path).resolve()
    png_path = Path(png_path)
    if not html_path.is_file():
        raise FileNotFoundError(f"HTML file not found: {html_path}")
    if backend not in ("auto", "selenium", "cli"):
        raise ValueError(f"unknown backend {backend!r}")
    chromium = _require_chromium()
    if backend == "auto":
        backend = "selenium" if find_chromedriver() else "cli"
    flags = list(CHROMIUM_FLAGS) + [f"--window-size={width},{height}"]
    flags += list(extra_flags)
    with tempfile.TemporaryDirectory(prefix="snapshot_chromium_",
                                     ignore_cleanup_errors=True) as profile:
        flags.append(f"--user-data-dir={profile}")
        if backend == "cli":
            png = _snapshot_cli(chromium, flags, html_path, profile,
                                wait_s=wait_s, timeout_s=timeout_s)
        else:
            png = _snapshot_selenium(chromium, _require_chromedriver(), flags,
                                     html_path, width=width, height=height,
                                     wait_s=wait_s, timeout_s=timeout_s,
                                     require_webgl=require_webgl)
    _atomic_write_png(png, png_path)
    return png_path


def _run_killing_group(cmd: list, timeout_s: float):
    """Run cmd in its own session; on timeout kill the whole process group
    (chromium's renderer/GPU children too) and return None."""
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout_s)
        return proc.returncode, err
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.communicate()
        return None, ""


# Chromium 156 (headless --screenshot) sometimes never writes the screenshot
# and never exits when --virtual-time-budget is small (<= ~100 ms hung in 4/6
# runs here); 1000+ ms was reliable (0 hangs in 20+ runs).
_CLI_MIN_BUDGET_MS = 1000


def _snapshot_cli(chromium: str, flags: list, html_path: Path, workdir: str,
                  *, wait_s: float, timeout_s: float) -> bytes:
    out = Path(workdir) / "screenshot.png"
    budget_ms = max(_CLI_MIN_BUDGET_MS, int(wait_s * 1000))
    cmd = [chromium, *flags, f"--screenshot={out}",
           f"--virtual-time-budget={budget_ms}", html_path.as_uri()]
    deadline = time.monotonic() + timeout_s
    # A healthy run takes ~1.5 s; allow one retry after a hang.
    per_try = max(10.0, timeout_s / 2)
    for _attempt in range(2):
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        rc, err = _run_killing_group(cmd, min(per_try, remaining))
        if rc is None:
            continue  # hung: killed, retry
        if rc != 0 or not out.is_file():
            tail = "\n".join(
                line for line in err.splitlines() if "dbus" not in line)[-2000:]
            raise SnapshotError(
                f"chromium --screenshot failed (exit {rc}) on "
                f"{html_path}:\n{tail}")
        return out.read_bytes()
    raise SnapshotError(
        f"chromium --screenshot timed out ({timeout_s}s) on {html_path}")


# JS: the biggest canvas that has a WebGL context, with its renderer string.
# getContext() with the type the page already used returns the existing
# context; a canvas with a 2d context returns null for webgl.
_JS_WEBGL_INFO = r"""
let best = null;
for (const c of document.querySelectorAll('canvas')) {
  let gl = null;
  try { gl = c.getContext('webgl2') || c.getContext('webgl'); } catch (e) {}
  if (!gl) continue;
  if (!best || c.width * c.height > best.w * best.h) {
    let renderer = '';
    try {
      const ext = gl.getExtension('WEBGL_debug_renderer_info');
      renderer = gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL
                                     : gl.RENDERER);
    } catch (e) {}
    best = {w: c.width, h: c.height, renderer: String(renderer),
            lost: gl.isContextLost()};
  }
}
return {ready: document.readyState, webgl: best,
        canvases: document.querySelectorAll('canvas').length};
"""

_WEBGL_GRACE_S = 5.0

# JS (async): resolve after n animation frames.
_JS_FRAMES = r"""
const done = arguments[arguments.length - 1];
let n = arguments[0];
function step() { if (--n <= 0) done(true); else requestAnimationFrame(step); }
requestAnimationFrame(step);
"""


def _snapshot_selenium(chromium: str, chromedriver: str, flags: list,
                       html_path: Path, *, width: int, height: int,
                       wait_s: float, timeout_s: float,
                       require_webgl: bool) -> bytes:
    try:
        from selenium import webdriver
        from selenium.common.exceptions import WebDriverException
        from selenium.webdriver.chrome.service import Service
    except ImportError as e:  # pragma: no cover
        raise SnapshotError(
            "selenium is not installed; pip install selenium or use "
            "backend='cli'") from e

    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for f in flags:
        opts.add_argument(f)
    opts.page_load_strategy = "normal"
    service = Service(executable_path=chromedriver, log_output=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout_s
    try:
        driver = webdriver.Chrome(options=opts, service=service)
    except WebDriverException as e:
        raise SnapshotError(
            f"could not start headless chromium via chromedriver "
            f"({chromium}, {chromedriver}): {e.msg}") from e
    try:
        driver.set_page_load_timeout(max(1.0, timeout_s))
        driver.set_script_timeout(max(1.0, timeout_s))
        # Exact viewport size (--window-size includes no chrome in headless,
        # but set_window_size() would; this override is unambiguous).
        driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
            "width": int(width), "height": int(height),
            "deviceScaleFactor": 1, "mobile": False})
        driver.get(html_path.as_uri())

        # Wait for the load to complete, then (if asked) up to
        # _WEBGL_GRACE_S more for a WebGL canvas to appear.
        info = driver.execute_script(_JS_WEBGL_INFO)
        webgl_deadline = None
        while info["webgl"] is None:
            now = time.monotonic()
            if info["ready"] == "complete":
                if not require_webgl:
                    break
                if webgl_deadline is None:
                    webgl_deadline = now + _WEBGL_GRACE_S
            if now > deadline or (webgl_deadline and now > webgl_deadline):
                break
            time.sleep(0.05)
            info = driver.execute_script(_JS_WEBGL_INFO)
        if info["webgl"] is None or info["webgl"].get("lost"):
            if require_webgl:
                raise SnapshotError(
                    f"no WebGL canvas rendered in {html_path} (readyState="
                    f"{info['ready']}, canvases={info['canvases']}). Is "
                    "SwiftShader disabled (e.g. --disable-software-rasterizer)?"
                    " Pass require_webgl=False for non-WebGL pages.")
        # Let async work (Meshcat decodes its embedded commands from
        # fetch(data:...) promises, meshes/textures load) finish, then make sure
        # at least a few frames were drawn after it.
        time.sleep(max(0.0, min(wait_s, deadline - time.monotonic())))
        driver.execute_async_script(_JS_FRAMES, 3)
        return driver.get_screenshot_as_png()
    except WebDriverException as e:
        raise SnapshotError(f"chromium failed on {html_path}: {e.msg}") from e
    finally:
        driver.quit()


def load_rgb(png_path: PathLike) -> np.ndarray:
    """Read an image file as an HxWx3 uint8 RGB array."""
    from PIL import Image
    with Image.open(png_path) as im:
        return np.asarray(im.convert("RGB")).copy()


def _as_rgb(rgb) -> np.ndarray:
    if isinstance(rgb, (str, os.PathLike)):
        rgb = load_rgb(rgb)
    a = np.asarray(rgb)
    if a.ndim == 2:
        a = np.stack([a] * 3, axis=-1)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"expected HxWx3 or HxWx4 image, got {a.shape}")
    a = a[..., :3]
    if a.dtype != np.uint8:
        if np.issubdtype(a.dtype, np.floating) and a.size and a.max() <= 1.0:
            a = a * 255.0
        a = np.clip(a, 0, 255).astype(np.uint8)
    return a


def blank_stats(rgb, *, tol: int = 16) -> dict:
    """Statistics used by :func:`image_is_blank`.

    Returns dict with ``dominant`` (most common RGB colour), ``fraction_off``
    (fraction of pixels whose max channel difference from the dominant colour
    exceeds ``tol``) and ``std`` (per-channel std averaged over channels).
    """
    a = _as_rgb(rgb)
    flat = a.reshape(-1, 3)
    if flat.shape[0] == 0:
        return {"dominant": (0, 0, 0), "fraction_off": 0.0, "std": 0.0}
    packed = (flat[:, 0].astype(np.uint32) << 16 |
              flat[:, 1].astype(np.uint32) << 8 | flat[:, 2].astype(np.uint32))
    vals, counts = np.unique(packed, return_counts=True)
    dom = int(vals[counts.argmax()])
    dominant = np.array([(dom >> 16) & 255, (dom >> 8) & 255, dom & 255],
                        dtype=np.int16)
    diff = np.abs(flat.astype(np.int16) - dominant).max(axis=1)
    return {
        "dominant": tuple(int(x) for x in dominant),
        "fraction_off": float((diff > tol).mean()),
        "std": float(flat.astype(np.float32).std(axis=0).mean()),
    }


def image_is_blank(rgb, *, tol: int = 16, min_fraction: float = 0.005,
                   min_std: float = 2.0) -> bool:
    """True if the image is (nearly) a single flat colour.

    ``rgb`` is an HxWx3/HxWx4 array (uint8, or float in [0, 1]) or an image
    path.  Blank means fewer than ``min_fraction`` of the pixels differ from
    the dominant colour by more than ``tol`` (max over channels), or the
    colour std is below ``min_std``.  A white page, a black failed-WebGL
    canvas or a uniform clear colour are blank; a Meshcat scene (gradient
    background + grid + objects) is not.
    """
    s = blank_stats(rgb, tol=tol)
    return s["fraction_off"] < min_fraction or s["std"] < min_std
