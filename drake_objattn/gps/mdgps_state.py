"""What MDGPS (gps/mdgps.py) keeps between iterations and on disk: its
configuration, the state of each condition i (its local controller p_i(u|x)
and the last C-step's model), and the plain-container form of a saved state
(numpy arrays as float64 tensors, so it loads with weights_only=True)."""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_objattn.gps.linear_gaussian import LinearGaussianPolicy

__all__ = ["ConditionState", "MdgpsConfig", "condition_from_dict", "saved_controllers",
           "to_arrays", "to_tensors"]


@dataclasses.dataclass(frozen=True)
class MdgpsConfig:
    """Defaults as in the reference code (FACTS.md) where they worked here:
    5 samples, step multiplier in [0.5, 3], Adam 1e-3, batch 256. Not its
    weight decay 5e-3: in Adam the L2 gradient is normalised with the data
    gradient, so once the fit is good it dominates and holds the network
    back (the reference's 5e-3 is for plain SGD). Measured (pour, 8
    conditions, 20 iterations, the noise-free policy on the arm-only plant):
    the bottle mouth's error at 5 s, median over the conditions, 23.6 mm at
    5e-3, 5.9 mm at 1e-5 (the sweep's brush edge 34.9 -> 9.7 mm); closed
    loop, 7 mugs x 16 held-out positions: 96/112 -> 100/112 pours, tall_green
    4/16 -> 14/16. Changed after measuring (4 conditions, pour): kl_step 2 (1 moved the on-policy controllers too little, 5 and 20
    oscillated), 1000 training steps per iteration on the aggregated data
    set, on-policy noise at 0.1 sqrt(Sigma_pi); 20 iterations instead of 12
    for the pour that empties the bottle (8 conditions; brown, pink and white
    mugs at 8 held-out positions: 6.12 -> 6.67 of 8 almonds in the mug, 23/24
    -> 24/24 pours)."""

    iterations: int = 20
    samples: int = 5
    kl_step: float = 2.0
    min_step_multiplier: float = 0.5
    max_step_multiplier: float = 3.0
    init_var: float = 0.2  # initial controller covariance [(N m)^2], largest joint
    noise_smoothing: float = 1.0  # steps (gaussian filter sigma)
    min_cov: float = 1e-6
    min_dyn_cov: float = 1e-8
    min_policy_var: float = 1e-4
    augment: int = 4  # displaced copies of every sample state for the S-step
    augment_min_q: float = 0.01  # [rad] floor of the displacement's spread
    augment_min_v: float = 0.05  # [rad/s]
    isotropic_weight: float = 1.0  # plain squared-error term of the S-step
    sample_on_policy: bool = True  # after iteration 0, sample the global policy
    policy_noise: float = 0.1  # on-policy noise std, in units of sqrt(Sigma_pi)
    aggregate: bool = True  # the S-step trains on every iteration's labels so far
    train_steps: int = 1000
    first_train_steps: int = 3000
    batch_size: int = 256
    learning_rate: float = 1e-3
    weight_decay: float = 1e-5
    #: f_t shifted by the samples' mean residual about the linearisation,
    #: so the local model passes through their mean transition (see
    #: `local_dynamics`). False: the residuals only give dyn_cov.
    dynamics_mean_residual: bool = False
    #: No C-step: the initial linear-Gaussian controllers stay the teacher,
    #: and after iteration 0 they label the states the global policy visits
    #: itself (on-policy samples, aggregated): DAgger with the local
    #: controllers' feedback (u = K_t x + k_t) as the expert's action.
    freeze_controllers: bool = False

    def __post_init__(self):
        for name in ("iterations", "samples", "train_steps", "first_train_steps", "batch_size"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"MdgpsConfig.{name}={value!r} must be a positive integer")
        for name in ("kl_step", "init_var", "min_cov", "learning_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MdgpsConfig.{name}={getattr(self, name)!r} must be > 0")
        if not 0 < self.min_step_multiplier <= self.max_step_multiplier:
            raise ValueError("need 0 < min_step_multiplier <= max_step_multiplier")


@dataclasses.dataclass
class ConditionState:
    """What MDGPS keeps per condition between iterations."""

    controller: LinearGaussianPolicy
    step_multiplier: float = 1.0
    # The last C-step's model, to judge the next step (None before the first).
    prev_F: np.ndarray | None = None
    prev_f: np.ndarray | None = None
    prev_dyn_cov: np.ndarray | None = None
    prev_C: np.ndarray | None = None
    prev_c: np.ndarray | None = None
    prev_controller: LinearGaussianPolicy | None = None
    predicted_cost: float | None = None  # E[cost] of `controller` under the prev model
    prev_sample_cost: float | None = None  # mean sample cost of the last iteration


def to_tensors(value):
    """numpy arrays -> float64 tensors, numpy scalars -> Python, recursively."""
    import torch

    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.array(value, dtype=np.float64))
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: to_tensors(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_tensors(v) for v in value]
    return value


def to_arrays(value):
    """The inverse of `to_tensors`."""
    import torch

    if isinstance(value, torch.Tensor):
        return value.numpy()
    if isinstance(value, dict):
        return {k: to_arrays(v) for k, v in value.items()}
    if isinstance(value, list):
        return [to_arrays(v) for v in value]
    return value


def saved_controllers(state: dict) -> list[LinearGaussianPolicy]:
    """The local controllers p_i(u|x) a `Mdgps.state_dict()` holds, per
    condition: the last C-step's (the initial ones before the first)."""
    return [condition_from_dict(d).controller for d in to_arrays(state["conditions"])]


def condition_from_dict(d: dict) -> ConditionState:
    def policy(p):
        return None if p is None else LinearGaussianPolicy(**p)

    d = dict(d)
    d["controller"] = policy(d["controller"])
    d["prev_controller"] = policy(d["prev_controller"])
    return ConditionState(**d)
