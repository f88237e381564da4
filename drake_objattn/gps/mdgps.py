"""Mirror-descent guided policy search (MDGPS), the algorithm (numpy + torch).

The problem (tasks/pour/gps.PourGpsProblem) supplies, per condition i:
``x0``, ``initial_controller(i, init_var)``, ``sample(i, policy, noise) ->
(X (T, n), U (T, m))``, ``linearize(i, X, U) -> (F, f)``, ``expand_cost(i,
X, U) -> (C, c)``, ``cost(i, X, U) -> (T,)`` and ``observations(i, X) ->
(O (T, d_o), dO/dx (T, d_o, n))``. No Drake here.

One iteration (Montgomery & Levine 2016; the reference code's
``AlgorithmMDGPS.iteration``):

1. sample N rollouts per condition from its local controller p_i(u|x)
   (pre-drawn time-smoothed noise);
2. local dynamics F_t, f_t: the problem's exact linearisation at the sample
   mean; dyn_cov_t: the samples' residual covariance about it (floored).
   With ``dynamics_mean_residual`` f_t is also shifted by the samples' mean
   residual, so the model passes through their mean transition: what the
   samples' world adds to the problem's model (the sweep's orange against
   an arm-only linearisation) enters the C-step instead of only its spread.
   On a toy whose constant force the model omits, the policy ends 1.03-1.16
   times the optimal cost with the shift and 1.62-1.80 without
   (tests/gps/test_mdgps.py). On the sweep (7 cm start, 8 iterations) the
   sample cost fell to 191 and the brush edge to 12.7 mm at 5 s, against
   364 and 16.0 mm after 4 iterations without it, and the last
   controllers swept 36/40 of their layouts (28/40 with the shipped
   recipe); the network's held-out success did not move (README,
   "Sweeping, measured"). Off by default: the recipes are unchanged;
3. linearise the global policy pi_theta(o(x)) at every sample with autograd
   (d pi/d o, times d o/d x), averaged over the samples per step:
   p_bar_i(u|x) = N(K_bar x + k_bar, Sigma_pi), with Sigma_pi = the inverse of
   the controllers' mean precision (diagonal, floored);
4. step size: from the predicted and actual cost improvement of the last
   step (kl_step.adapt_step_multiplier, clipped to [0.5, 3]);
5. C-step: KL-constrained LQR, KL(p_i || p_bar_i) <= epsilon = kl_step *
   multiplier * T (kl_step.kl_constrained_lqr: eta raised when Q_uu is not PD);
6. S-step: train pi_theta on (o, K_t x + k_t) of all samples, weighted by the
   new controllers' precision Sigma_t^{-1} (policy_training). Each sample
   state also enters displaced by the samples' own spread (a few copies, the
   observation moved by do/dx), labelled with the controller's action there,
   so the network sees the controllers' feedback K_t and not only their
   actions along five nearly identical rollouts. Measured on 4 conditions
   after 10 iterations: the policy's mouth error at 5 s was 31-113 mm
   without the displaced copies, 8-51 mm with 4 of them. The labelled data
   of every iteration is kept (DAgger-style aggregation).

Iteration 0 has no C-step: its samples come from the trajectory-optimisation
controllers and only teach the network (the reference's "init policy from
the initial controllers"). After it the samples come from the global policy
itself (the reference's ``sample_on_policy``, Montgomery & Levine's
on-policy MDGPS): the C-step's controller, KL-bounded around the policy's
linearisation, labels the states the policy actually visits. Sampling the
local controllers instead (``sample_on_policy=False``) was measured first:
the network fitted their samples (loss 0.03) yet drifted 10-70 mm off them
in its own rollouts, and the C-steps, pulled to it, raised the controllers'
cost from 89 to 360 in five iterations. A NaN anywhere stops the run with a
FloatingPointError naming the iteration and condition; covariances are
floored at ``min_cov``. The configuration and the saved state's form:
gps/mdgps_state.py.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from drake_objattn.gps.kl_step import adapt_step_multiplier, kl_constrained_lqr
from drake_objattn.gps.linear_gaussian import LinearGaussianPolicy
from drake_objattn.gps.lqr import expected_cost, forward_pass
from drake_objattn.gps.mdgps_state import (
    ConditionState,
    MdgpsConfig,
    condition_from_dict,
    to_arrays,
    to_tensors,
)
from drake_objattn.gps.noise import smoothed_noise


def _finite(name: str, array, iteration: int, condition: int) -> None:
    if not np.all(np.isfinite(array)):
        raise FloatingPointError(f"NaN or inf in {name} at MDGPS iteration {iteration}, "
                                 f"condition {condition}")


class Mdgps:
    """The loop; `state_dict`/`load_state_dict` make it resumable."""

    def __init__(self, problem, policy_net, config: MdgpsConfig, *, seed: int):
        import torch

        self.problem, self.net, self.config = problem, policy_net, config
        self.seed = int(seed)
        self.rng = np.random.default_rng([self.seed, 1])
        self.torch_gen = torch.Generator().manual_seed(self.seed)
        self.iteration = 0
        self.history: list[dict] = []
        self.dataset: list[tuple] = []  # (obs, targets, precisions) per iteration
        self.conditions = [ConditionState(problem.initial_controller(i, init_var=config.init_var))
                           for i in range(problem.num_conditions)]
        self.x0 = np.asarray(problem.x0, float)

    # -- sampling ---------------------------------------------------------------

    def on_policy(self) -> bool:
        return self.config.sample_on_policy and self.iteration > 0

    def sample_requests(self, conditions, policy_var=None, *, on_policy=None) -> list[tuple]:
        """The rollouts of one sampling step, noise drawn here in order
        (condition by condition, sample by sample): ('policy', i, noise) for
        the global policy (noise std sqrt(policy_var)) when on policy, else
        ('controller', i, controller, noise). `on_policy`: None = as the
        iteration says (on_policy())."""
        cfg = self.config
        on_policy = self.on_policy() if on_policy is None else on_policy
        requests = []
        for i in conditions:
            p = self.conditions[i].controller
            for _ in range(cfg.samples):
                z = smoothed_noise(self.rng, p.T, p.dU, smoothing_sigma=cfg.noise_smoothing)
                if on_policy:
                    requests.append(("policy", i, z * np.sqrt(policy_var) * cfg.policy_noise))
                else:
                    requests.append(("controller", i, p, np.einsum("tij,tj->ti", p.chol_cov, z)))
        return requests

    def run_requests(self, requests) -> list[tuple]:
        """[(X, U)] of `requests`: through the problem's `sample_batch` when it
        has one (it may run them in parallel; each result depends on its
        request alone), else one after the other."""
        if hasattr(self.problem, "sample_batch"):
            return self.problem.sample_batch(requests, self.net)
        out = []
        for request in requests:
            if request[0] == "policy":
                out.append(self.problem.sample_policy(request[1], self.net.act_on_observation,
                                                      request[2]))
            else:
                out.append(self.problem.sample(request[1], request[2], request[3]))
        return out

    def sample_condition(self, i: int, policy_var=None):
        """(X (N, T, n), U (N, T, m)) of N noisy rollouts of controller i, or
        of the global policy (noise std sqrt(policy_var)) when on policy."""
        results = self.run_requests(self.sample_requests([i], policy_var))
        return np.array([X for X, _ in results]), np.array([U for _, U in results])

    # -- local models -------------------------------------------------------------

    def local_dynamics(self, i: int, X, U, linearization=None):
        """(F, f, dyn_cov) at the sample mean, dyn_cov from the residuals
        (`linearization`: the (F, f) there, if already computed)."""
        Xm, Um = X.mean(axis=0), U.mean(axis=0)
        F, f = linearization if linearization is not None else self.problem.linearize(i, Xm, Um)
        n = X.shape[2]
        XU = np.concatenate([X, U], axis=2)[:, :-1]  # (N, T-1, n+m)
        pred = np.einsum("tij,ntj->nti", F, XU) + f[None]
        resid = X[:, 1:] - pred
        mean_resid = resid.mean(axis=0)
        if self.config.dynamics_mean_residual:
            f = f + mean_resid
        resid = resid - mean_resid[None]
        dyn_cov = np.einsum("nti,ntj->tij", resid, resid) / max(len(X) - 1, 1)
        dyn_cov = 0.5 * (dyn_cov + np.swapaxes(dyn_cov, 1, 2)) + self.config.min_dyn_cov * np.eye(n)
        return F, f, dyn_cov

    def policy_linearization(self, i: int, X, policy_var: np.ndarray, observed=None
                             ) -> LinearGaussianPolicy:
        """p_bar_i: the global policy linearised at the samples (autograd).
        `observed`: the samples' (o, do/dx), if already computed."""
        import torch

        N, T, n = X.shape
        if observed is None:
            observed = [self.problem.observations(i, X[s]) for s in range(N)]
        obs_list, Ds = zip(*observed)
        obs_t = torch.as_tensor(np.concatenate(obs_list), dtype=torch.float32)
        D = np.concatenate(Ds)  # (N T, d_o, n)
        self.net.eval()
        with torch.enable_grad():
            jac = torch.func.vmap(torch.func.jacrev(lambda o: self.net(o[None])[0]))(obs_t)
            with torch.no_grad():
                u = self.net(obs_t)
        J = jac.detach().double().numpy()  # (N T, m, d_o)
        Kx = np.einsum("bmo,bon->bmn", J, D).reshape(N, T, -1, n)
        k = u.double().numpy().reshape(N, T, -1) - np.einsum("stmk,stk->stm", Kx, X)
        K_bar, k_bar = Kx.mean(axis=0), k.mean(axis=0)
        cov = np.broadcast_to(np.diag(policy_var), (T, len(policy_var), len(policy_var)))
        return LinearGaussianPolicy.from_covariance(K_bar, k_bar, cov, min_cov=self.config.min_cov)

    def policy_variance(self) -> np.ndarray:
        """(m,) Sigma_pi diagonal: 1 / mean diagonal precision of the controllers."""
        prec = np.mean([np.diagonal(c.controller.inv_cov, axis1=1, axis2=2).mean(axis=0)
                        for c in self.conditions], axis=0)
        return np.maximum(1.0 / prec, self.config.min_policy_var)

    # -- one iteration ------------------------------------------------------------

    def run_iteration(self, progress=None) -> dict:
        from drake_objattn.gps.policy_training import labelled_states, train_weighted

        it, cfg, T = self.iteration, self.config, self.problem.T
        start = time.perf_counter()
        samples, observed = [], []  # observed[i][s] = (o, do/dx) of sample s
        pol_var = self.policy_variance()
        # Every condition's rollouts in one batch (the problem may run them in
        # parallel); the noise is drawn before, in the order of a serial loop.
        results = self.run_requests(self.sample_requests(range(self.problem.num_conditions),
                                                         pol_var))
        batches = [results[i * cfg.samples:(i + 1) * cfg.samples]
                   for i in range(self.problem.num_conditions)]
        # A global policy whose rollout diverged (policy_rollout ends it with
        # NaN) says nothing about its dynamics there: that condition is
        # sampled from its local controller instead, this iteration, and its
        # step multiplier falls (the last step made the policy worse).
        diverged = {i: sum(not np.all(np.isfinite(X)) for X, _ in batch)
                    for i, batch in enumerate(batches)}
        diverged = {i: k for i, k in diverged.items() if k and self.on_policy()}
        if diverged:
            fallback = self.run_requests(self.sample_requests(sorted(diverged), on_policy=False))
            for n, i in enumerate(sorted(diverged)):
                batches[i] = fallback[n * cfg.samples:(n + 1) * cfg.samples]
        for i, batch in enumerate(batches):
            X, U = np.array([X for X, _ in batch]), np.array([U for _, U in batch])
            _finite("samples", X, it, i)
            samples.append((X, U))
            observed.append([self.problem.observations(i, X[s]) for s in range(len(X))])
            if progress:
                progress()
        t_sample = time.perf_counter() - start
        row = {"iteration": it, "conditions": []}
        t_lqr = 0.0
        linearizations = [None] * len(samples)
        c_step = it > 0 and not cfg.freeze_controllers
        if c_step and hasattr(self.problem, "linearize_batch"):
            # Every condition's linearisation at its sample mean in one batch
            # (the problem may run them in parallel; each is a pure function
            # of its trajectory).
            t0 = time.perf_counter()
            linearizations = self.problem.linearize_batch(
                [(i, X.mean(axis=0), U.mean(axis=0)) for i, (X, U) in enumerate(samples)])
            t_lqr += time.perf_counter() - t0
            if hasattr(self.problem, "fit_dynamics"):
                # Rows of the model no simulator linearises (the sweep's
                # orange), fitted to every condition's samples at once.
                linearizations = self.problem.fit_dynamics(samples, linearizations)
        for i, (X, U) in enumerate(samples):
            cs = self.conditions[i]
            costs = np.array([self.problem.cost(i, X[s], U[s]).sum() for s in range(len(X))])
            info = {"condition": i, "cost": float(costs.mean())}
            x0 = self.start_state(i)
            if i in diverged:
                info["policy_diverged"] = int(diverged[i])
            if c_step:
                t0 = time.perf_counter()
                F, f, dyn_cov = self.local_dynamics(i, X, U, linearizations[i])
                Xm, Um = X.mean(0), U.mean(0)
                C, c = self.problem.expand_cost(i, Xm, Um)
                for name, arr in (("dynamics", F), ("dynamics", f), ("dyn_cov", dyn_cov),
                                  ("cost", C), ("cost", c)):
                    _finite(name, arr, it, i)
                p_bar = self.policy_linearization(i, X, pol_var, observed[i])
                _finite("policy linearisation", p_bar.K, it, i)
                if cs.prev_F is not None:
                    # Step adjustment. Off policy: the old and new controllers
                    # under the last model (predicted) and the new one
                    # (actual). On policy: the last C-step's predicted gain
                    # against the policy's measured sample costs.
                    if self.on_policy():
                        predicted = cs.prev_sample_cost - cs.predicted_cost
                        actual_gain = (-np.inf if i in diverged
                                       else cs.prev_sample_cost - info["cost"])
                        prev = None
                    else:
                        prev = self._expected_cost(cs.prev_F, cs.prev_f, cs.prev_dyn_cov,
                                                   cs.prev_C, cs.prev_c, cs.prev_controller, x0)
                        predicted = prev - cs.predicted_cost
                        actual_gain = prev - self._expected_cost(F, f, dyn_cov, C, c,
                                                                 cs.controller, x0)
                    cs.step_multiplier = adapt_step_multiplier(
                        cs.step_multiplier, predicted, actual_gain,
                        min_mult=cfg.min_step_multiplier, max_mult=cfg.max_step_multiplier)
                epsilon = cfg.kl_step * cs.step_multiplier * T
                new, eta, kl, lqr_info = kl_constrained_lqr(
                    F, f, dyn_cov, C, c, p_bar, x0, 1e-6 * np.eye(len(x0)),
                    epsilon=epsilon, min_cov=cfg.min_cov, condition=i)
                mu, sigma = forward_pass(F, f, dyn_cov, new, x0, 1e-6 * np.eye(len(x0)))
                cs.prev_F, cs.prev_f, cs.prev_dyn_cov, cs.prev_C, cs.prev_c = F, f, dyn_cov, C, c
                cs.prev_controller = cs.controller
                cs.predicted_cost = float(expected_cost(C, c, mu, sigma).sum())
                if self.on_policy():
                    # Predicted true cost (constants of the expansion restored
                    # by anchoring on the policy's measured mean cost).
                    mu_b, sigma_b = forward_pass(F, f, dyn_cov, p_bar, x0,
                                                 1e-6 * np.eye(len(x0)))
                    cs.predicted_cost = info["cost"] + cs.predicted_cost - float(
                        expected_cost(C, c, mu_b, sigma_b).sum())
                cs.prev_sample_cost = info["cost"]
                cs.controller = new
                info.update(kl=float(kl), epsilon=float(epsilon), eta=float(eta),
                            step_multiplier=float(cs.step_multiplier),
                            eta_raised=bool(lqr_info["eta_raised"]),
                            lqr_messages=lqr_info["messages"][-3:])
                t_lqr += time.perf_counter() - t0
            row["conditions"].append(info)
        # S-step: precision-weighted supervised learning on every sample.
        t0 = time.perf_counter()
        obs, targets, precisions = labelled_states(
            samples, observed, [c.controller for c in self.conditions], augment=cfg.augment,
            min_q=cfg.augment_min_q, min_v=cfg.augment_min_v, rng=self.rng,
            displaced=getattr(self.problem, "displaced_states", None),
            floors=(self.problem.displacement_floors(cfg.augment_min_q, cfg.augment_min_v)
                    if hasattr(self.problem, "displacement_floors") else None))
        if it == 0:
            self._set_normalization(obs, targets)
        if cfg.aggregate:
            # DAgger-style: keep every iteration's labelled states.
            self.dataset.append((obs, targets, precisions))
            obs, targets, precisions = (np.concatenate(parts) for parts in zip(*self.dataset))
        loss = train_weighted(self.net, obs, targets, precisions,
                              steps=cfg.first_train_steps if it == 0 else cfg.train_steps,
                              batch_size=cfg.batch_size, lr=cfg.learning_rate,
                              weight_decay=cfg.weight_decay, generator=self.torch_gen,
                              isotropic_weight=cfg.isotropic_weight)
        t_train = time.perf_counter() - t0
        row.update(cost=float(np.mean([c["cost"] for c in row["conditions"]])),
                   policy_loss=float(loss), seconds={"sample": round(t_sample, 2),
                                                     "lqr": round(t_lqr, 2),
                                                     "train": round(t_train, 2)})
        kls = [c["kl"] for c in row["conditions"] if "kl" in c]
        if kls:
            row["kl"] = float(np.mean(kls))
            row["step_multiplier"] = float(np.mean([c["step_multiplier"]
                                                    for c in row["conditions"]]))
        self.history.append(row)
        self.iteration += 1
        return row

    def _expected_cost(self, F, f, dyn_cov, C, c, controller, x0) -> float:
        n = F.shape[1]
        mu, sigma = forward_pass(F, f, dyn_cov, controller, x0, 1e-6 * np.eye(n))
        return float(expected_cost(C, c, mu, sigma).sum())

    def start_state(self, i: int) -> np.ndarray:
        """Condition i's start state: the problem's `condition_x0(i)` where the
        state holds more than the arm (the sweep's objects differ per
        condition), else x0."""
        if hasattr(self.problem, "condition_x0"):
            return np.asarray(self.problem.condition_x0(i), float)
        return self.x0

    def _set_normalization(self, obs, targets) -> None:
        mean, std = obs.mean(axis=0), obs.std(axis=0)
        std = np.where(std < 1e-3, 1.0, std)  # constant inputs (one mug position) pass as is
        scale = np.maximum(np.abs(targets).std(axis=0), 0.05)
        self.net.set_normalization(mean, std, scale)

    # -- resume -------------------------------------------------------------------

    def state_dict(self) -> dict:
        """Plain containers and tensors only (loads with weights_only=True)."""
        return {"iteration": self.iteration, "history": to_tensors(self.history),
                "rng": self.rng.bit_generator.state, "torch_gen": self.torch_gen.get_state(),
                "net": {k: v.detach().clone() for k, v in self.net.state_dict().items()},
                "conditions": to_tensors([dataclasses.asdict(c) for c in self.conditions]),
                "dataset": to_tensors([list(d) for d in self.dataset]),
                "seed": self.seed, "config": dataclasses.asdict(self.config)}

    def load_state_dict(self, state: dict) -> None:
        mine = {k: v for k, v in dataclasses.asdict(self.config).items() if k != "iterations"}
        # A state saved before a field existed was made with its default.
        defaults = dataclasses.asdict(MdgpsConfig())
        theirs = {k: v for k, v in {**defaults, **dict(state.get("config", {}))}.items()
                  if k != "iterations"}
        if state.get("seed") != self.seed or mine != theirs:
            raise ValueError("the saved GPS state was made with another seed or config; "
                             "delete it or use the same options (only the number of "
                             "iterations may change)")
        self.iteration = int(state["iteration"])
        self.history = to_arrays(state["history"])
        self.rng.bit_generator.state = state["rng"]
        self.torch_gen.set_state(state["torch_gen"])
        self.net.load_state_dict(state["net"])
        self.conditions = [condition_from_dict(d) for d in to_arrays(state["conditions"])]
        self.dataset = [tuple(d) for d in to_arrays(state["dataset"])]
