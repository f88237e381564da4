"""The S-step of MDGPS: precision-weighted regression of the global policy
onto the local controllers' actions (torch only).

    L(theta) = mean_b (pi_theta(o_b) - u_b)^T P_b (pi_theta(o_b) - u_b)

with P_b the local controller's precision Sigma_t^{-1} at the sample's step,
balanced across joints: P_b[i, j] / sqrt(d_i d_j), d_j the data set's mean
P[j, j], so that every torque's error counts in N m alike, as in plain
regression, and the precision says only where in time and in which joint
combinations the controllers are sure; `isotropic_weight` adds that much
plain squared error (the precision's near-null directions are the arm's
null-space torques, which the network must still get roughly right or the
arm drifts off its training states). Without the balance the
light wrist joints, whose LQR covariance is ~50x smaller, take all the
weight and the network never learns the shoulder torques (measured: RMS
shoulder error 3.1 N m on 3.4 N m targets after 3000 steps).
Adam with L2 weight decay, minibatches drawn with the caller's generator.
The labelled states of one iteration: `labelled_states`.
"""

from __future__ import annotations

import numpy as np
import torch


def labelled_states(samples, observed, controllers, *, augment: int, min_q: float,
                    min_v: float, rng: np.random.Generator, displaced=None, floors=None):
    """(obs, targets, precisions) of one MDGPS iteration, concatenated over the
    conditions i, their samples s and the copies of each: `samples[i]` is
    (X (N, T, n), U), `observed[i][s]` the (o, do/dx) of sample s and
    `controllers[i]` the condition's new local controller p_i. Each sample
    enters as it is, then `augment` times displaced by d ~ N(0, spread^2)
    (the condition's samples' std per state entry, floored at `min_q` for the
    first half of x, the joint angles, and `min_v` for the second), labelled
    with the controller's action K_t (x + d) + k_t and its precision; the
    copy's observation is o(x) + do/dx d. `displaced` (n,) bool: only those
    entries of x are displaced (None: all); `floors` (n,): the spread's
    floor per entry (None: `min_q` for the first half of x, `min_v` for
    the second)."""
    obs, targets, precisions = [], [], []
    for (X, _), seen, p in zip(samples, observed, controllers):
        n = X.shape[2]
        floor = (np.concatenate([np.full(n // 2, min_q), np.full(n - n // 2, min_v)])
                 if floors is None else np.asarray(floors, float))
        spread = np.maximum(X.std(axis=0), floor)
        if displaced is not None:
            spread = spread * np.asarray(displaced, bool)
        for s in range(len(X)):
            obs_t, D = seen[s]
            # The sample itself, then `augment` copies of it displaced by
            # the samples' spread: the controller's action there teaches
            # the network the feedback K_t (o(x + d) ~ o(x) + do/dx d).
            for a in range(augment + 1):
                d = 0.0 if a == 0 else rng.standard_normal(X[s].shape) * spread
                Xa = X[s] + d
                obs.append(obs_t if a == 0 else obs_t + np.einsum("tok,tk->to", D, d))
                targets.append(np.einsum("tmn,tn->tm", p.K, Xa) + p.k)
                precisions.append(p.inv_cov)
    return tuple(map(np.concatenate, (obs, targets, precisions)))


def train_weighted(net, obs, targets, precisions, *, steps: int, batch_size: int, lr: float,
                   weight_decay: float, generator: torch.Generator,
                   isotropic_weight: float = 0.0) -> float:
    """Trains `net` in place; returns the mean loss of the last 50 steps."""
    obs = torch.as_tensor(np.asarray(obs), dtype=torch.float32)
    targets = torch.as_tensor(np.asarray(targets), dtype=torch.float32)
    P = torch.as_tensor(np.asarray(precisions), dtype=torch.float32)
    B = len(obs)
    if not (len(targets) == len(P) == B) or B == 0:
        raise ValueError(f"obs ({len(obs)}), targets ({len(targets)}) and precisions ({len(P)}) "
                         "must have the same non-zero length")
    if not (torch.isfinite(obs).all() and torch.isfinite(targets).all() and torch.isfinite(P).all()):
        raise FloatingPointError("non-finite observations, targets or precisions for policy training")
    d = torch.diagonal(P, dim1=1, dim2=2).mean(dim=0)
    if not bool((d > 0).all()):
        raise ValueError("precision matrices must have a positive diagonal")
    P = P / torch.sqrt(d[:, None] * d[None, :])
    if isotropic_weight:
        P = P + isotropic_weight * torch.eye(len(d))
    optimizer = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=weight_decay)
    net.train()
    recent = []
    for _ in range(int(steps)):
        idx = torch.randint(0, B, (min(batch_size, B),), generator=generator)
        err = net(obs[idx]) - targets[idx]
        loss = torch.einsum("bi,bij,bj->b", err, P[idx], err).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        recent.append(loss.item())
        recent = recent[-50:]
    net.eval()
    if not np.isfinite(recent[-1]):
        raise FloatingPointError("policy training diverged (non-finite loss)")
    return float(np.mean(recent))
