"""Tests for drake_objattn.gps.lqr, .linear_gaussian and .kl_step (time-varying
linear-Gaussian LQR, MDGPS C-step)."""

import numpy as np
import pytest
import scipy.linalg

from drake_objattn.gps.kl_step import (
    adapt_step_multiplier,
    augmented_cost,
    kl_constrained_lqr,
    kl_cost_terms,
    kl_divergence,
    kl_divergence_per_step,
)
from drake_objattn.gps.linear_gaussian import LinearGaussianPolicy, NotPositiveDefiniteError
from drake_objattn.gps.lqr import expected_cost, forward_pass, lqr_backward

# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


def _tile(a, T):
    return np.broadcast_to(a, (T,) + np.shape(a)).copy()


def _lti(A, B, Q, R, T, N=None):
    n, m = B.shape
    N = np.zeros((n, m)) if N is None else N
    F = _tile(np.hstack([A, B]), T)
    f = np.zeros((T, n))
    C = _tile(np.block([[Q, N], [N.T, R]]), T)
    c = np.zeros((T, n + m))
    return F, f, C, c


def _dlqr_gain(A, B, Q, R, N=None):
    n, m = B.shape
    N = np.zeros((n, m)) if N is None else N
    P = scipy.linalg.solve_discrete_are(A, B, Q, R, s=N)
    K = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + N.T)
    return K, P


def _random_spd(rng, d, scale=1.0, floor=0.1):
    M = rng.normal(size=(d, d))
    return scale * (M @ M.T) / d + floor * np.eye(d)


def _double_integrator(dt=0.1):
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt**2], [dt]])
    return A, B


def _di_problem(T=20, R=0.1):
    A, B = _double_integrator()
    F, f, C, c = _lti(A, B, np.eye(2), R * np.eye(1), T)
    dyn_cov = _tile(1e-4 * np.eye(2), T)
    mu0 = np.array([1.0, 0.0])
    Sigma0 = 0.01 * np.eye(2)
    return F, f, dyn_cov, C, c, mu0, Sigma0


def _zero_policy(T, m, n, var=0.5):
    return LinearGaussianPolicy.from_covariance(np.zeros((T, m, n)), np.zeros((T, m)),
                                                _tile(var * np.eye(m), T))


# ---------------------------------------------------------------------------
# backward pass against known answers
# ---------------------------------------------------------------------------


def test_scalar_gain_converges_to_dare():
    A, B = np.array([[1.1]]), np.array([[0.5]])
    Q, R = np.array([[1.0]]), np.array([[0.1]])
    F, f, C, c = _lti(A, B, Q, R, T=200)
    policy, values = lqr_backward(F, f, C, c)
    K_inf, P = _dlqr_gain(A, B, Q, R)
    np.testing.assert_allclose(policy.K[0], K_inf, rtol=0, atol=1e-6)
    # cost is 1/2 xu^T C xu, so V = 1/2 x^T P x with the DARE P of x^T Q x + u^T R u
    np.testing.assert_allclose(values.Vxx[0], P, rtol=1e-6)
    np.testing.assert_allclose(policy.k, 0.0, atol=1e-12)


def test_2d_gain_with_cross_term_converges_to_dare():
    A, B = _double_integrator()
    rng = np.random.default_rng(0)
    Q = _random_spd(rng, 2)
    R = np.array([[0.2]])
    N = np.array([[0.05], [-0.02]])
    F, f, C, c = _lti(A, B, Q, R, T=600, N=N)
    policy, values = lqr_backward(F, f, C, c)
    K_inf, P = _dlqr_gain(A, B, Q, R, N)
    np.testing.assert_allclose(policy.K[0], K_inf, rtol=0, atol=1e-6)
    np.testing.assert_allclose(values.Vxx[0], P, rtol=1e-6, atol=1e-8)
    # last step has no cost-to-go (GPS convention): K_{T-1} = -R^{-1} N^T
    np.testing.assert_allclose(policy.K[-1], -np.linalg.solve(R, N.T), rtol=1e-12)
    # covariance is Q_uu^{-1}
    Quu = R + B.T @ P @ B
    np.testing.assert_allclose(policy.cov[0], np.linalg.inv(Quu), rtol=1e-6)
    np.testing.assert_allclose(policy.inv_cov[0], Quu, rtol=1e-6)


