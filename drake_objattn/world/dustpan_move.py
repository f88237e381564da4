"""The moving dustpan (scenario `dustpan_move`, the paper's moving target):
the one move a layout's dustpan makes, drawn from the scenario's seed, and
the path a hand holding the pan takes along it.

The draw is seeded by (random_seed, DUSTPAN_MOVE_STREAM, the pan's start
x, y, yaw in micrometres and microdegrees): the evaluation layouts of one
scenario share its random_seed and differ in where the pan starts, so each
gets its own move, and the same layout always the same one. The path is a
minimum-jerk translation (yaw held) from the start pose, in the table
plane; systems/dustpan_mover.DustpanMover pulls the free pan along it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: Second entry of the move's seed (no other stream of the scenario uses it).
DUSTPAN_MOVE_STREAM = 41
#: After the move the hand holds the pan at its end for this long [s] (the
#: pan comes to rest), then lets go.
HOLD_AFTER_S = 0.25


@dataclasses.dataclass(frozen=True)
class DustpanMovePlan:
    """One drawn move: from `start_xy` [m] by `distance` [m] along
    `direction_rad` (world heading), during [t0, t0 + duration] [s]."""

    start_xy: tuple[float, float]
    yaw: float  # the pan's yaw [rad], held during the move
    distance: float
    direction_rad: float
    t0: float
    duration: float

    @property
    def displacement(self) -> np.ndarray:
        """(dx, dy) [m] of the whole move."""
        return self.distance * np.array([np.cos(self.direction_rad), np.sin(self.direction_rad)])

    @property
    def end_xy(self) -> np.ndarray:
        return np.asarray(self.start_xy) + self.displacement

    def as_dict(self) -> dict:
        """The draw, as a rollout's JSON reports it."""
        return {"t0_s": round(self.t0, 3), "distance_m": round(self.distance, 4),
                "heading_deg": round(float(np.rad2deg(self.direction_rad)), 1),
                "duration_s": self.duration}

    def active(self, t: float) -> bool:
        """Is the hand on the pan at time t (the move and the hold after it)?"""
        return self.t0 <= t <= self.t0 + self.duration + HOLD_AFTER_S

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, a): the pan origin's planned xy position [m], velocity
        [m/s] and acceleration [m/s^2] at time t (minimum jerk; before t0 at
        the start, after the move at the end)."""
        s = np.clip((t - self.t0) / self.duration, 0.0, 1.0)
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.duration
        accel = (60 * s - 180 * s**2 + 120 * s**3) / self.duration**2
        d = self.displacement
        return np.asarray(self.start_xy) + shape * d, rate * d, accel * d


def move_seed(random_seed: int, start_xy_yaw_deg) -> np.random.SeedSequence:
    """The seed of a layout's move (see the module docstring)."""
    x, y, yaw_deg = (int(round(v * 1e6)) for v in start_xy_yaw_deg)
    return np.random.SeedSequence([int(random_seed), DUSTPAN_MOVE_STREAM,
                                   x % 2**32, y % 2**32, yaw_deg % 2**32])


def draw_dustpan_move(move, random_seed: int, start_xy_yaw_deg) -> DustpanMovePlan:
    """The move of scenario block `move` (scenario_schema.DustpanMove) for a
    pan that starts at (x [m], y [m], yaw [deg])."""
    rng = np.random.default_rng(move_seed(random_seed, start_xy_yaw_deg))
    distance, t0, heading = (float(rng.uniform(lo, hi)) for lo, hi in
                             (move.distance, move.time, move.direction_deg))
    x, y, yaw_deg = (float(v) for v in start_xy_yaw_deg)
    return DustpanMovePlan(start_xy=(x, y), yaw=float(np.deg2rad(yaw_deg)), distance=distance,
                           direction_rad=float(np.deg2rad(heading)), t0=t0,
                           duration=float(move.duration))


def world_dustpan_move(scenario, world) -> DustpanMovePlan | None:
    """The drawn move of the built `world`'s target dustpan, or None when
    the scenario has no `dustpan_move`."""
    if scenario.dustpan_move is None:
        return None
    (pan,) = [o for o in world.objects.values() if o.kind == "dustpan" and o.role == "target"]
    p = pan.X_WO.translation()
    yaw = float(np.arctan2(pan.X_WO.rotation().matrix()[1, 0], pan.X_WO.rotation().matrix()[0, 0]))
    return draw_dustpan_move(scenario.dustpan_move, scenario.random_seed,
                             (float(p[0]), float(p[1]), float(np.rad2deg(yaw))))
