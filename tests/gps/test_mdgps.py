"""MDGPS on a problem with a known answer: seven damped unit masses, linear
dynamics, quadratic cost (no Drake). The optimum is the finite-horizon LQR
controller (a Riccati recursion written out here); the algorithm must bring the
global policy's cost to within a few percent of it, stay finite, and be a pure
function of its seed."""

import dataclasses

import numpy as np
import pytest
import torch

from drake_objattn.gps.linear_gaussian import LinearGaussianPolicy
from drake_objattn.gps.lqr import lqr_backward
from drake_objattn.gps.mdgps import Mdgps
from drake_objattn.gps.mdgps_state import MdgpsConfig
from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet

DT, T = 0.05, 30


class ToyProblem:
    """x = (q, v) of 7 unit masses with damping 1; the cost pulls q to
    `goal` (per condition), with a small torque penalty."""

    dX, dU = 14, 7

    def __init__(self, goals):
        self.T, self.goals = T, [np.asarray(g, float) for g in goals]
        self.num_conditions = len(goals)
        self.x0 = np.zeros(14)
        A = np.eye(14)
        A[:7, 7:] = DT * np.eye(7)
        A[7:, 7:] = (1 - DT) * np.eye(7)
        B = np.zeros((14, 7))
        B[7:] = DT * np.eye(7)
        self.F = np.hstack([A, B])

    def step(self, x, u):
        return self.F @ np.concatenate([x, u])

    def initial_controller(self, i, *, init_var):
        F, f = self.linearize(i, None, None)
        C, c = self.expand_cost(i, None, None)
        policy, _ = lqr_backward(F, f, C, c)
        cov = np.broadcast_to(init_var * np.eye(7), (T, 7, 7))
        return LinearGaussianPolicy.from_covariance(policy.K, policy.k, cov)

    def _rollout(self, control):
        X, U = np.zeros((T, 14)), np.zeros((T, 7))
        x = self.x0.copy()
        for t in range(T):
            u = control(t, x)
            X[t], U[t] = x, u
            x = self.step(x, u)
        return X, U

    def sample(self, i, policy, noise=None):
        noise = np.zeros((T, 7)) if noise is None else noise
        return self._rollout(lambda t, x: policy.K[t] @ x + policy.k[t] + noise[t])

    def sample_policy(self, i, act, noise=None):
        noise = np.zeros((T, 7)) if noise is None else noise
        return self._rollout(lambda t, x: act(self.observations(i, x[None].repeat(T, 0))[0][t])
                             + noise[t])

    def linearize(self, i, X, U):
        return np.repeat(self.F[None], T - 1, 0), np.zeros((T - 1, 14))

    def _weights(self):
        H = np.zeros((21, 21))
        H[:7, :7] = 2 * 10.0 * np.eye(7)
        H[14:, 14:] = 2 * 0.01 * np.eye(7)
        return H

    def expand_cost(self, i, X, U):
        H = self._weights()
        target = np.concatenate([self.goals[i], np.zeros(14)])
        return np.repeat(H[None], T, 0), np.repeat((-H @ target)[None], T, 0)

    def cost(self, i, X, U):
        return 10.0 * np.sum((X[:, :7] - self.goals[i]) ** 2, 1) + 0.01 * np.sum(U ** 2, 1)

    def observations(self, i, X):
        """o = (q, v, 3 zeros, 3 zeros, nu = goal's first 4 entries)."""
        obs = np.hstack([X, np.zeros((len(X), 6)), np.repeat(self.goals[i][None, :4], len(X), 0)])
        D = np.zeros((len(X), 24, 14))
        D[:, :14] = np.eye(14)
        return obs, D


CONFIG = MdgpsConfig(iterations=4, samples=3, first_train_steps=400, train_steps=150,
                     batch_size=128)


class ResistedToyProblem(ToyProblem):
    """The toy with a constant force on every mass, against the goal (an
    orange resisting the brush), that `linearize` does not model: the sweep's
    arm-only linearisation of rollouts in the contact world."""

    FORCE = 1.5

    def __init__(self, goals):
        super().__init__(goals)
        self.drifts = [np.concatenate([np.zeros(7), -DT * self.FORCE * np.sign(g)])
                       for g in self.goals]
        self._i = 0

    def sample(self, i, policy, noise=None):
        self._i = i
        return super().sample(i, policy, noise)

    def sample_policy(self, i, act, noise=None):
        self._i = i
        return super().sample_policy(i, act, noise)

    def step(self, x, u):
        return super().step(x, u) + self.drifts[self._i]


