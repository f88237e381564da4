"""Local dynamics of states no simulator linearises: time-varying linear
regression pooled across conditions, with a prior (numpy only).

GPS fits the local dynamics x_{t+1} ~ F_t (x_t, u_t) + f_t of each condition
from its samples, with a prior pooled over all conditions and iterations
(the reference code's GMM / normal-inverse-Wishart prior, Levine et al.
2016), because a condition has fewer samples than the state has entries.
Here only some rows of F are fitted (the sweep's orange: what contact with
the brush does to it); the rest come from the problem's own linearisation.
The slope of those rows is shared by all conditions at a step: a ridge
regression of the samples' deviations from their condition's mean at the
steps t - window .. t + window of every condition, shrunk toward the prior
slope F0 with `strength` pseudo-observations per regressor (each regressor
scaled by its own spread, so the shrinkage does not depend on units). Each
condition keeps its own intercept: the fit passes through its samples'
mean transition.
"""

from __future__ import annotations

import numpy as np


def fit_rows(samples, prior, rows, *, window: int = 2, strength: float = 10.0):
    """[(F, f)] of every condition with `rows` of F and f fitted.

    `samples[i]` = (X (N, T, n), U (N, T, m)); `prior[i]` = (F (T-1, n, n+m),
    f (T-1, n)), the problem's model with the prior slope in `rows`
    (the prior slope of condition 0 is the one shrunk toward at each step)."""
    if window < 0 or int(window) != window:
        raise ValueError(f"window={window!r} must be an integer >= 0")
    if not (np.isfinite(strength) and strength > 0):
        raise ValueError(f"strength={strength!r} must be finite and > 0")
    rows = np.asarray(rows)
    T1 = prior[0][0].shape[0]
    dev_z, dev_y, means = [], [], []
    for X, U in samples:
        XU = np.concatenate([X, U], axis=2)[:, :-1]  # (N, T-1, n+m)
        Y = X[:, 1:, rows]  # (N, T-1, r)
        mz, my = XU.mean(axis=0), Y.mean(axis=0)
        dev_z.append(XU - mz)
        dev_y.append(Y - my)
        means.append((mz, my))
    Z = np.concatenate(dev_z, axis=0)  # (sum N, T-1, n+m)
    Yd = np.concatenate(dev_y, axis=0)
    out = [(F.copy(), f.copy()) for F, f in prior]
    for t in range(T1):
        lo, hi = max(0, t - window), min(T1, t + window + 1)
        z = Z[:, lo:hi].reshape(-1, Z.shape[2])
        y = Yd[:, lo:hi].reshape(-1, Yd.shape[2])
        s2 = np.maximum(z.var(axis=0), 1e-12)
        A0 = prior[0][0][t][rows]
        lam = strength * s2
        A = np.linalg.solve(z.T @ z + np.diag(lam), (y.T @ z + A0 * lam).T).T
        for i, (mz, my) in enumerate(means):
            F, f = out[i]
            F[t][rows] = A
            f[t][rows] = my[t] - A @ mz[t]
    return out
