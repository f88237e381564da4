"""The time-varying linear-Gaussian controller of guided policy search:
``u_t ~ N(K_t x_t + k_t, cov_t)``, its covariance floor, and the array checks
the LQR passes share (gps/lqr.py, gps/kl_step.py).

The policy stores ``cov``, its inverse ``inv_cov`` and its LOWER Cholesky
factor ``chol_cov`` (``cov = chol_cov @ chol_cov.T``), so a sample is
``K x + k + chol_cov @ z`` with ``z ~ N(0, I)`` (the GPS reference code
stores the upper factor and samples with ``chol.T @ z``; the distribution is
the same). Pure numpy/scipy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = [
    "DEFAULT_MIN_COV",
    "LinearGaussianPolicy",
    "NotPositiveDefiniteError",
    "check_finite",
    "floor_covariance",
    "per_step_array",
    "symmetrize",
]

#: Default floor on the eigenvalues of every policy covariance.
DEFAULT_MIN_COV = 1e-6


class NotPositiveDefiniteError(np.linalg.LinAlgError):
    """``Q_uu`` (or a covariance) is not positive definite at step ``step``.

    Attributes:
        step: the time step at which the Cholesky factorisation failed.
        min_eigenvalue: smallest eigenvalue of the offending matrix.
    """

    def __init__(self, step: int, min_eigenvalue: float, message: str | None = None):
        self.step = int(step)
        self.min_eigenvalue = float(min_eigenvalue)
        if message is None:
            message = (f"Q_uu is not positive definite at step {self.step} "
                       f"(min eigenvalue {self.min_eigenvalue:.6g})")
        super().__init__(message)


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def symmetrize(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def check_finite(name: str, arr: np.ndarray, *, per_step: bool = True) -> None:
    """Raise FloatingPointError naming the first step with a NaN/inf in ``arr``."""
    arr = np.asarray(arr)
    if np.all(np.isfinite(arr)):
        return
    if per_step and arr.ndim >= 1:
        bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1)
        t = int(np.flatnonzero(bad)[0])
        raise FloatingPointError(f"non-finite value (NaN/inf) in {name} at step {t}")
    raise FloatingPointError(f"non-finite value (NaN/inf) in {name}")


def per_step_array(arr: np.ndarray, T: int, name: str, tail_shape: tuple[int, ...]) -> np.ndarray:
    """Validate a per-step array of length T or T-1 (the last step's dynamics are unused)."""
    arr = np.asarray(arr, dtype=float)
    if arr.shape[1:] != tail_shape or arr.shape[0] not in (T, T - 1):
        raise ValueError(f"{name} must have shape ({T} or {T - 1}, "
                         f"{', '.join(map(str, tail_shape))}), got {arr.shape}")
    return arr


def floor_covariance(cov: np.ndarray, min_cov: float, step: int,
                      precision: np.ndarray | None = None):
    """Return (cov, chol_lower, inv) with eigenvalues of cov clipped to >= min_cov.

    ``precision`` (an already-known inverse, e.g. Q_uu) is reused when no
    clipping is necessary.
    """
    cov = symmetrize(cov)
    w, v = np.linalg.eigh(cov)
    if not np.all(np.isfinite(w)):
        raise FloatingPointError(f"non-finite policy covariance at step {step}")
    if w.min() >= min_cov and w.min() > 0:
        try:
            chol = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:  # pragma: no cover - numerically borderline
            chol = None
        if chol is not None:
            if precision is None:
                inv = scipy.linalg.cho_solve((chol, True), np.eye(cov.shape[0]))
            else:
                inv = precision
            return cov, chol, symmetrize(inv)
    w = np.maximum(w, max(min_cov, np.finfo(float).tiny))
    cov = symmetrize((v * w) @ v.T)
    inv = symmetrize((v / w) @ v.T)
    # Cholesky of the reconstructed cov; fall back to the eigen factor made
    # triangular by QR if rounding makes cholesky fail.
    try:
        chol = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:  # pragma: no cover
        _, r = np.linalg.qr((v * np.sqrt(w)).T)
        chol = r.T * np.sign(np.diag(r))
    return cov, chol, inv


# ---------------------------------------------------------------------------
# policy
# ---------------------------------------------------------------------------

@dataclass
class LinearGaussianPolicy:
    """Time-varying linear-Gaussian controller ``u_t ~ N(K_t x_t + k_t, cov_t)``.

    Shapes: ``K (T, m, n)``, ``k (T, m)``, ``cov/chol_cov/inv_cov (T, m, m)``;
    ``chol_cov`` is lower triangular with ``cov = chol_cov @ chol_cov^T`` and
    ``inv_cov = cov^{-1}``.  Use :meth:`from_covariance` to fill the factors.
    """

    K: np.ndarray
    k: np.ndarray
    cov: np.ndarray
    chol_cov: np.ndarray
    inv_cov: np.ndarray

    def __post_init__(self):
        self.K = np.asarray(self.K, dtype=float)
        self.k = np.asarray(self.k, dtype=float)
        self.cov = np.asarray(self.cov, dtype=float)
        self.chol_cov = np.asarray(self.chol_cov, dtype=float)
        self.inv_cov = np.asarray(self.inv_cov, dtype=float)
        if self.K.ndim != 3:
            raise ValueError(f"K must have shape (T, m, n), got {self.K.shape}")
        T, m, _ = self.K.shape
        for name in ("cov", "chol_cov", "inv_cov"):
            if getattr(self, name).shape != (T, m, m):
                raise ValueError(f"{name} must have shape {(T, m, m)}, got {getattr(self, name).shape}")
        if self.k.shape != (T, m):
            raise ValueError(f"k must have shape {(T, m)}, got {self.k.shape}")

    @classmethod
    def from_covariance(cls, K, k, cov, *, min_cov: float = 0.0) -> LinearGaussianPolicy:
        """Build a policy from K, k, cov, computing the Cholesky factor and inverse.

        Eigenvalues of each ``cov_t`` are clipped to ``>= min_cov`` (and must be
        strictly positive after clipping, else :class:`NotPositiveDefiniteError`).
        """
        K = np.asarray(K, dtype=float)
        k = np.asarray(k, dtype=float)
        cov = np.asarray(cov, dtype=float)
        if cov.ndim == 2:
            cov = np.broadcast_to(cov, (K.shape[0],) + cov.shape)
        check_finite("K", K)
        check_finite("k", k)
        check_finite("cov", cov)
        covs, chols, invs = [], [], []
        for t in range(cov.shape[0]):
            if min_cov <= 0:
                w = np.linalg.eigvalsh(symmetrize(cov[t]))
                if w.min() <= 0:
                    raise NotPositiveDefiniteError(
                        t, w.min(), f"policy covariance is not positive definite at step {t} "
                                    f"(min eigenvalue {w.min():.6g})")
            c, L, inv = floor_covariance(cov[t], min_cov, t)
            covs.append(c)
            chols.append(L)
            invs.append(inv)
        return cls(K=K, k=k, cov=np.array(covs), chol_cov=np.array(chols), inv_cov=np.array(invs))

    @property
    def T(self) -> int:
        return self.K.shape[0]

    @property
    def dU(self) -> int:
        return self.K.shape[1]

    @property
    def dX(self) -> int:
        return self.K.shape[2]

    def act(self, t: int, x: np.ndarray, noise_std_normal: np.ndarray | None = None) -> np.ndarray:
        """Action at step t: ``K_t x + k_t (+ chol_cov_t @ noise_std_normal)``.

        ``noise_std_normal`` is a standard-normal vector of size m (drawn by the
        caller, e.g. smoothed noise); ``None`` gives the mean action.
        """
        u = self.K[t] @ np.asarray(x, dtype=float) + self.k[t]
        if noise_std_normal is not None:
            u = u + self.chol_cov[t] @ np.asarray(noise_std_normal, dtype=float)
        return u

    def copy(self) -> LinearGaussianPolicy:
        return LinearGaussianPolicy(self.K.copy(), self.k.copy(), self.cov.copy(),
                                    self.chol_cov.copy(), self.inv_cov.copy())
