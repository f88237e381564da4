"""The raw-pixel baseline's vision (Levine, Finn, Darrell, Abbeel 2016), torch only.

Three conv layers without pooling (64 filters 7x7 stride 2, then 32 5x5 and
32 5x5 stride 1, each followed by a ReLU), then a spatial softmax per
channel whose expected image position is a 2-D feature point: 32 points, 64
numbers, in [-1, 1] (x by the image width, y by its height, the image centre
at 0). The policy of the baseline sees these 64 numbers where ours sees nu.

Like Levine et al. the conv layers are pretrained to regress an object's
position (here the brown training mug's (x, y) on the table, in metres)
from the feature points through one linear layer
(pretraining/pretrain_raw_pixels.py), then frozen.

The head camera's 320x240 frame is averaged over 2x2 pixel blocks to
160x120 before the first conv (`RawPixelConfig.downsample`): the full-size
frame costs 5x the CPU (0.14 s per image and training step here vs 0.028 s),
which the pretraining on 2 shared cores could not afford. The mug is still
15-20 px wide at that size.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from drake_objattn.torch_io import save_payload, torch_load

FORMAT = "drake_objattn.rawpixels/1"


@dataclasses.dataclass(frozen=True)
class RawPixelConfig:
    filters: tuple = (64, 32, 32)
    kernels: tuple = (7, 5, 5)
    strides: tuple = (2, 1, 1)
    # Pixels averaged per side before the first conv (1 = the camera frame itself).
    downsample: int = 2
    # Regression target of the pretraining (the mug's x, y on the table).
    label_dim: int = 2

    def __post_init__(self):
        for name in ("filters", "kernels", "strides"):
            object.__setattr__(self, name, tuple(int(v) for v in getattr(self, name)))
        if not (len(self.filters) == len(self.kernels) == len(self.strides) >= 1):
            raise ValueError(f"bad RawPixelConfig {self!r}: one filter count, kernel and "
                             "stride per conv layer")
        if self.downsample < 1 or self.label_dim < 1 or min(self.filters) < 1:
            raise ValueError(f"bad RawPixelConfig {self!r}")

    @property
    def num_points(self) -> int:
        return self.filters[-1]

    @property
    def feature_dim(self) -> int:
        """Numbers the policy sees: (x, y) per feature point."""
        return 2 * self.num_points


def spatial_softmax(maps: torch.Tensor, temperature: torch.Tensor | float = 1.0) -> torch.Tensor:
    """(B, C, H, W) activations -> (B, C, 2) expected (x, y) positions in
    [-1, 1] under softmax_{h,w}(maps / temperature) per channel: pixel
    centres at -1 + (2 i + 1) / W (x) and -1 + (2 j + 1) / H (y)."""
    B, C, H, W = maps.shape
    p = torch.softmax(maps.reshape(B, C, H * W) / temperature, dim=-1).reshape(B, C, H, W)
    xs = -1.0 + (2.0 * torch.arange(W, dtype=maps.dtype, device=maps.device) + 1.0) / W
    ys = -1.0 + (2.0 * torch.arange(H, dtype=maps.dtype, device=maps.device) + 1.0) / H
    ex = (p.sum(dim=2) * xs).sum(dim=-1)
    ey = (p.sum(dim=3) * ys).sum(dim=-1)
    return torch.stack([ex, ey], dim=-1)


def downsample_rgb(rgb: np.ndarray, factor: int) -> np.ndarray:
    """(H, W, 3) uint8 -> (H // f, W // f, 3) uint8, the mean of each f x f block
    (rounded), so the pretraining images and the closed loop's frames are
    reduced the same way."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got {rgb.shape}")
    if factor == 1:
        return np.ascontiguousarray(rgb, dtype=np.uint8)
    H, W = rgb.shape[0] // factor * factor, rgb.shape[1] // factor * factor
    blocks = rgb[:H, :W].astype(np.float32).reshape(H // factor, factor, W // factor, factor, 3)
    return np.rint(blocks.mean(axis=(1, 3))).astype(np.uint8)


class RawPixelNet(nn.Module):
    """Image -> 32 feature points (conv x3 + spatial softmax), and the
    pretraining head feature points -> object position."""

    def __init__(self, config: RawPixelConfig | None = None, *,
                 generator: torch.Generator | None = None):
        super().__init__()
        self.config = config = config or RawPixelConfig()
        layers, channels = [], 3
        for filters, kernel, stride in zip(config.filters, config.kernels, config.strides):
            conv = nn.Conv2d(channels, filters, kernel, stride)
            fan_in = channels * kernel * kernel
            with torch.no_grad():  # He init (ReLU), drawn from the one generator
                conv.weight.normal_(0.0, float(np.sqrt(2.0 / fan_in)), generator=generator)
                conv.bias.zero_()
            layers += [conv, nn.ReLU()]
            channels = filters
        self.conv = nn.Sequential(*layers)
        # Learned softmax temperature (as in Levine et al.), kept positive.
        self.log_temperature = nn.Parameter(torch.zeros(()))
        self.head = nn.Linear(config.feature_dim, config.label_dim)
        with torch.no_grad():
            bound = 1.0 / np.sqrt(config.feature_dim)
            self.head.weight.uniform_(-bound, bound, generator=generator)
            self.head.bias.zero_()
        # Label normalisation: label = head(points) * label_std + label_mean.
        self.register_buffer("label_mean", torch.zeros(config.label_dim))
        self.register_buffer("label_std", torch.ones(config.label_dim))
        self.extra: dict = {}
        self.eval()

    @staticmethod
    def preprocess(images_uint8: torch.Tensor) -> torch.Tensor:
        """(B, h, w, 3) uint8 (already downsampled) -> (B, 3, h, w) float in [-1, 1]."""
        return images_uint8.permute(0, 3, 1, 2).float() / 127.5 - 1.0

    def feature_points(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, h, w) preprocessed images -> (B, 64) (x, y) per point, in [-1, 1]."""
        points = spatial_softmax(self.conv(x), torch.exp(self.log_temperature))
        return points.reshape(len(x), -1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, h, w) -> (B, label_dim) normalised object position."""
        return self.head(self.feature_points(x))

    def predict_position(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, h, w) -> (B, label_dim) object position in its units (m)."""
        return self(x) * self.label_std + self.label_mean

    @torch.no_grad()
    def points_of_frame(self, rgb: np.ndarray) -> np.ndarray:
        """One (H, W, 3) uint8 camera frame -> (64,) float32 feature points."""
        small = downsample_rgb(rgb, self.config.downsample)
        x = self.preprocess(torch.from_numpy(small)[None])
        return self.feature_points(x)[0].numpy().astype(np.float32)

    @torch.no_grad()
    def position_of_frame(self, rgb: np.ndarray) -> np.ndarray:
        """One (H, W, 3) uint8 camera frame -> (label_dim,) regressed position (m)."""
        small = downsample_rgb(rgb, self.config.downsample)
        x = self.preprocess(torch.from_numpy(small)[None])
        return self.predict_position(x)[0].double().numpy()


def rawpixel_payload(net: RawPixelNet, *, extra: dict | None = None) -> dict:
    """The plain dict a RawPixelNet is saved as (also embedded in policy files)."""
    return {"format": FORMAT, "config": dataclasses.asdict(net.config),
            "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()},
            "extra": dict(extra if extra is not None else net.extra)}


def save_rawpixels(net: RawPixelNet, path, *, extra: dict | None = None):
    return save_payload(rawpixel_payload(net, extra=extra), path)


def rawpixels_from_payload(payload, where: str) -> RawPixelNet:
    """A RawPixelNet from a saved payload; ValueError naming `where` when it is
    not one, does not fit its config or holds non-finite weights."""
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{where} is not a {FORMAT} file")
    try:
        net = RawPixelNet(RawPixelConfig(**payload["config"]))
        net.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, RuntimeError, ValueError) as e:
        raise ValueError(f"{where} does not fit its config: {e}") from None
    for key, value in net.state_dict().items():
        if not bool(torch.isfinite(value).all()):
            raise ValueError(f"{where}: {key} holds non-finite values (NaN or infinity; a "
                             "diverged training?): refusing to run it")
    net.extra = payload.get("extra", {})
    return net.eval()


def load_rawpixels(path) -> RawPixelNet:
    return rawpixels_from_payload(torch_load(path, what="raw-pixel model"),
                                  f"raw-pixel model file {path!s}")
