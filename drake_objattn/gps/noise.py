"""Time-smoothed Gaussian action noise of GPS's local controllers (numpy only)."""

from __future__ import annotations

import numpy as np


def smoothed_noise(rng: np.random.Generator, T: int, m: int, *, std=1.0,
                   smoothing_sigma: float = 0.0) -> np.ndarray:
    """(T, m) Gaussian noise, smoothed along time, each column at variance std**2.

    Like the GPS reference code's ``generate_noise``: standard normal draws
    from `rng`, each column Gaussian-filtered along time with standard
    deviation ``smoothing_sigma`` steps (scipy ``gaussian_filter`` defaults:
    'reflect' boundaries, kernel truncated at 4 sigma), renormalised to unit
    sample variance, then scaled by ``std`` (a scalar or (m,)). With
    ``smoothing_sigma == 0`` the draws are only scaled (no renormalisation,
    as in GPS); with T == 1 there is nothing to renormalise.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng={rng!r} must be a numpy.random.Generator")
    if int(T) != T or T < 1 or int(m) != m or m < 1:
        raise ValueError(f"T={T!r} and m={m!r} must be positive integers")
    std = np.asarray(std, dtype=float)
    if std.shape not in ((), (m,)) or not np.all(np.isfinite(std)) or np.any(std < 0):
        raise ValueError(f"std={std!r} must be a finite scalar or ({m},) array, >= 0")
    if not smoothing_sigma >= 0 or not np.isfinite(smoothing_sigma):
        raise ValueError(f"smoothing_sigma={smoothing_sigma!r} must be finite and >= 0")
    noise = rng.standard_normal((int(T), int(m)))
    if smoothing_sigma > 0:
        noise = _gaussian_filter_time(noise, float(smoothing_sigma))
        if T > 1:
            noise = noise / np.sqrt(np.var(noise, axis=0))
    return noise * std


def _gaussian_filter_time(values: np.ndarray, sigma: float) -> np.ndarray:
    """scipy.ndimage.gaussian_filter1d(values, sigma, axis=0) (mode 'reflect', truncate 4)."""
    radius = int(4.0 * sigma + 0.5)
    offsets = np.arange(-radius, radius + 1)
    weights = np.exp(-0.5 * (offsets / sigma) ** 2)
    weights /= weights.sum()
    # numpy's 'symmetric' padding is scipy's 'reflect' (d c b a | a b c d | d c b a).
    padded = np.pad(values, ((radius, radius), (0, 0)), mode="symmetric")
    T = values.shape[0]
    out = np.zeros_like(values)
    for j, w in enumerate(weights):
        out += w * padded[j:j + T]
    return out