def riccati_optimal_cost(problem, i):
    """The minimum of sum_t cost(x_t, u_t) from x0 for condition i: the
    time-varying LQR controller from a backward Riccati recursion on the
    toy's own (A, B, drift, goal, weights), rolled out and costed.
    Independent of gps.lqr."""
    A, B = problem.F[:, :14], problem.F[:, 14:]
    d = getattr(problem, "drifts", [np.zeros(14)] * (i + 1))[i]
    if hasattr(problem, "_i"):
        problem._i = i
    Wq, Wu = 10.0 * np.eye(7), 0.01 * np.eye(7)
    Qx = np.zeros((14, 14))
    Qx[:7, :7] = 2 * Wq
    qx = np.concatenate([-2 * Wq @ problem.goals[i], np.zeros(7)])
    Ru = 2 * Wu
    P, p = np.zeros((14, 14)), np.zeros(14)  # V_T = 0 (x_T is not costed)
    gains = []
    for _ in range(T):
        Quu = Ru + B.T @ P @ B
        Qux = B.T @ P @ A
        qu = B.T @ (p + P @ d)
        K = -np.linalg.solve(Quu, Qux)
        k = -np.linalg.solve(Quu, qu)
        gains.append((K, k))
        Qxx = Qx + A.T @ P @ A
        P = Qxx + Qux.T @ K
        p = qx + A.T @ (p + P @ d) + Qux.T @ k
    gains.reverse()
    X, U = problem._rollout(lambda t, x: gains[t][0] @ x + gains[t][1])
    return problem.cost(i, X, U).sum()


def test_riccati_optimum_agrees_with_the_project_lqr_and_beats_perturbations():
    problem = ToyProblem([np.full(7, 0.3), np.full(7, -0.2)])
    rng = np.random.default_rng(0)
    for i in range(problem.num_conditions):
        best = riccati_optimal_cost(problem, i)
        F, f = problem.linearize(i, None, None)
        C, c = problem.expand_cost(i, None, None)
        policy, _ = lqr_backward(F, f, C, c)
        X, U = problem.sample(i, policy)
        np.testing.assert_allclose(problem.cost(i, X, U).sum(), best, rtol=1e-9)
        for _ in range(3):  # any other open-loop torques cost more
            noise = 0.05 * rng.standard_normal((T, 7))
            assert problem.cost(i, *problem.sample(i, policy, noise)).sum() > best


def _policy_cost(problem, net):
    return sum(problem.cost(i, *problem.sample_policy(i, net.act_on_observation)).sum()
               for i in range(problem.num_conditions))


def _run(seed, iterations=CONFIG.iterations, problem_class=ToyProblem, **config):
    torch.set_num_threads(1)
    problem = problem_class([np.full(7, 0.3), np.full(7, -0.2)])
    net = PolicyNet(PolicyConfig(num_vectors=1), generator=torch.Generator().manual_seed(seed))
    gps = Mdgps(problem, net, dataclasses.replace(CONFIG, iterations=iterations, **config),
                seed=seed)
    rows = [gps.run_iteration() for _ in range(iterations)]
    return problem, net, gps, rows


def test_mdgps_global_policy_reaches_the_lqr_optimum():
    problem, net, gps, rows = _run(0)
    for i in range(problem.num_conditions):
        best = riccati_optimal_cost(problem, i)
        cost = problem.cost(i, *problem.sample_policy(i, net.act_on_observation)).sum()
        # Measured: 0.4 % and 1.6 % above the optimum after 4 iterations.
        assert best * (1 - 1e-9) <= cost <= 1.03 * best, (i, cost, best)
    untrained = PolicyNet(PolicyConfig(num_vectors=1), generator=torch.Generator().manual_seed(0))
    untrained.set_normalization(net.obs_mean, net.obs_std, net.act_scale)
    assert _policy_cost(problem, net) < 0.5 * _policy_cost(problem, untrained)
    for row in rows[1:]:
        for cond in row["conditions"]:
            assert np.isfinite(cond["kl"]) and cond["kl"] <= 1.1 * cond["epsilon"]
            assert 0.5 <= cond["step_multiplier"] <= 3.0
    assert [r["iteration"] for r in rows] == list(range(CONFIG.iterations))


