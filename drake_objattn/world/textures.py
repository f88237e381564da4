"""Procedural textures: smooth value noise and stripe / checker / dot /
speckle / noise patterns, as (H, W, 3) uint8 RGB images (row 0 = top, i.e.
OBJ ``v = 1``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["TEXTURE_KINDS", "make_pattern_texture", "value_noise", "to_uint8"]


def value_noise(
    rng: np.random.Generator,
    shape: tuple[int, int],
    cells: tuple[int, int],
    *,
    octaves: int = 3,
    persistence: float = 0.5,
) -> np.ndarray:
    """Smooth value noise in [0, 1], periodic along the columns (u wraps)."""
    h, w = shape
    out = np.zeros((h, w))
    amp, total = 1.0, 0.0
    cy, cx = cells
    for _ in range(octaves):
        grid = rng.random((cy + 1, cx))
        y = np.linspace(0, cy, h, endpoint=True)
        x = np.linspace(0, cx, w, endpoint=False)
        y0 = np.clip(np.floor(y).astype(int), 0, cy - 1)
        x0 = np.floor(x).astype(int) % cx
        fy = y - y0
        fx = x - np.floor(x)
        sy = fy * fy * (3 - 2 * fy)
        sx = fx * fx * (3 - 2 * fx)
        x1 = (x0 + 1) % cx
        g00 = grid[y0][:, x0]
        g01 = grid[y0][:, x1]
        g10 = grid[y0 + 1][:, x0]
        g11 = grid[y0 + 1][:, x1]
        top = g00 + (g01 - g00) * sx
        bot = g10 + (g11 - g10) * sx
        out += amp * (top + (bot - top) * sy[:, None])
        total += amp
        amp *= persistence
        cy, cx = cy * 2, cx * 2
    out /= total
    lo, hi = out.min(), out.max()
    return (out - lo) / max(hi - lo, 1e-12)


def to_uint8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)


def _rows_for_band(h: int, band: tuple[float, float]) -> tuple[int, int]:
    """Image rows [r0, r1) covering OBJ v in [band[0], band[1]] (v=0 is the bottom row)."""
    v0, v1 = band
    return int(np.floor((1 - v1) * h)), int(np.ceil((1 - v0) * h))


TEXTURE_KINDS = ("stripes", "checker", "dots", "speckle", "noise")


def make_pattern_texture(
    kind: str,
    colors: Sequence[Sequence[float]],
    rng: np.random.Generator,
    *,
    size: tuple[int, int] = (256, 512),
    aspect: float = 0.5,
    band: tuple[float, float] = (0.0, 1.0),
    scale: float = 1.0,
) -> np.ndarray:
    """A procedural (H, W, 3) uint8 RGB pattern.

    Args:
        kind: one of ``"stripes"`` (horizontal bands), ``"checker"``,
            ``"dots"``, ``"speckle"``, ``"noise"``.
        colors: at least two RGB colours in [0, 1] (background, foreground).
        rng: source of randomness (dot jitter, speckles, noise, stripe count).
        size: (H, W) in pixels.
        aspect: physical height / width of the patterned band, used to keep
            checks square and dots round on the final surface.
        band: OBJ v range that gets the pattern; the rest is ``colors[0]``.
        scale: pattern frequency multiplier.
    """
    if kind not in TEXTURE_KINDS:
        raise ValueError(f"texture kind={kind!r} must be one of {TEXTURE_KINDS!r}")
    cols = np.asarray(colors, dtype=np.float64)
    if cols.ndim != 2 or cols.shape[0] < 2 or cols.shape[1] != 3:
        raise ValueError(f"colors={colors!r} must be >= 2 RGB triples")
    if np.any(cols < 0) or np.any(cols > 1):
        raise ValueError(f"colors={colors!r} must be in [0, 1]")
    h, w = size
    img = np.tile(cols[0], (h, w, 1))
    r0, r1 = _rows_for_band(h, band)
    bh = max(r1 - r0, 1)
    # Pattern coordinates in "physical" units: x in [0, 1) around, y in [0, aspect].
    y, x = np.meshgrid(np.linspace(0, aspect, bh), np.linspace(0, 1, w, endpoint=False), indexing="ij")
    if kind == "stripes":
        n = int(rng.integers(3, 7) * scale)
        t = (y / aspect * n) % 1.0
        mask = t < rng.uniform(0.35, 0.6)
        img[r0:r1][mask] = cols[1]
    elif kind == "checker":
        n = int(round(12 * scale))  # checks around
        mask = ((np.floor(x * n) + np.floor(y * n)) % 2).astype(bool)
        img[r0:r1][mask] = cols[1]
    elif kind == "dots":
        n = int(round(10 * scale))
        ny = max(int(round(aspect * n)), 1)
        cx = (np.floor(x * n) + 0.5) / n
        cy = (np.floor(y / aspect * ny) + 0.5) / ny * aspect
        jit = rng.uniform(-0.15, 0.15, size=(ny + 1, n + 1, 2)) / n
        iy = np.clip(np.floor(y / aspect * ny).astype(int), 0, ny)
        ix = np.floor(x * n).astype(int)
        dx = x - cx - jit[iy, ix, 0]
        dx = (dx + 0.5) % 1.0 - 0.5
        dy = y - cy - jit[iy, ix, 1]
        rad = 0.28 / n
        mask = dx * dx + dy * dy < rad * rad
        img[r0:r1][mask] = cols[1]
    elif kind == "speckle":
        density = 0.02 * scale
        mask = rng.random((bh, w)) < density
        # Grow speckles to 2x2 blobs.
        mask = mask | np.roll(mask, 1, 0) | np.roll(mask, 1, 1)
        shade = 0.9 + 0.1 * value_noise(rng, (bh, w), (4, 8))[..., None]
        img[r0:r1] = img[r0:r1] * shade
        img[r0:r1][mask] = cols[1]
    else:  # noise
        t = value_noise(rng, (bh, w), (max(int(4 * aspect * scale), 2), int(8 * scale)), octaves=4)
        img[r0:r1] = cols[0] * (1 - t[..., None]) + cols[1] * t[..., None]
    return to_uint8(img)



def make_label_texture(rng: np.random.Generator, *, base: Sequence[float],
                       size: tuple[int, int] = (256, 256)) -> np.ndarray:
    """A printed-carton look, (H, W, 3) uint8: a `base` colour with 3-7
    rectangles of other colours, some filled with a pattern, and a few rows
    of short dark or light dashes standing in for text."""
    h, w = size
    img = np.tile(np.asarray(base, np.float64), (h, w, 1))
    for _ in range(int(rng.integers(3, 8))):
        y0, x0 = int(rng.integers(0, h - 16)), int(rng.integers(0, w - 16))
        y1 = min(h, y0 + int(rng.integers(16, h // 2)))
        x1 = min(w, x0 + int(rng.integers(16, w // 2)))
        colours = rng.uniform(0.05, 0.95, size=(2, 3))
        if rng.uniform() < 0.5:
            kind = TEXTURE_KINDS[int(rng.integers(len(TEXTURE_KINDS)))]
            patch = make_pattern_texture(kind, colours, rng, size=(y1 - y0, x1 - x0),
                                         aspect=(y1 - y0) / (x1 - x0)) / 255.0
        else:
            patch = colours[0]
        img[y0:y1, x0:x1] = patch
    for _ in range(int(rng.integers(2, 6))):
        y = int(rng.integers(0, h - 4))
        shade = 0.05 if rng.uniform() < 0.7 else 0.95
        x = int(rng.integers(0, w // 4))
        while x < w - 8:
            dash = int(rng.integers(3, 14))
            img[y:y + int(rng.integers(2, 5)), x:x + dash] = shade
            x += dash + int(rng.integers(2, 6))
    return to_uint8(img)
