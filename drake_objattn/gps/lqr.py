"""Time-varying linear-Gaussian LQR, as used by guided policy search (MDGPS).

Pure numpy/scipy; no pydrake, no torch.  Conventions follow the GPS reference
code (github.com/cbfinn/gps, ``traj_opt_lqr_python.py`` and
``algorithm_mdgps.py``):

* Horizon ``T`` steps, ``t = 0 .. T-1``; state ``x`` in R^n, action ``u`` in
  R^m, and ``xu = [x; u]`` in R^(n+m).
* Dynamics ``x_{t+1} = F_t xu_t + f_t + w_t``, ``w_t ~ N(0, dyn_cov_t)``;
  ``F`` has shape ``(T, n, n+m)`` (the last step's dynamics are not needed,
  so ``(T-1, n, n+m)`` is accepted too), ``f`` has shape ``(T, n)`` or
  ``(T-1, n)``.  Initial state ``x_0 ~ N(mu0, Sigma0)``.
* Cost ``l_t(xu) = 1/2 xu^T C_t xu + c_t^T xu (+ const)`` for every
  ``t = 0 .. T-1``; there is no separate terminal cost (as in GPS) unless a
  terminal value ``terminal_Vxx/terminal_vx`` for ``x_T`` is passed to
  :func:`lqr_backward`.
* Controller ``u_t = K_t x_t + k_t + eps``, ``eps ~ N(0, cov_t)``.  The policy
  stores ``cov``, its inverse ``inv_cov`` and its LOWER Cholesky factor
  ``chol_cov`` (``cov = chol_cov @ chol_cov.T``), so a sample is
  ``K x + k + chol_cov @ z`` with ``z ~ N(0, I)``.  (The reference code stores
  the upper factor and samples with ``chol.T @ z``; the distribution is the
  same.)

The backward pass is the "maximum-entropy" LQR of GPS: the new controller is
``p(u|x) ∝ exp(-Q_t(x, u))``, i.e. mean ``argmin_u Q_t`` and covariance
``Q_uu^{-1}``.

KL-constrained step (MDGPS C-step)
----------------------------------
Given a previous / global-policy linearisation ``p_bar(u|x) =
N(K_bar x + k_bar, cov_bar)`` and dual variable ``eta``, the backward pass is
run on the augmented cost (reference code, ``AlgorithmMDGPS.compute_costs``)::

    C_aug = (C + eta * PKLm) / (eta + omega)
    c_aug = (c + eta * pklv) / (eta + omega)

where ``1/2 xu^T PKLm xu + pklv^T xu`` is ``-log p_bar(u|x)`` up to a
constant, with ``P = cov_bar^{-1}``::

    PKLm = [[K_bar^T P K_bar, -K_bar^T P],      pklv = [ K_bar^T P k_bar,
            [-P K_bar,          P        ]]              -P k_bar        ]

``omega`` is the reference code's maximum-entropy weight ``max_ent_traj``
(default 0).  With ``omega = 0`` the augmented cost is exactly
``cost / eta - log p_bar(u|x)``, which is the Lagrangian
``E[cost] + eta (KL(p || p_bar) - epsilon)`` divided by ``eta``; with
``omega = 1`` it is the GPS-paper form ``(C + eta C_kl) / (1 + eta)``, for
which the unconstrained max-ent LQR solution is a fixed point for every eta.
``eta`` is found by bisection in log space (as the reference ``update``):
while ``KL(p || p_bar)`` (summed over steps, see :func:`kl_divergence`) is
too large, eta is increased; too small, decreased; stop when
``|kl - epsilon| <= tolerance * epsilon``.  ``epsilon`` is the TOTAL KL
budget over the horizon (the reference code's ``kl_step * T``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

__all__ = [
    "DEFAULT_MIN_COV",
    "LinearGaussianPolicy",
    "NotPositiveDefiniteError",
    "ValueTerms",
    "adapt_step_multiplier",
    "augmented_cost",
    "expected_cost",
    "forward_pass",
    "kl_constrained_lqr",
    "kl_cost_terms",
    "kl_divergence",
    "kl_divergence_per_step",
    "lqr_backward",
]

LOGGER = logging.getLogger(__name__)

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

def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def _check_finite(name: str, arr: np.ndarray, *, per_step: bool = True) -> None:
    """Raise FloatingPointError naming the first step with a NaN/inf in ``arr``."""
    arr = np.asarray(arr)
    if np.all(np.isfinite(arr)):
        return
    if per_step and arr.ndim >= 1:
        bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1)
        t = int(np.flatnonzero(bad)[0])
        raise FloatingPointError(f"non-finite value (NaN/inf) in {name} at step {t}")
    raise FloatingPointError(f"non-finite value (NaN/inf) in {name}")


def _steps(arr: np.ndarray, T: int, name: str, tail_shape: tuple[int, ...]) -> np.ndarray:
    """Validate a per-step array of length T or T-1 (the last step's dynamics are unused)."""
    arr = np.asarray(arr, dtype=float)
    if arr.shape[1:] != tail_shape or arr.shape[0] not in (T, T - 1):
        raise ValueError(f"{name} must have shape ({T} or {T - 1}, "
                         f"{', '.join(map(str, tail_shape))}), got {arr.shape}")
    return arr


def _floor_covariance(cov: np.ndarray, min_cov: float, step: int,
                      precision: np.ndarray | None = None):
    """Return (cov, chol_lower, inv) with eigenvalues of cov clipped to >= min_cov.

    ``precision`` (an already-known inverse, e.g. Q_uu) is reused when no
    clipping is necessary.
    """
    cov = _sym(cov)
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
            return cov, chol, _sym(inv)
    w = np.maximum(w, max(min_cov, np.finfo(float).tiny))
    cov = _sym((v * w) @ v.T)
    inv = _sym((v / w) @ v.T)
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
        _check_finite("K", K)
        _check_finite("k", k)
        _check_finite("cov", cov)
        covs, chols, invs = [], [], []
        for t in range(cov.shape[0]):
            if min_cov <= 0:
                w = np.linalg.eigvalsh(_sym(cov[t]))
                if w.min() <= 0:
                    raise NotPositiveDefiniteError(
                        t, w.min(), f"policy covariance is not positive definite at step {t} "
                                    f"(min eigenvalue {w.min():.6g})")
            c, L, inv = _floor_covariance(cov[t], min_cov, t)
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


@dataclass
class ValueTerms:
    """Quadratic value / Q-function terms of a backward pass (constants dropped).

    ``V_t(x) = 1/2 x^T Vxx_t x + vx_t^T x``; ``Q_t(x,u)`` has blocks ``Qxx, Quu,
    Qux`` and linear terms ``qx, qu`` (``Quu`` without the ``reg`` added for
    the gains).
    """

    Vxx: np.ndarray  # (T, n, n)
    vx: np.ndarray  # (T, n)
    Qxx: np.ndarray  # (T, n, n)
    Quu: np.ndarray  # (T, m, m)
    Qux: np.ndarray  # (T, m, n)
    qx: np.ndarray  # (T, n)
    qu: np.ndarray  # (T, m)
    reg: float = 0.0


# ---------------------------------------------------------------------------
# backward / forward passes
# ---------------------------------------------------------------------------

def lqr_backward(F, f, C, c, *, reg: float = 0.0, min_cov: float = DEFAULT_MIN_COV,
                 terminal_Vxx=None, terminal_vx=None) -> tuple[LinearGaussianPolicy, ValueTerms]:
    """Backward Riccati recursion for the time-varying LQR (GPS max-ent form).

    For ``t = T-1 .. 0``::

        Q_t   = C_t + F_t^T V_{t+1} F_t             (V_T = terminal_Vxx or 0)
        q_t   = c_t + F_t^T (v_{t+1} + V_{t+1} f_t)
        K_t   = -(Q_uu + reg I)^{-1} Q_ux,   k_t = -(Q_uu + reg I)^{-1} q_u
        cov_t = (Q_uu + reg I)^{-1}  (eigenvalues floored at ``min_cov``)
        V_t   = Q_xx + K^T Q_uu K + K^T Q_ux + Q_ux^T K,   then V_t <- (V_t + V_t^T)/2
        v_t   = q_x + K^T Q_uu k + K^T q_u + Q_ux^T k

    (with ``reg = 0`` the V update equals ``Q_xx + Q_xu K``.)  Symmetrising
    V every step keeps round-off asymmetry from growing over long horizons.

    Raises:
        NotPositiveDefiniteError: ``Q_uu + reg I`` fails a Cholesky
            factorisation at step t.
        FloatingPointError: a NaN/inf in the inputs or the recursion (names the step).
    """
    C = np.asarray(C, dtype=float)
    c = np.asarray(c, dtype=float)
    if C.ndim != 3 or C.shape[1] != C.shape[2]:
        raise ValueError(f"C must have shape (T, n+m, n+m), got {C.shape}")
    T, nm, _ = C.shape
    F = np.asarray(F, dtype=float)
    if F.ndim != 3 or F.shape[2] != nm:
        raise ValueError(f"F must have shape (T, n, {nm}), got {F.shape}")
    n = F.shape[1]
    m = nm - n
    if m <= 0:
        raise ValueError("C must be larger than the state dimension of F")
    F = _steps(F, T, "F", (n, nm))
    f = _steps(f, T, "f", (n,))
    if c.shape != (T, nm):
        raise ValueError(f"c must have shape {(T, nm)}, got {c.shape}")
    has_terminal = terminal_Vxx is not None or terminal_vx is not None
    if has_terminal:
        if F.shape[0] != T or f.shape[0] != T:
            raise ValueError("a terminal value needs dynamics for all T steps")
        Vn = np.zeros((n, n)) if terminal_Vxx is None else _sym(np.asarray(terminal_Vxx, float))
        vn = np.zeros(n) if terminal_vx is None else np.asarray(terminal_vx, float)
        _check_finite("terminal value", np.concatenate([Vn.ravel(), vn]), per_step=False)
    for name, arr in (("F", F), ("f", f), ("C", C), ("c", c)):
        _check_finite(name, arr)

    ix, iu = slice(0, n), slice(n, nm)
    K = np.zeros((T, m, n))
    k = np.zeros((T, m))
    cov = np.zeros((T, m, m))
    chol = np.zeros((T, m, m))
    inv = np.zeros((T, m, m))
    Vxx = np.zeros((T, n, n))
    vx = np.zeros((T, n))
    Qxx_all = np.zeros((T, n, n))
    Quu_all = np.zeros((T, m, m))
    Qux_all = np.zeros((T, m, n))
    qx_all = np.zeros((T, n))
    qu_all = np.zeros((T, m))
    eye_m = np.eye(m)

    with np.errstate(over="ignore", invalid="ignore"):
        for t in range(T - 1, -1, -1):
            Qtt = C[t].copy()
            qt = c[t].copy()
            if t < T - 1:
                Vnext, vnext = Vxx[t + 1], vx[t + 1]
            elif has_terminal:
                Vnext, vnext = Vn, vn
            else:
                Vnext = None
            if Vnext is not None:
                Qtt += F[t].T @ Vnext @ F[t]
                qt += F[t].T @ (vnext + Vnext @ f[t])
            Qtt = _sym(Qtt)
            if not (np.all(np.isfinite(Qtt)) and np.all(np.isfinite(qt))):
                raise FloatingPointError(f"non-finite Q-function terms at step {t}")
            Qxx, Quu, Qux = Qtt[ix, ix], Qtt[iu, iu], Qtt[iu, ix]
            qx, qu = qt[ix], qt[iu]
            Quu_reg = Quu + reg * eye_m if reg else Quu
            try:
                L = scipy.linalg.cholesky(Quu_reg, lower=True)
            except np.linalg.LinAlgError:
                raise NotPositiveDefiniteError(t, np.linalg.eigvalsh(Quu_reg).min()) from None
            K[t] = -scipy.linalg.cho_solve((L, True), Qux)
            k[t] = -scipy.linalg.cho_solve((L, True), qu)
            cov_t = scipy.linalg.cho_solve((L, True), eye_m)
            cov[t], chol[t], inv[t] = _floor_covariance(cov_t, min_cov, t, precision=Quu_reg)
            Kt, kt = K[t], k[t]
            V = Qxx + Kt.T @ Quu @ Kt + Kt.T @ Qux + Qux.T @ Kt
            v = qx + Kt.T @ Quu @ kt + Kt.T @ qu + Qux.T @ kt
            Vxx[t] = _sym(V)
            vx[t] = v
            if not (np.all(np.isfinite(Vxx[t])) and np.all(np.isfinite(v))
                    and np.all(np.isfinite(Kt)) and np.all(np.isfinite(kt))):
                raise FloatingPointError(f"non-finite gains or value function at step {t}")
            Qxx_all[t], Quu_all[t], Qux_all[t], qx_all[t], qu_all[t] = Qxx, Quu, Qux, qx, qu

    policy = LinearGaussianPolicy(K=K, k=k, cov=cov, chol_cov=chol, inv_cov=inv)
    values = ValueTerms(Vxx=Vxx, vx=vx, Qxx=Qxx_all, Quu=Quu_all, Qux=Qux_all,
                        qx=qx_all, qu=qu_all, reg=float(reg))
    return policy, values


def forward_pass(F, f, dyn_cov, policy: LinearGaussianPolicy, mu0, Sigma0):
    """State-action marginals ``N(mu_t, sigma_t)`` of ``xu_t`` for t = 0..T-1.

    ``mu_t[:n] = E x_t``, ``mu_t[n:] = K_t E x_t + k_t``; the covariance is
    ``[[S, S K^T], [K S, K S K^T + cov_t]]`` with ``S = Cov x_t``, and
    ``Cov x_{t+1} = F_t sigma_t F_t^T + dyn_cov_t``.  ``dyn_cov`` may be
    ``(T or T-1, n, n)``, a single ``(n, n)`` matrix, or ``None`` (no noise).

    Returns ``mu (T, n+m)`` and ``sigma (T, n+m, n+m)``.
    """
    T, m, n = policy.K.shape
    nm = n + m
    F = _steps(F, T, "F", (n, nm))
    f = _steps(f, T, "f", (n,))
    if dyn_cov is None:
        dyn_cov = np.zeros((T, n, n))
    dyn_cov = np.asarray(dyn_cov, dtype=float)
    if dyn_cov.ndim == 2:
        dyn_cov = np.broadcast_to(dyn_cov, (T, n, n))
    dyn_cov = _steps(dyn_cov, T, "dyn_cov", (n, n))
    mu0 = np.asarray(mu0, dtype=float).reshape(n)
    Sigma0 = np.asarray(Sigma0, dtype=float).reshape(n, n)
    for name, arr in (("F", F), ("f", f), ("dyn_cov", dyn_cov), ("policy.K", policy.K),
                      ("policy.k", policy.k), ("policy.cov", policy.cov)):
        _check_finite(name, arr)
    _check_finite("mu0/Sigma0", np.concatenate([mu0, Sigma0.ravel()]), per_step=False)

    mu = np.zeros((T, nm))
    sigma = np.zeros((T, nm, nm))
    mx, Sx = mu0, _sym(Sigma0)
    with np.errstate(over="ignore", invalid="ignore"):
        for t in range(T):
            Kt = policy.K[t]
            SKt = Sx @ Kt.T
            sigma[t, :n, :n] = Sx
            sigma[t, :n, n:] = SKt
            sigma[t, n:, :n] = SKt.T
            sigma[t, n:, n:] = Kt @ SKt + policy.cov[t]
            sigma[t] = _sym(sigma[t])
            mu[t, :n] = mx
            mu[t, n:] = Kt @ mx + policy.k[t]
            if not (np.all(np.isfinite(mu[t])) and np.all(np.isfinite(sigma[t]))):
                raise FloatingPointError(f"non-finite state-action marginal at step {t}")
            if t < T - 1:
                mx = F[t] @ mu[t] + f[t]
                Sx = _sym(F[t] @ sigma[t] @ F[t].T + dyn_cov[t])
    return mu, sigma


def expected_cost(C, c, mu, sigma) -> np.ndarray:
    """Per-step expected quadratic cost ``1/2 tr(C sigma) + 1/2 mu^T C mu + c^T mu`` (T,).

    (The reference code's ``estimate_cost`` without the constant term.)
    """
    C = np.asarray(C, float)
    c = np.asarray(c, float)
    return (0.5 * np.einsum("tij,tij->t", C, sigma)
            + 0.5 * np.einsum("ti,tij,tj->t", mu, C, mu)
            + np.einsum("ti,ti->t", c, mu))


# ---------------------------------------------------------------------------
# KL terms
# ---------------------------------------------------------------------------

def kl_cost_terms(p_bar: LinearGaussianPolicy) -> tuple[np.ndarray, np.ndarray]:
    """Quadratic expansion ``(PKLm, pklv)`` of ``-log p_bar(u|x)`` (constant dropped)."""
    Kb, kb, P = p_bar.K, p_bar.k, p_bar.inv_cov
    T, m, n = Kb.shape
    PK = P @ Kb  # (T, m, n)
    PKLm = np.zeros((T, n + m, n + m))
    PKLm[:, :n, :n] = np.swapaxes(Kb, 1, 2) @ PK
    PKLm[:, :n, n:] = -np.swapaxes(PK, 1, 2)
    PKLm[:, n:, :n] = -PK
    PKLm[:, n:, n:] = P
    Pk = np.einsum("tij,tj->ti", P, kb)
    pklv = np.concatenate([np.einsum("tji,tj->ti", Kb, Pk), -Pk], axis=1)
    return _sym(PKLm), pklv


def augmented_cost(C, c, p_bar: LinearGaussianPolicy, eta: float, *, omega: float = 0.0):
    """MDGPS augmented cost ``((C + eta PKLm)/(eta+omega), (c + eta pklv)/(eta+omega))``."""
    if not eta > 0 or not np.isfinite(eta):
        raise ValueError(f"eta must be positive and finite, got {eta}")
    PKLm, pklv = kl_cost_terms(p_bar)
    denom = eta + omega
    return ((np.asarray(C, float) + eta * PKLm) / denom,
            (np.asarray(c, float) + eta * pklv) / denom)


def kl_divergence_per_step(policy: LinearGaussianPolicy, p_bar: LinearGaussianPolicy,
                           mu, sigma) -> np.ndarray:
    """``E_{x_t ~ N(mu_t[:n], sigma_t[:n,:n])} KL(policy(.|x_t) || p_bar(.|x_t))`` per step.

    For ``p = N(Kx+k, S)``, ``q = N(Kb x+kb, Sb)``, ``P = Sb^{-1}``,
    ``dK = K - Kb``, ``dk = k - kb``, ``d = dK mu_x + dk``::

        KL_t = 1/2 [tr(P S) - m + log|Sb| - log|S| + d^T P d + tr(dK^T P dK Sigma_x)]

    Tiny negative round-off is clipped to 0.
    """
    T, m, n = policy.K.shape
    mu = np.asarray(mu, float)
    sigma = np.asarray(sigma, float)
    out = np.zeros(T)
    for t in range(T):
        P = p_bar.inv_cov[t]
        logdet_b = 2.0 * np.sum(np.log(np.diag(p_bar.chol_cov[t])))
        logdet = 2.0 * np.sum(np.log(np.diag(policy.chol_cov[t])))
        dK = policy.K[t] - p_bar.K[t]
        dk = policy.k[t] - p_bar.k[t]
        d = dK @ mu[t, :n] + dk
        val = 0.5 * (np.sum(P * policy.cov[t]) - m + logdet_b - logdet + d @ P @ d
                     + np.sum((dK.T @ P @ dK) * sigma[t, :n, :n]))
        if not np.isfinite(val):
            raise FloatingPointError(f"non-finite KL divergence at step {t}")
        out[t] = max(val, 0.0)
    return out


def kl_divergence(policy: LinearGaussianPolicy, p_bar: LinearGaussianPolicy, mu, sigma) -> float:
    """Total expected KL ``sum_t E_x KL(policy(.|x) || p_bar(.|x))`` (see per-step version)."""
    return float(np.sum(kl_divergence_per_step(policy, p_bar, mu, sigma)))


# ---------------------------------------------------------------------------
# KL-constrained LQR (MDGPS C-step)
# ---------------------------------------------------------------------------

@dataclass
class _Candidate:
    policy: LinearGaussianPolicy
    eta: float
    kl: float
    mu: np.ndarray = field(repr=False)
    sigma: np.ndarray = field(repr=False)


def kl_constrained_lqr(F, f, dyn_cov, C, c, p_bar: LinearGaussianPolicy, mu0, Sigma0, *,
                       epsilon: float, eta_init: float = 1.0, min_eta: float = 1e-8,
                       max_eta: float = 1e16, tolerance: float = 0.1, max_iterations: int = 50,
                       omega: float = 0.0, min_cov: float = DEFAULT_MIN_COV, reg: float = 0.0,
                       bracket_rtol: float = 1e-3, condition=None):
    """Solve ``min E[cost]  s.t.  sum_t E KL(p(.|x_t) || p_bar(.|x_t)) <= epsilon``.

    Dual bisection on eta in log space (reference ``TrajOptLQRPython.update``):
    each iteration runs :func:`lqr_backward` on :func:`augmented_cost` and
    :func:`forward_pass`, then with ``con = kl - epsilon``:

    * ``|con| <= tolerance * epsilon``: converged;
    * ``con < 0`` (eta too large): ``hi <- eta``, ``eta <- max(sqrt(lo hi), 0.1 hi)``;
    * ``con > 0`` (eta too small): ``lo <- eta``, ``eta <- min(sqrt(lo hi), 10 lo)``;

    with the bracket ``[lo, hi]`` starting at ``[min_eta, max_eta]``.

    When the backward pass fails because ``Q_uu`` is not PD at step t, eta is
    multiplied by 10 (capped at the current upper bracket, which is known to be
    feasible, or at ``max_eta``), the failing eta becomes the lower bracket and
    ``"raised eta at step t because Q_uu was not PD ..."`` is appended to
    ``info["messages"]``; if even ``max_eta`` fails,
    :class:`NotPositiveDefiniteError` is raised ("failed to find a
    positive-definite solution even for eta=...") when no eta solved yet.
    When a smaller eta did solve (its KL above epsilon), the search stops
    there instead, with a ``"no positive-definite solution at eta=..."``
    message, and returns the best candidate as below. That happens when the
    policy prior's linearisation is unstable under F: the state covariance of
    the forward pass grows without bound, the KL stays above epsilon however
    large eta gets, and at eta near 1e15 round-off makes Q_uu indefinite
    (a sweep no-vision run, condition 34: KL 4800 at eta 1,
    143 at 1e14, epsilon 116; trace Sigma_x at the last step 1.8e12).

    The search also stops when the bracket is narrower than
    ``hi/lo < 1 + bracket_rtol``.  If the bracket is exhausted (eta pinned at ``min_eta`` with kl < epsilon,
    which is the unconstrained optimum, or at ``max_eta`` with kl > epsilon) or
    ``max_iterations`` is reached, the best evaluated candidate is returned
    (the smallest eta whose kl is not above ``(1 + tolerance) epsilon``, else
    the smallest kl) with ``info["converged"] = False``.

    Returns:
        ``(policy, eta, kl, info)`` with ``info`` keys ``converged``,
        ``iterations``, ``messages``, ``history`` (list of (eta, kl)),
        ``mu``, ``sigma`` (marginals of the returned policy), ``eta_raised``,
        ``condition``.
    """
    if not epsilon > 0:
        raise ValueError(f"epsilon must be positive, got {epsilon}")
    if not 0 < min_eta <= max_eta:
        raise ValueError("need 0 < min_eta <= max_eta")
    cond = "" if condition is None else f" for condition {condition}"
    for name, arr in (("F", F), ("f", f), ("C", C), ("c", c), ("p_bar.K", p_bar.K),
                      ("p_bar.k", p_bar.k), ("p_bar.cov", p_bar.cov),
                      ("p_bar.inv_cov", p_bar.inv_cov)):
        _check_finite(name + cond, arr)
    if dyn_cov is not None:
        _check_finite("dyn_cov" + cond, np.asarray(dyn_cov, float))

    messages: list[str] = []
    history: list[tuple[float, float]] = []
    candidates: list[_Candidate] = []
    lo, hi = float(min_eta), float(max_eta)
    eta = float(np.clip(eta_init, min_eta, max_eta))
    eta_raised = False
    eta_exhausted = False
    converged = False
    chosen: _Candidate | None = None
    itr = 0

    for itr in range(1, max_iterations + 1):
        # Backward pass, raising eta until Q_uu is PD everywhere.
        while True:
            Cm, cv = augmented_cost(C, c, p_bar, eta, omega=omega)
            try:
                policy, _ = lqr_backward(F, f, Cm, cv, reg=reg, min_cov=min_cov)
                break
            except NotPositiveDefiniteError as err:
                if eta >= hi and candidates:
                    # A smaller eta solved, with the KL still above epsilon: the
                    # largest eta the backward pass can take is reached.
                    messages.append(
                        f"no positive-definite solution at eta={eta:.6g}{cond} (Q_uu not PD "
                        f"at step {err.step}, min eigenvalue {err.min_eigenvalue:.3g}) above "
                        f"eta={lo:.6g}, whose KL {candidates[-1].kl:.6g} > epsilon "
                        f"{epsilon:.6g}")
                    eta_exhausted = True
                    break
                if eta >= hi:
                    raise NotPositiveDefiniteError(
                        err.step, err.min_eigenvalue,
                        f"failed to find a positive-definite solution even for eta={eta:.6g}"
                        f"{cond} (Q_uu not PD at step {err.step}, min eigenvalue "
                        f"{err.min_eigenvalue:.6g}; max_eta={max_eta:.6g}); check that the "
                        f"dynamics and cost are reasonably well conditioned") from None
                new_eta = min(10.0 * eta, hi)
                msg = (f"raised eta at step {err.step} because Q_uu was not PD "
                       f"(min eigenvalue {err.min_eigenvalue:.3g}){cond}: "
                       f"eta {eta:.6g} -> {new_eta:.6g}")
                LOGGER.debug(msg)
                messages.append(msg)
                eta_raised = True
                lo = max(lo, eta)
                eta = new_eta
        if eta_exhausted:
            break
        mu, sigma = forward_pass(F, f, dyn_cov, policy, mu0, Sigma0)
        kl = kl_divergence(policy, p_bar, mu, sigma)
        history.append((eta, kl))
        cand = _Candidate(policy, eta, kl, mu, sigma)
        candidates.append(cand)
        con = kl - epsilon
        LOGGER.debug("iteration %d%s: eta=%g kl=%g / %g", itr, cond, eta, kl, epsilon)
        if abs(con) <= tolerance * epsilon:
            converged = True
            chosen = cand
            break
        if con < 0:  # too close to p_bar: decrease eta
            hi = eta
            if eta <= lo * (1.0 + 1e-9):
                messages.append(f"eta reached its lower bound {eta:.6g}{cond} with "
                                f"KL {kl:.6g} < epsilon {epsilon:.6g}")
                break
            new_eta = max(np.sqrt(lo * hi), 0.1 * hi)
        else:  # too far from p_bar: increase eta
            lo = eta
            if eta >= hi * (1.0 - 1e-9):
                messages.append(f"eta reached its upper bound {eta:.6g}{cond} with "
                                f"KL {kl:.6g} > epsilon {epsilon:.6g}")
                break
            new_eta = min(np.sqrt(lo * hi), 10.0 * lo)
        if hi / lo < 1.0 + bracket_rtol:
            messages.append(f"eta bracket [{lo:.6g}, {hi:.6g}] collapsed{cond} with KL "
                            f"{kl:.6g} (epsilon {epsilon:.6g})")
            break
        eta = float(new_eta)
    else:
        messages.append(f"KL bisection did not converge in {max_iterations} iterations{cond}")

    if chosen is None:
        ok = [cd for cd in candidates if cd.kl <= (1.0 + tolerance) * epsilon]
        # feasible candidate with the smallest eta (closest to the constraint boundary)
        chosen = min(ok, key=lambda cd: cd.eta) if ok else min(candidates, key=lambda cd: cd.kl)
        if chosen.kl > (1.0 + tolerance) * epsilon:
            LOGGER.warning("final KL divergence %g%s exceeds epsilon %g", chosen.kl, cond, epsilon)

    info = {
        "converged": converged,
        "iterations": itr,
        "messages": messages,
        "history": history,
        "mu": chosen.mu,
        "sigma": chosen.sigma,
        "eta_raised": eta_raised,
        "condition": condition,
    }
    return chosen.policy, chosen.eta, chosen.kl, info


# ---------------------------------------------------------------------------
# step-size adaptation
# ---------------------------------------------------------------------------

def adapt_step_multiplier(prev_multiplier: float, predicted_improvement: float,
                          actual_improvement: float, *, min_mult: float = 0.5,
                          max_mult: float = 3.0, min_ratio: float = 0.1,
                          max_ratio: float = 5.0) -> float:
    """MDGPS step-size adaptation (reference ``_stepadjust`` / ``_set_new_mult``).

    The improvement is modelled as ``I(KL) = a KL + b KL^2`` fitted to the
    predicted (``a KL``, from the local model) and actual (``a KL + b KL^2``)
    cost improvements of the last step; maximising it gives the factor::

        ratio = predicted / (2 * max(1e-4, predicted - actual))
        ratio = clip(ratio, min_ratio, max_ratio)          # reference: [0.1, 5]
        new   = clip(ratio * prev_multiplier, min_mult, max_mult)

    Improvements are "previous cost - new cost" (positive = better).
    """
    ratio = predicted_improvement / (2.0 * max(1e-4, predicted_improvement - actual_improvement))
    ratio = min(max(ratio, min_ratio), max_ratio)
    return float(min(max(ratio * prev_multiplier, min_mult), max_mult))