def test_same_seed_same_policy_and_resume_matches():
    _, net_a, gps_a, _ = _run(3, iterations=2)
    _, net_b, _, _ = _run(3, iterations=2)
    for (k, a), b in zip(net_a.state_dict().items(), net_b.state_dict().values()):
        assert torch.equal(a, b), k
    # Resume: iteration 0 in one object, its state loaded into a fresh one.
    _, _, gps_c, _ = _run(3, iterations=1)
    problem = ToyProblem([np.full(7, 0.3), np.full(7, -0.2)])
    net_d = PolicyNet(PolicyConfig(num_vectors=1), generator=torch.Generator().manual_seed(3))
    gps_d = Mdgps(problem, net_d, dataclasses.replace(CONFIG, iterations=2), seed=3)
    state = gps_c.state_dict()
    state["config"] = dataclasses.asdict(gps_d.config)
    gps_d.load_state_dict(state)
    gps_d.run_iteration()
    for (k, a), b in zip(net_a.state_dict().items(), net_d.state_dict().values()):
        assert torch.equal(a, b), k


def test_other_seed_other_policy():
    _, net_a, _, _ = _run(1, iterations=1)
    _, net_b, _, _ = _run(2, iterations=1)
    assert not torch.equal(net_a.mlp[0].weight, net_b.mlp[0].weight)


def test_state_from_another_config_is_refused():
    _, _, gps, _ = _run(0, iterations=1)
    problem = ToyProblem([np.full(7, 0.3), np.full(7, -0.2)])
    net = PolicyNet(PolicyConfig(num_vectors=1))
    other = Mdgps(problem, net, dataclasses.replace(CONFIG, samples=4), seed=0)
    with pytest.raises(ValueError, match="another seed or config"):
        other.load_state_dict(gps.state_dict())


def test_nan_samples_stop_with_iteration_and_condition():
    problem = ToyProblem([np.full(7, 0.3)])
    net = PolicyNet(PolicyConfig(num_vectors=1))
    gps = Mdgps(problem, net, CONFIG, seed=0)
    problem.sample = lambda i, policy, noise=None: (np.full((T, 14), np.nan), np.zeros((T, 7)))
    with pytest.raises(FloatingPointError, match="iteration 0, condition 0"):
        gps.run_iteration()


def test_a_diverged_policy_rollout_falls_back_to_the_local_controller():
    """On policy (iteration 2), condition 0's global-policy rollouts come back
    diverged (NaN tails, as policy_rollout ends them): the iteration still
    completes, condition 0 is sampled from its local controller instead (its
    samples finite, its row says how many diverged) and its step multiplier
    falls to the floor; condition 1 is untouched."""
    problem = ToyProblem([np.full(7, 0.3), np.full(7, -0.2)])
    net = PolicyNet(PolicyConfig(num_vectors=1), generator=torch.Generator().manual_seed(0))
    gps = Mdgps(problem, net, dataclasses.replace(CONFIG, iterations=3), seed=0)
    gps.run_iteration()
    gps.run_iteration()
    real = problem.sample_policy

    def diverging(i, act, noise=None):
        X, U = real(i, act, noise)
        if i == 0:
            X[10:], U[10:] = np.nan, np.nan
        return X, U

    problem.sample_policy = diverging
    used = []
    real_sample = problem.sample
    problem.sample = lambda i, policy, noise=None: (used.append(i), real_sample(i, policy, noise))[1]
    row = gps.run_iteration()
    assert used == [0] * CONFIG.samples
    first, second = row["conditions"]
    assert first["policy_diverged"] == CONFIG.samples and "policy_diverged" not in second
    assert first["step_multiplier"] == CONFIG.min_step_multiplier
    assert np.isfinite(first["cost"]) and np.isfinite(first["kl"])


