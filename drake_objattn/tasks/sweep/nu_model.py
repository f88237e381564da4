"""nu along a GPS sample whose orange rolls elsewhere than the expert's.

The sweep's GPS observations take nu from the expert's own full-contact
rollout of the layout (tasks/sweep/gps.expert_nu). When the local
controllers react to where the orange actually is, their labels depend on
the sample's orange, and a policy can only learn that reaction if its nu
moves with that orange too. Rendering the camera and the attention for
every sample costs about one expert rollout each, so the orange vector's
box is moved instead by the image displacement of the orange's centre: the
sample's centre projected through the head camera, less the expert's
(NuTrace.centre) at the same step. The dustpan's vector stays the expert's.
This is the observation's model in training only; in the closed loop nu is
TaskAttention's (systems/task_attention.py), and the policy reads nothing
else of the orange.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: A point nearer than this [m] along the camera's axis has no image
#: position: its box stays the expert's.
MIN_DEPTH = 0.05


@dataclasses.dataclass(frozen=True)
class NuModel:
    """One condition's nu (T, M, 4), the expert's projected orange centre
    (T, M, 2), the orange's vector (None: no vector follows it, or M = 0),
    and the head camera: X_CW (4, 4, world to the optical frame) and the
    intrinsics (fx, fy, cx, cy, width, height) [pixels]."""

    nu: np.ndarray
    centre: np.ndarray
    orange_vector: int | None
    X_CW: np.ndarray
    intrinsics: tuple

    def project(self, p_W):
        """(uv (2,) normalised, d uv / d p_W (2, 3)) of a world point; None
        for a point less than MIN_DEPTH in front of the camera (an orange
        fallen off the table)."""
        fx, fy, cx, cy, W, H = self.intrinsics
        p = self.X_CW[:3, :3] @ np.asarray(p_W, float) + self.X_CW[:3, 3]
        x, y, z = p
        if z <= MIN_DEPTH:
            return None
        uv = np.array([(fx * x / z + cx) / W, (fy * y / z + cy) / H])
        d = np.array([[fx / (z * W), 0.0, -fx * x / (z * z * W)],
                      [0.0, fy / (z * H), -fy * y / (z * z * H)]])
        return uv, d @ self.X_CW[:3, :3]

    def nu_at(self, t: int, orange) -> tuple[np.ndarray, np.ndarray]:
        """(nu_t flattened (4M,), d nu_t / d orange centre (4M, 3))."""
        nu = np.array(self.nu[t], float)
        D = np.zeros((nu.size, 3))
        j = self.orange_vector
        seen = None if j is None else self.project(orange)
        if seen is not None:
            uv, d = seen
            shift = uv - self.centre[t, j]
            nu[j] += np.tile(shift, 2)
            D[4 * j:4 * j + 4] = np.vstack([d, d])
        return nu.reshape(-1), D
