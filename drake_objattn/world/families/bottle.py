"""The open bottle the almonds pour from, and the almonds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_objattn.world import mesh as M
from drake_objattn.world import profiles as P
from drake_objattn.world.families.base import (
    RGBA,
    CylinderPrimitive,
    Primitive,
    ProceduralObject,
    SpherePrimitive,
    build,
)
from drake_objattn.world.families.vessels import ring_of_boxes
from drake_objattn.world.textures import make_pattern_texture


@dataclass(frozen=True)
class BottleParams:
    """An open-mouthed bottle: straight body, curved shoulder, straight neck.

    ``body_height`` is where the shoulder starts, ``shoulder_top`` where the
    neck starts; ``height`` is the mouth (top of the neck).  ``mouth_radius``
    is the inner radius of the neck.
    """

    body_radius: float = 0.035
    height: float = 0.20
    body_height: float = 0.125
    shoulder_top: float = 0.165
    mouth_radius: float = 0.018
    wall: float = 0.003
    neck_wall: float = 0.0035
    base: float = 0.005
    rgba: RGBA = (0.25, 0.55, 0.4, 1.0)
    mass: float = 0.12
    segments: int = 48

    def validate(self) -> None:
        """Raise ValueError on inconsistent parameters."""
        if not 0 < self.wall < 0.3 * self.body_radius:
            raise ValueError(f"wall={self.wall!r} must be < 0.3 * body_radius={self.body_radius!r}")
        r_neck = self.mouth_radius + self.neck_wall
        if not 0 < self.mouth_radius < r_neck < self.body_radius - self.wall:
            raise ValueError(
                f"mouth_radius={self.mouth_radius!r} + neck_wall={self.neck_wall!r} "
                f"must be < body_radius - wall = {self.body_radius - self.wall!r}"
            )
        if not 0 < self.base < self.body_height < self.shoulder_top < self.height:
            raise ValueError(
                f"need 0 < base={self.base!r} < body_height={self.body_height!r} "
                f"< shoulder_top={self.shoulder_top!r} < height={self.height!r}"
            )
        if self.mass <= 0:
            raise ValueError(f"mass={self.mass!r} must be positive")


def _shoulder_curve(r_a: float, r_b: float, z_a: float, z_b: float, n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    r = r_b + (r_a - r_b) * (1 + np.cos(np.pi * t)) / 2
    return np.stack([r, z_a + t * (z_b - z_a)], 1)


def make_bottle(
    params: BottleParams | None = None, name: str = "bottle"
) -> ProceduralObject:
    """An open bottle whose collision lets small spheres sit inside and pour out.

    The mouth centre is ``obj.frames["mouth"]`` (also :func:`mouth_position`);
    ``obj.params["mouth_radius"]`` is the inner neck radius.
    """
    p = params or BottleParams()
    p.validate()
    R, H, w = p.body_radius, p.height, p.wall
    r_no = p.mouth_radius + p.neck_wall
    outer_sh = _shoulder_curve(R, r_no, p.body_height, p.shoulder_top, 9)
    inner_sh = _shoulder_curve(R - w, p.mouth_radius, p.body_height + 0.3 * w, p.shoulder_top + 0.5 * w, 9)
    prof = (
        [(0.0, 0.0), (R * 0.97, 0.0), (R, 0.002)]
        + [tuple(q) for q in outer_sh]
        + [(r_no, H), (p.mouth_radius, H)]
        + [tuple(q) for q in inner_sh[::-1]]
        + [(R - w, p.base), (0.0, p.base)]
    )
    visual = P.revolve_profile(prof, segments=p.segments, crease_deg=35.0)

    collision: list[Primitive] = [CylinderPrimitive(radius=R * 0.97, length=p.base, xyz=(0, 0, p.base / 2))]
    collision += ring_of_boxes(
        r_outer_a=R, z_a=0.0, r_outer_b=R, z_b=p.body_height, thickness=w, count=24
    )
    # Shoulder: a few conical bands following the curve.
    knots = outer_sh[[0, 2, 4, 6, 8]]
    for (ra, za), (rb, zb) in zip(knots[:-1], knots[1:], strict=True):
        thick = max(w, p.neck_wall) if rb < 0.6 * R else w
        collision += ring_of_boxes(
            r_outer_a=ra, z_a=za, r_outer_b=rb, z_b=zb, thickness=thick, count=24, extend=0.5 * thick
        )
    collision += ring_of_boxes(
        r_outer_a=r_no, z_a=p.shoulder_top, r_outer_b=r_no, z_b=H, thickness=p.neck_wall, count=16
    )
    mouth = (0.0, 0.0, float(H))
    params_d = {
        "body_radius": R,
        "height": H,
        "mouth_radius": p.mouth_radius,
        "neck_outer_radius": r_no,
        "inner_radius": R - w,
        "wall": w,
        "base": p.base,
    }
    return build(
        name, "bottle", visual, p.rgba, None, collision, p.mass,
        frames={"mouth": mouth, "cavity_bottom": (0.0, 0.0, p.base)}, params=params_d,
    )


def mouth_position(obj: ProceduralObject) -> np.ndarray:
    """Mouth centre of a bottle in its object frame, as a (3,) array."""
    return np.asarray(obj.mouth_xyz, dtype=np.float64)


def make_almond(
    radius: float = 0.006,
    name: str = "almond",
    *,
    mass: float = 0.0012,
    rng: np.random.Generator | None = None,
) -> ProceduralObject:
    """A small brown sphere (pouring particle).  Family ``"fruit"`` (it is a nut)."""
    if not 0.001 <= radius <= 0.03:
        raise ValueError(f"radius={radius!r} must be in [0.001, 0.03] m")
    rng = np.random.default_rng(0) if rng is None else rng
    visual = M.transform(P.uv_sphere(radius, n_lat=10, n_lon=16), xyz=(0, 0, radius))
    tex = make_pattern_texture(
        "noise", [(0.55, 0.35, 0.2), (0.4, 0.24, 0.12)], rng, size=(32, 64), scale=1.5
    )
    rgba = (0.5, 0.32, 0.18, 1.0)
    return build(
        name, "fruit", visual, rgba, tex, [SpherePrimitive(radius, (0, 0, radius))], mass,
        params={"kind": "almond", "radius": radius},
    )

