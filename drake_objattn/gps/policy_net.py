"""The global policy pi_theta of guided policy search (torch only).

A 4x80 ReLU MLP from the observation o = (q, v, tool position, tool
velocity, nu) to the 7 PR2 arm torques, nu being the hard-argmax boxes
(x0, y0, x1, y1 in [0, 1]) of the frozen task-specific attention, one per
attention vector. The no-vision baseline is the same network with nu left
out (num_vectors = 0). The raw-pixel baseline (Levine et al. 2016) sees
the 64 numbers of the frozen conv layers' 32 spatial-softmax feature points
(perception/raw_pixels.py) instead of nu (num_vectors = 0, feature_dim = 64),
through 2 layers of 40 (hidden = (40, 40)). Inputs and outputs are normalised with statistics
stored in the model, so a saved policy is used exactly as trained.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from drake_objattn.torch_io import save_payload, torch_load

FORMAT = "drake_objattn.policy/1"
ROBOT_FEATURES = 20  # q (7), v (7), tool position (3), tool velocity (3)
BOX_DIM = 4


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    num_vectors: int = 1  # attention vectors feeding nu; 0 = no vision
    hidden: tuple = (80, 80, 80, 80)
    num_torques: int = 7
    # Raw-pixel feature points the policy sees (2 per point; 0 = none).
    feature_dim: int = 0

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        if (self.num_vectors < 0 or self.num_torques < 1 or not self.hidden
                or self.feature_dim < 0 or (self.feature_dim and self.num_vectors)):
            raise ValueError(f"bad PolicyConfig {self!r}")

    @property
    def obs_dim(self) -> int:
        return ROBOT_FEATURES + BOX_DIM * self.num_vectors + self.feature_dim

    @property
    def raw_pixels(self) -> bool:
        return self.feature_dim > 0


class PolicyNet(nn.Module):
    """o -> u: the 4x80 MLP with stored normalisation."""

    def __init__(self, config: PolicyConfig | None = None, *,
                 generator: torch.Generator | None = None):
        super().__init__()
        self.config = config = config or PolicyConfig()
        widths = [config.obs_dim, *config.hidden, config.num_torques]
        layers = []
        for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
            linear = nn.Linear(a, b)
            with torch.no_grad():
                bound = 1.0 / np.sqrt(a)
                linear.weight.uniform_(-bound, bound, generator=generator)
                linear.bias.uniform_(-bound, bound, generator=generator)
            layers.append(linear)
            if i < len(widths) - 2:
                layers.append(nn.ReLU())
        self.mlp = nn.Sequential(*layers)
        self.register_buffer("obs_mean", torch.zeros(config.obs_dim))
        self.register_buffer("obs_std", torch.ones(config.obs_dim))
        self.register_buffer("act_scale", torch.ones(config.num_torques))
        self.extra: dict = {}
        self.eval()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, obs_dim) raw observations -> (B, 7) torques [N m]."""
        return self.mlp((obs - self.obs_mean) / self.obs_std) * self.act_scale

    def set_normalization(self, obs_mean, obs_std, act_scale) -> None:
        with torch.no_grad():
            self.obs_mean.copy_(torch.as_tensor(obs_mean, dtype=torch.float32))
            self.obs_std.copy_(torch.clamp(torch.as_tensor(obs_std, dtype=torch.float32), min=1e-6))
            self.act_scale.copy_(torch.as_tensor(act_scale, dtype=torch.float32))

    def act(self, robot_features: np.ndarray, nu_boxes: np.ndarray,
            feature_points: np.ndarray | None = None) -> np.ndarray:
        """One observation, given as its parts -> (7,) float64 torques."""
        return self.act_on_observation(observation(robot_features, nu_boxes, self.config,
                                                   feature_points))

    @torch.no_grad()
    def act_on_observation(self, obs: np.ndarray) -> np.ndarray:
        """One raw observation o (obs_dim,) -> (7,) float64 torques."""
        return self(torch.as_tensor(obs, dtype=torch.float32)[None])[0].double().numpy()


def observation(robot_features, nu_boxes, config: PolicyConfig,
                feature_points=None) -> np.ndarray:
    """o = (robot features (20,), nu boxes (M, 4) flattened, raw-pixel
    feature points (feature_dim,)), checked."""
    features = np.asarray(robot_features, dtype=np.float64).reshape(-1)
    if features.shape != (ROBOT_FEATURES,):
        raise ValueError(f"robot features must have {ROBOT_FEATURES} entries, got {features.shape}")
    boxes = np.asarray(nu_boxes, dtype=np.float64).reshape(-1)
    if boxes.size != BOX_DIM * config.num_vectors:
        raise ValueError(f"nu must hold {config.num_vectors} boxes of 4, got {boxes.size} numbers")
    points = np.asarray([] if feature_points is None else feature_points,
                        dtype=np.float64).reshape(-1)
    if points.size != config.feature_dim:
        raise ValueError(f"the policy sees {config.feature_dim} feature-point numbers, got "
                         f"{points.size}")
    return np.concatenate([features, boxes, points])


def save_policy(net: PolicyNet, path, *, extra: dict | None = None):
    return save_payload({"format": FORMAT, "config": dataclasses.asdict(net.config),
                         "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()},
                         "extra": extra or {}}, path)


def load_policy(path) -> PolicyNet:
    payload = torch_load(path, what="policy")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"policy file {path!s} is not a {FORMAT} file")
    try:
        net = PolicyNet(PolicyConfig(**payload["config"]))
        net.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, RuntimeError) as e:
        raise ValueError(f"policy file {path!s} does not fit its config: {e}") from None
    for key, value in net.state_dict().items():
        if not bool(torch.isfinite(value).all()):
            raise ValueError(f"policy file {path!s}: {key} holds non-finite values (NaN or "
                             "infinity; a diverged training?): refusing to run it")
    if (net.obs_std <= 0).any():
        raise ValueError(f"policy file {path!s}: obs_std must be positive")
    net.extra = payload.get("extra", {})
    return net.eval()
