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

The controller itself and its covariance floor: gps/linear_gaussian.py; the
KL-constrained step (MDGPS C-step) built on these passes: gps/kl_step.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from drake_objattn.gps.linear_gaussian import (
    DEFAULT_MIN_COV,
    LinearGaussianPolicy,
    NotPositiveDefiniteError,
    check_finite,
    floor_covariance,
    per_step_array,
    symmetrize,
)

__all__ = ["ValueTerms", "expected_cost", "forward_pass", "lqr_backward"]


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
    F = per_step_array(F, T, "F", (n, nm))
    f = per_step_array(f, T, "f", (n,))
    if c.shape != (T, nm):
        raise ValueError(f"c must have shape {(T, nm)}, got {c.shape}")
    has_terminal = terminal_Vxx is not None or terminal_vx is not None
    if has_terminal:
        if F.shape[0] != T or f.shape[0] != T:
            raise ValueError("a terminal value needs dynamics for all T steps")
        Vn = np.zeros((n, n)) if terminal_Vxx is None else symmetrize(np.asarray(terminal_Vxx, float))
        vn = np.zeros(n) if terminal_vx is None else np.asarray(terminal_vx, float)
        check_finite("terminal value", np.concatenate([Vn.ravel(), vn]), per_step=False)
    for name, arr in (("F", F), ("f", f), ("C", C), ("c", c)):
        check_finite(name, arr)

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
            Qtt = symmetrize(Qtt)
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
            cov[t], chol[t], inv[t] = floor_covariance(cov_t, min_cov, t, precision=Quu_reg)
            Kt, kt = K[t], k[t]
            V = Qxx + Kt.T @ Quu @ Kt + Kt.T @ Qux + Qux.T @ Kt
            v = qx + Kt.T @ Quu @ kt + Kt.T @ qu + Qux.T @ kt
            Vxx[t] = symmetrize(V)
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
    F = per_step_array(F, T, "F", (n, nm))
    f = per_step_array(f, T, "f", (n,))
    if dyn_cov is None:
        dyn_cov = np.zeros((T, n, n))
    dyn_cov = np.asarray(dyn_cov, dtype=float)
    if dyn_cov.ndim == 2:
        dyn_cov = np.broadcast_to(dyn_cov, (T, n, n))
    dyn_cov = per_step_array(dyn_cov, T, "dyn_cov", (n, n))
    mu0 = np.asarray(mu0, dtype=float).reshape(n)
    Sigma0 = np.asarray(Sigma0, dtype=float).reshape(n, n)
    for name, arr in (("F", F), ("f", f), ("dyn_cov", dyn_cov), ("policy.K", policy.K),
                      ("policy.k", policy.k), ("policy.cov", policy.cov)):
        check_finite(name, arr)
    check_finite("mu0/Sigma0", np.concatenate([mu0, Sigma0.ravel()]), per_step=False)

    mu = np.zeros((T, nm))
    sigma = np.zeros((T, nm, nm))
    mx, Sx = mu0, symmetrize(Sigma0)
    with np.errstate(over="ignore", invalid="ignore"):
        for t in range(T):
            Kt = policy.K[t]
            SKt = Sx @ Kt.T
            sigma[t, :n, :n] = Sx
            sigma[t, :n, n:] = SKt
            sigma[t, n:, :n] = SKt.T
            sigma[t, n:, n:] = Kt @ SKt + policy.cov[t]
            sigma[t] = symmetrize(sigma[t])
            mu[t, :n] = mx
            mu[t, n:] = Kt @ mx + policy.k[t]
            if not (np.all(np.isfinite(mu[t])) and np.all(np.isfinite(sigma[t]))):
                raise FloatingPointError(f"non-finite state-action marginal at step {t}")
            if t < T - 1:
                mx = F[t] @ mu[t] + f[t]
                Sx = symmetrize(F[t] @ sigma[t] @ F[t].T + dyn_cov[t])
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