def test_terminal_value_at_dare_solution_is_stationary():
    A, B = _double_integrator()
    Q, R = np.eye(2), np.array([[0.1]])
    F, f, C, c = _lti(A, B, Q, R, T=10)
    K_inf, P = _dlqr_gain(A, B, Q, R)
    policy, values = lqr_backward(F, f, C, c, terminal_Vxx=P)
    np.testing.assert_allclose(policy.K, _tile(K_inf, 10), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(values.Vxx, _tile(P, 10), rtol=1e-9)


def test_scalar_two_step_gains_by_hand():
    """x' = x + u, l = 1/2 (x^2 + u^2), T = 2, no terminal cost. Step 1 has no
    cost-to-go: K_1 = 0, cov_1 = 1, V_1 = 1. Step 0: Q_uu = 1 + 1 = 2,
    Q_ux = 1, so K_0 = -1/2, cov_0 = 1/2, V_0 = 1 + 1 - 1/2 = 3/2."""
    F, f, C, c = _lti(np.eye(1), np.eye(1), np.eye(1), np.eye(1), T=2)
    policy, values = lqr_backward(F, f, C, c, min_cov=0.0)
    np.testing.assert_allclose(policy.K[:, 0, 0], [-0.5, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(policy.cov[:, 0, 0], [0.5, 1.0], rtol=1e-15)
    np.testing.assert_allclose(values.Vxx[:, 0, 0], [1.5, 1.0], rtol=1e-15)


def _riccati_by_hand(A, B, Q, R, N, q, r, f, Qf, qf, T):
    """Gains (K_t, k_t, cov_t) and value (P_t, p_t) of the finite-horizon LQR
    x_{t+1} = A x + B u + f, l_t = 1/2 [x;u]^T [[Q, N], [N^T, R]] [x;u] + q^T x
    + r^T u, terminal 1/2 x^T Qf x + qf^T x, written out in A, B (not in the
    stacked F = [A B] the code uses)."""
    P, p = Qf, qf
    out = []
    for _ in range(T):
        Quu = R + B.T @ P @ B
        Qux = N.T + B.T @ P @ A
        qu = r + B.T @ (p + P @ f)
        K = -np.linalg.solve(Quu, Qux)
        k = -np.linalg.solve(Quu, qu)
        P, p = (Q + A.T @ P @ A + Qux.T @ K,
                q + A.T @ (p + P @ f) + Qux.T @ k)
        out.append((K, k, np.linalg.inv(Quu), P, p))
    return out[::-1]


def test_double_integrator_two_steps_match_the_riccati_recursion_by_hand():
    """Affine dynamics, linear cost terms, a cross term and a terminal value:
    every step's gains, covariance and value against the recursion above."""
    A, B = _double_integrator(dt=0.2)
    Q, R = np.diag([2.0, 0.5]), np.array([[0.3]])
    N = np.array([[0.1], [0.04]])
    q, r = np.array([0.2, -0.1]), np.array([0.05])
    drift = np.array([0.01, -0.03])
    Qf, qf = np.array([[5.0, 1.0], [1.0, 3.0]]), np.array([-0.4, 0.6])
    T = 2
    F, _, C, _ = _lti(A, B, Q, R, T, N=N)
    f = _tile(drift, T)
    c = _tile(np.concatenate([q, r]), T)
    policy, values = lqr_backward(F, f, C, c, terminal_Vxx=Qf, terminal_vx=qf, min_cov=0.0)
    expected = _riccati_by_hand(A, B, Q, R, N, q, r, drift, Qf, qf, T)
    for t, (K, k, cov, P, p) in enumerate(expected):
        np.testing.assert_allclose(policy.K[t], K, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(policy.k[t], k, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(policy.cov[t], cov, rtol=1e-12)
        np.testing.assert_allclose(values.Vxx[t], P, rtol=1e-12)
        np.testing.assert_allclose(values.vx[t], p, rtol=1e-12, atol=1e-14)
    # The same problem over a long horizon: K_0 tends to the DARE gain.
    F, f, C, c = _lti(A, B, Q, R, T=400, N=N)
    policy, _ = lqr_backward(F, f, C, c)
    K_inf, _ = _dlqr_gain(A, B, Q, R, N)
    np.testing.assert_allclose(policy.K[0], K_inf, rtol=0, atol=1e-8)


def _brute_force(F, f, C, c, x0):
    """Minimise sum_t l_t over z = [x0; u_0..u_{T-1}] by building the stacked quadratic."""
    T, nm, _ = C.shape
    n = F.shape[1]
    m = nm - n
    dz = n + T * m
    # x_t = Ax_t z + bx_t
    Ax, bx = np.zeros((n, dz)), np.zeros(n)
    Ax[:, :n] = np.eye(n)
    H, h = np.zeros((dz, dz)), np.zeros(dz)
    for t in range(T):
        Au = np.zeros((m, dz))
        Au[:, n + t * m:n + (t + 1) * m] = np.eye(m)
        S = np.vstack([Ax, Au])
        s = np.concatenate([bx, np.zeros(m)])
        H += S.T @ C[t] @ S
        h += S.T @ (C[t] @ s + c[t])
        if t < T - 1:
            Ax, bx = F[t] @ S, F[t] @ s + f[t]
    Huu, Hux, hu = H[n:, n:], H[n:, :n], h[n:]
    U = -np.linalg.solve(Huu, Hux @ x0 + hu)
    V0 = H[:n, :n] - Hux.T @ np.linalg.solve(Huu, Hux)
    v0 = h[:n] - Hux.T @ np.linalg.solve(Huu, hu)
    return U.reshape(T, m), V0, v0


@pytest.mark.parametrize("dyn_len", [3, 2])
def test_finite_horizon_T3_matches_brute_force(dyn_len):
    rng = np.random.default_rng(1)
    T, n, m = 3, 2, 1
    F = rng.normal(size=(T, n, n + m)) * 0.8
    f = rng.normal(size=(T, n))
    C = np.array([_random_spd(rng, n + m) for _ in range(T)])
    c = rng.normal(size=(T, n + m))
    x0 = np.array([0.7, -1.3])
    U_opt, V0, v0 = _brute_force(F, f, C, c, x0)

    policy, values = lqr_backward(F[:dyn_len], f[:dyn_len], C, c)
    x = x0.copy()
    U_lqr = []
    for t in range(T):
        u = policy.act(t, x)
        U_lqr.append(u)
        x = F[t] @ np.concatenate([x, u]) + f[t]
    np.testing.assert_allclose(np.array(U_lqr), U_opt, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(values.Vxx[0], V0, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(values.vx[0], v0, rtol=1e-10, atol=1e-12)


def test_long_horizon_value_stays_symmetric_and_finite():
    rng = np.random.default_rng(2)
    n, m, T = 7, 3, 100
    A = rng.normal(size=(n, n))
    A *= 0.95 / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(n, m))
    F = _tile(np.hstack([A, B]), T)
    f = rng.normal(size=(T, n)) * 0.1
    M = rng.normal(size=(n + m, n + m))
    C = _tile(M @ M.T + 0.5 * np.eye(n + m), T)
    c = rng.normal(size=(T, n + m))
    policy, values = lqr_backward(F, f, C, c)
    np.testing.assert_array_equal(values.Vxx, np.swapaxes(values.Vxx, 1, 2))
    np.testing.assert_array_equal(policy.cov, np.swapaxes(policy.cov, 1, 2))
    for arr in (policy.K, policy.k, policy.cov, values.Vxx, values.vx):
        assert np.all(np.isfinite(arr))
    assert np.max(np.abs(policy.K)) < 1e3
    assert np.min(np.linalg.eigvalsh(values.Vxx)) > 0
    np.testing.assert_allclose(policy.chol_cov @ np.swapaxes(policy.chol_cov, 1, 2), policy.cov,
                               rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(policy.inv_cov @ policy.cov, _tile(np.eye(m), T), atol=1e-9)


def test_not_positive_definite_names_step():
    A, B = _double_integrator()
    F, f, C, c = _lti(A, B, np.eye(2), np.array([[0.1]]), T=6)
    C[4, 2, 2] = -5.0
    with pytest.raises(NotPositiveDefiniteError, match="step 4") as err:
        lqr_backward(F, f, C, c)
    assert err.value.step == 4
    assert err.value.min_eigenvalue < 0
    # regularisation can make it PD again
    lqr_backward(F, f, C, c, reg=10.0)


# ---------------------------------------------------------------------------
# covariance floor and NaN detection
# ---------------------------------------------------------------------------


def test_covariance_floor():
    A, B = _double_integrator()
    F, f, C, c = _lti(A, B, np.eye(2), np.array([[1e9]]), T=5)
    floored, _ = lqr_backward(F, f, C, c, min_cov=1e-6)
    raw, _ = lqr_backward(F, f, C, c, min_cov=0.0)
    assert np.all(raw.cov < 1e-8)
    np.testing.assert_allclose(floored.cov, 1e-6, rtol=1e-12)
    np.testing.assert_allclose(floored.inv_cov, 1e6, rtol=1e-12)
    np.testing.assert_allclose(floored.chol_cov, 1e-3, rtol=1e-12)
    np.testing.assert_allclose(floored.K, raw.K, rtol=1e-14)

    # matrix case through from_covariance: one eigenvalue clipped, the other kept
    cov = np.array([[[1.0, 0.0], [0.0, 0.0]]])
    p = LinearGaussianPolicy.from_covariance(np.zeros((1, 2, 3)), np.zeros((1, 2)), cov,
                                             min_cov=1e-4)
    np.testing.assert_allclose(np.linalg.eigvalsh(p.cov[0]), [1e-4, 1.0], rtol=1e-12)
    np.testing.assert_allclose(p.inv_cov[0] @ p.cov[0], np.eye(2), atol=1e-10)
    np.testing.assert_allclose(p.chol_cov[0] @ p.chol_cov[0].T, p.cov[0], atol=1e-14)
    with pytest.raises(NotPositiveDefiniteError):
        LinearGaussianPolicy.from_covariance(np.zeros((1, 2, 3)), np.zeros((1, 2)), cov)


def test_kl_constrained_covariances_are_floored():
    F, f, dyn_cov, C, c, mu0, Sigma0 = _di_problem(T=10, R=1e4)
    p_bar = _zero_policy(10, 1, 2)
    policy, _, _, _ = kl_constrained_lqr(F, f, dyn_cov, C, c, p_bar, mu0, Sigma0, epsilon=1e3,
                                         min_cov=1e-3, max_iterations=5)
    assert np.min(np.linalg.eigvalsh(policy.cov)) >= 1e-3 * (1 - 1e-12)


@pytest.mark.parametrize("name,step", [("F", 2), ("f", 5), ("C", 4), ("c", 0)])
def test_nan_in_inputs_names_step(name, step):
    A, B = _double_integrator()
    arrays = dict(zip("F f C c".split(), _lti(A, B, np.eye(2), np.array([[0.1]]), T=8)))
    arrays[name][step].flat[0] = np.nan
    with pytest.raises(FloatingPointError, match=rf"{name} at step {step}"):
        lqr_backward(arrays["F"], arrays["f"], arrays["C"], arrays["c"])


def test_overflow_in_recursion_names_step():
    A, B = _double_integrator()
    F, f, C, c = _lti(1e120 * A, B, np.eye(2), np.array([[0.1]]), T=8)
    with pytest.raises(FloatingPointError, match=r"at step \d"):
        lqr_backward(F, f, C, c)


def test_nan_in_forward_pass_and_kl_lqr_names_step():
    F, f, dyn_cov, C, c, mu0, Sigma0 = _di_problem(T=6)
    policy = _zero_policy(6, 1, 2)
    policy.K[3, 0, 1] = np.nan
    with pytest.raises(FloatingPointError, match="policy.K at step 3"):
        forward_pass(F, f, dyn_cov, policy, mu0, Sigma0)
    f[2, 0] = np.nan
    with pytest.raises(FloatingPointError, match="f for condition 7 at step 2"):
        kl_constrained_lqr(F, f, dyn_cov, C, c, _zero_policy(6, 1, 2), mu0, Sigma0,
                           epsilon=1.0, condition=7)


# ---------------------------------------------------------------------------
# policy, forward pass
# ---------------------------------------------------------------------------


def test_act_uses_lower_cholesky():
    K = np.array([[[1.0, 2.0]]])
    k = np.array([[0.5]])
    p = LinearGaussianPolicy.from_covariance(K, k, np.array([[[4.0]]]))
    x = np.array([1.0, -1.0])
    np.testing.assert_allclose(p.act(0, x), [-0.5])
    np.testing.assert_allclose(p.act(0, x, np.array([1.0])), [1.5])
    assert (p.T, p.dU, p.dX) == (1, 1, 2)


def _random_small_system(rng, T=5, n=2, m=1):
    F = np.concatenate([0.9 * np.eye(n) + 0.1 * rng.normal(size=(T, n, n)),
                        0.5 * rng.normal(size=(T, n, m))], axis=2)
    f = 0.3 * rng.normal(size=(T, n))
    dyn_cov = np.array([_random_spd(rng, n, 0.05, 0.01) for _ in range(T)])
    K = 0.3 * rng.normal(size=(T, m, n))
    k = 0.5 * rng.normal(size=(T, m))
    cov = np.array([_random_spd(rng, m, 0.2, 0.05) for _ in range(T)])
    policy = LinearGaussianPolicy.from_covariance(K, k, cov)
    mu0 = np.array([0.5, -0.2])
    Sigma0 = _random_spd(rng, n, 0.1, 0.02)
    return F, f, dyn_cov, policy, mu0, Sigma0


def test_forward_pass_matches_monte_carlo():
    rng = np.random.default_rng(3)
    F, f, dyn_cov, policy, mu0, Sigma0 = _random_small_system(rng)
    mu, sigma = forward_pass(F, f, dyn_cov, policy, mu0, Sigma0)
    T, n = f.shape
    m = policy.dU
    N = 200_000
    x = rng.multivariate_normal(mu0, Sigma0, size=N)
    mc_mu, mc_sigma = [], []
    for t in range(T):
        z = rng.standard_normal((N, m))
        u = x @ policy.K[t].T + policy.k[t] + z @ policy.chol_cov[t].T
        xu = np.hstack([x, u])
        mc_mu.append(xu.mean(axis=0))
        mc_sigma.append(np.cov(xu, rowvar=False))
        w = rng.multivariate_normal(np.zeros(n), dyn_cov[t], size=N)
        x = xu @ F[t].T + f[t] + w
    np.testing.assert_allclose(np.array(mc_mu), mu, rtol=0, atol=0.01)
    np.testing.assert_allclose(np.array(mc_sigma), sigma, rtol=0.03, atol=0.003)
    np.testing.assert_array_equal(sigma, np.swapaxes(sigma, 1, 2))


def test_forward_pass_deterministic_rollout_and_expected_cost():
    rng = np.random.default_rng(4)
    F, f, _, policy, mu0, _ = _random_small_system(rng)
    det = LinearGaussianPolicy.from_covariance(policy.K, policy.k, np.zeros_like(policy.cov),
                                               min_cov=1e-300)
    mu, sigma = forward_pass(F, f, None, det, mu0, np.zeros((2, 2)))
    x = mu0
    for t in range(5):
        xu = np.concatenate([x, det.act(t, x)])
        np.testing.assert_allclose(mu[t], xu, rtol=1e-12, atol=1e-14)
        x = F[t] @ xu + f[t]
    np.testing.assert_allclose(sigma, 0.0, atol=1e-250)
    C = np.array([_random_spd(rng, 3) for _ in range(5)])
    c = rng.normal(size=(5, 3))
    expected = [0.5 * mu[t] @ C[t] @ mu[t] + c[t] @ mu[t] for t in range(5)]
    np.testing.assert_allclose(expected_cost(C, c, mu, sigma), expected, rtol=1e-12)


# ---------------------------------------------------------------------------
# KL terms and the KL-constrained LQR
# ---------------------------------------------------------------------------


def test_kl_cost_terms_are_negative_log_likelihood():
    rng = np.random.default_rng(5)
    _, _, _, p, _, _ = _random_small_system(rng, m=2)
    PKLm, pklv = kl_cost_terms(p)
    x, u = rng.normal(size=2), rng.normal(size=2)
    t = 2
    r = u - p.K[t] @ x - p.k[t]
    nll = 0.5 * r @ p.inv_cov[t] @ r
    const = 0.5 * p.k[t] @ p.inv_cov[t] @ p.k[t]
    xu = np.concatenate([x, u])
    np.testing.assert_allclose(0.5 * xu @ PKLm[t] @ xu + pklv[t] @ xu + const, nll, rtol=1e-12)


def test_kl_divergence_matches_monte_carlo():
    rng = np.random.default_rng(6)
    F, f, dyn_cov, p, mu0, Sigma0 = _random_small_system(rng, T=3)
    q = LinearGaussianPolicy.from_covariance(p.K + 0.2, p.k - 0.3, 1.5 * p.cov)
    mu, sigma = forward_pass(F, f, dyn_cov, p, mu0, Sigma0)
    per_step = kl_divergence_per_step(p, q, mu, sigma)
    N = 400_000
    for t in range(3):
        x = rng.multivariate_normal(mu[t, :2], sigma[t, :2, :2], size=N)
        u = x @ p.K[t].T + p.k[t] + rng.standard_normal((N, 1)) @ p.chol_cov[t].T

        def logpdf(pol, x=x, u=u, t=t):
            r = u - x @ pol.K[t].T - pol.k[t]
            return -0.5 * np.einsum("ni,ij,nj->n", r, pol.inv_cov[t], r) \
                - np.sum(np.log(np.diag(pol.chol_cov[t])))

        np.testing.assert_allclose(np.mean(logpdf(p) - logpdf(q)), per_step[t], rtol=0.05)
    assert kl_divergence(p, p, mu, sigma) == pytest.approx(0.0, abs=1e-12)


def test_pbar_equal_to_lqr_solution_is_a_fixed_point():
    F, f, dyn_cov, C, c, mu0, Sigma0 = _di_problem(T=15)
    c[:, 0] = 0.3  # non-zero linear term so k != 0
    p_bar, _ = lqr_backward(F, f, C, c, min_cov=0.0)
    assert np.max(np.abs(p_bar.k)) > 1e-3
    for eta in (1e-3, 1.0, 1e3):
        # GPS-paper form (C + eta C_kl) / (1 + eta): identical policy, KL = 0
        policy, _ = lqr_backward(F, f, *augmented_cost(C, c, p_bar, eta, omega=1.0), min_cov=0.0)
        mu, sigma = forward_pass(F, f, dyn_cov, policy, mu0, Sigma0)
        np.testing.assert_allclose(policy.K, p_bar.K, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(policy.k, p_bar.k, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(policy.cov, p_bar.cov, rtol=1e-8)
        assert kl_divergence(policy, p_bar, mu, sigma) == pytest.approx(0.0, abs=1e-8)
        # reference default omega = 0 (cost/eta - log p_bar): same mean, covariance
        # (Q_uu/eta + Q_uu)^{-1} = eta/(1+eta) cov_bar
        policy0, _ = lqr_backward(F, f, *augmented_cost(C, c, p_bar, eta), min_cov=0.0)
        np.testing.assert_allclose(policy0.K, p_bar.K, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(policy0.k, p_bar.k, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(policy0.cov, eta / (1 + eta) * p_bar.cov, rtol=1e-8)

    policy, eta, kl, info = kl_constrained_lqr(F, f, dyn_cov, C, c, p_bar, mu0, Sigma0,
                                               epsilon=0.5, omega=1.0, min_cov=0.0)
    assert kl == pytest.approx(0.0, abs=1e-8)
    np.testing.assert_allclose(policy.K, p_bar.K, rtol=1e-8, atol=1e-10)
    assert not info["converged"]  # KL < epsilon for every eta: pinned at min_eta
    assert eta == pytest.approx(1e-8, rel=2e-3)
    assert info["iterations"] < 30
    assert "collapsed" in info["messages"][-1] or "lower bound" in info["messages"][-1]


def test_kl_constraint_is_met_and_policy_moves_toward_pbar():
    T = 20
    F, f, dyn_cov, C, c, mu0, Sigma0 = _di_problem(T=T)
    p_bar = _zero_policy(T, 1, 2)
    lqr, _ = lqr_backward(F, f, C, c)
    dist = []
    etas = []
    for eps in (2.0, 0.5, 0.1, 0.02):
        policy, eta, kl, info = kl_constrained_lqr(F, f, dyn_cov, C, c, p_bar, mu0, Sigma0,
                                                   epsilon=eps)
        assert info["converged"], info
        assert abs(kl - eps) <= 0.1 * eps
        mu, sigma = forward_pass(F, f, dyn_cov, policy, mu0, Sigma0)
        np.testing.assert_allclose(kl_divergence(policy, p_bar, mu, sigma), kl, rtol=1e-12)
        np.testing.assert_allclose(info["mu"], mu, rtol=1e-12)
        assert info["history"][-1] == (eta, kl)
        assert info["iterations"] <= 50
        dist.append(np.linalg.norm(policy.K - p_bar.K) + np.linalg.norm(policy.k - p_bar.k))
        etas.append(eta)
    assert all(a > b for a, b in zip(dist, dist[1:])), dist
    assert all(a < b for a, b in zip(etas, etas[1:])), etas
    # a loose constraint approaches the unconstrained LQR gains
    policy, _, _, _ = kl_constrained_lqr(F, f, dyn_cov, C, c, p_bar, mu0, Sigma0, epsilon=1e4,
                                         max_iterations=60)
    np.testing.assert_allclose(policy.K, lqr.K, rtol=1e-3, atol=1e-4)


def test_negative_definite_cost_raises_eta_and_records_message():
    T = 10
    F, f, dyn_cov, C, c, mu0, Sigma0 = _di_problem(T=T)
    C[:, 2, 2] = -2.0  # concave in u: needs the p_bar term (P = 1/0.5 = 2) to be PD
    p_bar = _zero_policy(T, 1, 2, var=0.5)
    policy, eta, kl, info = kl_constrained_lqr(F, f, dyn_cov, C, c, p_bar, mu0, Sigma0,
                                               epsilon=5.0, eta_init=0.1, condition=2)
    assert info["eta_raised"]
    assert any(msg.startswith(f"raised eta at step {T - 1} because Q_uu was not PD")
               for msg in info["messages"]), info["messages"]
    assert "condition 2" in info["messages"][0]
    assert eta > 1.0  # last-step Q_uu = -2/eta + 2 needs eta > 1
    assert np.min(np.linalg.eigvalsh(policy.cov)) > 0
    assert np.isfinite(kl)


def test_impossible_cost_raises_not_positive_definite():
    T = 5
    F, f, dyn_cov, C, c, mu0, Sigma0 = _di_problem(T=T)
    C[:, 2, 2] = -1e6
    p_bar = _zero_policy(T, 1, 2, var=1.0)
    with pytest.raises(NotPositiveDefiniteError,
                       match=r"failed to find a positive-definite solution even for "
                             r"eta=1000 for condition 0") as err:
        kl_constrained_lqr(F, f, dyn_cov, C, c, p_bar, mu0, Sigma0, epsilon=1.0,
                           max_eta=1e3, condition=0)
    assert err.value.step == T - 1


def test_an_eta_too_large_to_solve_after_a_smaller_one_did_returns_the_best_candidate():
    """The backward pass solves at eta = 1 and fails above it (here because
    the prior's precision at the last step is indefinite, as round-off makes
    it at eta ~ 1e15 when the prior's linearisation is unstable): the search
    stops and returns eta = 1's controller; no eta solving at all still
    raises (test_impossible_cost_raises_not_positive_definite)."""
    import dataclasses

    T = 10
    F, f, dyn_cov, C, c, mu0, Sigma0 = _di_problem(T=T, R=1.0)
    p_bar = _zero_policy(T, 1, 2, var=0.5)
    inv_cov = p_bar.inv_cov.copy()
    inv_cov[T - 1] = -0.5  # last-step Q_uu = 1/eta - 0.5: PD only for eta < 2
    p_bar = dataclasses.replace(p_bar, inv_cov=inv_cov)
    policy, eta, kl, info = kl_constrained_lqr(F, f, dyn_cov, C, c, p_bar, mu0, Sigma0,
                                               epsilon=1e-6, eta_init=1.0, max_eta=10.0,
                                               condition=3)
    assert eta == 1.0
    assert kl > 1e-6 and not info["converged"]
    assert info["history"] == [(1.0, kl)]
    assert info["messages"][-1].startswith(
        "no positive-definite solution at eta=10 for condition 3 (Q_uu not PD at step 9")
    assert np.min(np.linalg.eigvalsh(policy.cov)) > 0


# ---------------------------------------------------------------------------
# step-size adaptation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("prev,pred,act,expected", [
    (1.0, 1.0, 0.5, 1.0),    # ratio 1 / (2 * 0.5) = 1
    (1.0, 2.0, 1.5, 2.0),    # ratio 2 / (2 * 0.5) = 2
    (2.0, 1.0, 0.0, 1.0),    # ratio 0.5
    (1.0, 1.0, -1.0, 0.5),   # ratio 0.25 -> 0.25, clipped up to min_mult
    (1.0, 1.0, 1.0, 3.0),    # ratio 1 / 2e-4 -> clipped to 5 -> clipped to max_mult
    (0.6, 1.0, -100.0, 0.5),  # ratio ~0.005 -> clipped to 0.1 -> 0.06 -> min_mult
    (1.0, -1.0, -0.5, 0.5),  # predicted worsening: negative ratio -> 0.1 -> min_mult
])
def test_adapt_step_multiplier(prev, pred, act, expected):
    assert adapt_step_multiplier(prev, pred, act) == pytest.approx(expected, rel=1e-12)


def test_adapt_step_multiplier_inner_clip():
    # ratio clipped to [0.1, 5] before multiplying: 5 * 0.2 = 1.0 (not 5000 * 0.2)
    assert adapt_step_multiplier(0.2, 1.0, 1.0, min_mult=0.01, max_mult=10.0) == \
        pytest.approx(1.0)
    assert adapt_step_multiplier(1.0, 1.0, -1000.0, min_mult=0.01, max_mult=10.0) == \
        pytest.approx(0.1)
