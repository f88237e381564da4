"""The KL-constrained trajectory step of MDGPS (the C-step), on the LQR
passes of gps/lqr.py, and the step-size adaptation between iterations.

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

from drake_objattn.gps.linear_gaussian import (
    DEFAULT_MIN_COV,
    LinearGaussianPolicy,
    NotPositiveDefiniteError,
    check_finite,
    symmetrize,
)
from drake_objattn.gps.lqr import forward_pass, lqr_backward

__all__ = [
    "adapt_step_multiplier",
    "augmented_cost",
    "kl_constrained_lqr",
    "kl_cost_terms",
    "kl_divergence",
    "kl_divergence_per_step",
]

LOGGER = logging.getLogger(__name__)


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
    return symmetrize(PKLm), pklv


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
    (measured on the sweep's no-vision run, condition 34: KL 4800 at eta 1,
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
        check_finite(name + cond, arr)
    if dyn_cov is not None:
        check_finite("dyn_cov" + cond, np.asarray(dyn_cov, float))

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