def test_policy_rollout_ends_a_runaway_arm_with_nan():
    """The real arm-only PR2 plant under the full 30 N m on the forearm roll
    (an early global policy did this): the joint passes DIVERGED_SPEED and the
    rollout ends there, its remaining rows NaN, where Drake's solver would
    later fail on the runaway state."""
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.pour.kinematics import ArmKinematics
    from drake_objattn.tasks.pour.sampling import DIVERGED_SPEED, policy_rollout
    from drake_objattn.world.arm_dynamics import ArmStepModel

    scenario = load_scenario(text="held: {kind: none}\nobjects: []\n")
    kinematics, dynamics = ArmKinematics(scenario), ArmStepModel(scenario, control_dt=DT)
    x0 = np.zeros(14)
    x0[:7] = [-0.5, 0.3, -1.0, -1.2, 0.0, -0.8, 0.0]
    torque = np.zeros(7)
    torque[4] = 30.0
    X, U = policy_rollout(kinematics, dynamics, x0, np.zeros((20, 4)), lambda o: torque,
                          horizon=20)
    ended = np.flatnonzero(~np.isfinite(X).all(axis=1))
    assert 0 < len(ended) < 20 and (ended == np.arange(ended[0], 20)).all()
    assert np.isnan(U[ended]).all()
    assert np.abs(X[: ended[0], 7:]).max() <= DIVERGED_SPEED


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="samples"):
        MdgpsConfig(samples=0)
    with pytest.raises(ValueError, match="kl_step"):
        MdgpsConfig(kl_step=0.0)


def test_the_samples_mean_residual_in_the_dynamics_brings_a_resisted_policy_to_the_optimum():
    # A force the linearisation does not know (the orange against the
    # brush): with f_t shifted through the samples' mean transition the
    # C-step plans against it. Measured after 4 iterations, seed 0: 1.03 and
    # 1.16 times the optimum with the shift, 1.62 and 1.80 without (the
    # controllers track a goal the force keeps them from).
    for shift, lo, hi in ((True, 1.0, 1.25), (False, 1.4, np.inf)):
        problem, net, _, _ = _run(0, problem_class=ResistedToyProblem,
                                  dynamics_mean_residual=shift)
        for i in range(problem.num_conditions):
            best = riccati_optimal_cost(problem, i)
            problem._i = i
            cost = problem.cost(i, *problem.sample_policy(i, net.act_on_observation)).sum()
            assert lo * best * (1 - 1e-9) <= cost <= hi * best, (shift, i, cost / best)


def test_a_state_saved_before_the_mean_residual_option_resumes_with_its_default():
    _, _, gps, _ = _run(0, iterations=1)
    state = gps.state_dict()
    del state["config"]["dynamics_mean_residual"]
    problem = ToyProblem([np.full(7, 0.3), np.full(7, -0.2)])
    fresh = Mdgps(problem, PolicyNet(PolicyConfig(num_vectors=1)),
                  dataclasses.replace(CONFIG, iterations=2), seed=0)
    fresh.load_state_dict(state)
    assert fresh.iteration == 1
    shifted = Mdgps(problem, PolicyNet(PolicyConfig(num_vectors=1)),
                    dataclasses.replace(CONFIG, dynamics_mean_residual=True), seed=0)
    with pytest.raises(ValueError, match="another seed or config"):
        shifted.load_state_dict(state)


def test_saved_controllers_are_the_states_last_c_step_controllers():
    from drake_objattn.gps.mdgps_state import saved_controllers

    _, _, gps, _ = _run(0, iterations=2)
    saved = saved_controllers(gps.state_dict())
    assert len(saved) == len(gps.conditions) == 2
    for mine, theirs in zip(saved, gps.conditions):
        np.testing.assert_array_equal(mine.K, theirs.controller.K)
        np.testing.assert_array_equal(mine.k, theirs.controller.k)
        np.testing.assert_array_equal(mine.chol_cov, theirs.controller.chol_cov)


def test_frozen_controllers_label_the_policys_own_states_and_stay_the_initial_ones():
    """freeze_controllers: no C-step, so the controllers after 3 iterations
    are the initial ones (here the LQR optimum itself), the later
    iterations sample the policy and their labels are the controllers'
    actions at the policy's states; the policy reaches the optimum."""
    problem, net, gps, rows = _run(0, iterations=3, freeze_controllers=True)
    for i, cs in enumerate(gps.conditions):
        first = problem.initial_controller(i, init_var=CONFIG.init_var)
        np.testing.assert_array_equal(cs.controller.K, first.K)
        np.testing.assert_array_equal(cs.controller.k, first.k)
    assert all("kl" not in c for row in rows for c in row["conditions"])
    assert len(gps.dataset) == 3 and gps.on_policy()
    for i in range(problem.num_conditions):
        best = riccati_optimal_cost(problem, i)
        cost = problem.cost(i, *problem.sample_policy(i, net.act_on_observation)).sum()
        assert best * (1 - 1e-9) <= cost <= 1.05 * best, (i, cost, best)
