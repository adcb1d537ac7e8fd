"""The speed rule: the paper's target speed, lowered in proportion to the steering.

    v_target = v_cruise - (v_cruise - v_floor) * min(|steer| / steer_at_floor, 1)

``steer`` is the normalised steering command (-1 .. 1 is full lock either way). With the
defaults the target falls linearly from 15 km/h when driving straight to ``v_floor`` at
full lock.

This gives a *target* speed only. Throttle and brake come from the vehicle's own PI
controller on the speed error (:mod:`cildrive.sim.vehicle`: ``speed_kp``, ``speed_ki``,
with anti-windup), which the simulator runs at every physics step; the expert (and later
the learned policy's runtime) outputs ``[steer, target speed]``.

This module knows nothing of the simulator, so the policy runtime can use it as is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cildrive.core.checks import finite, in_range, positive
from cildrive.core.config import check
from cildrive.core.units import KMH

__all__ = ["KMH", "SpeedRule"]  # KMH stays importable from here (the policy runtime does)


@dataclass(frozen=True, kw_only=True)
class SpeedRule:
    """Target speed from the steering command."""

    cruise_speed_mps: float = 15.0 * KMH  # the paper's 15 km/h
    min_speed_mps: float = 1.5  # the floor, reached at ``steer_at_floor``
    steer_at_floor: float = 1.0  # |normalised steering| where the floor is reached

    def __post_init__(self) -> None:
        positive(self.cruise_speed_mps, "expert.speed.cruise_speed_mps")
        check(0 <= finite(self.min_speed_mps, "expert.speed.min_speed_mps")
              <= self.cruise_speed_mps, "expert.speed.min_speed_mps",
              f"must be in [0, cruise_speed_mps = {self.cruise_speed_mps:.3f}], "
              f"got {self.min_speed_mps}")
        in_range(self.steer_at_floor, "expert.speed.steer_at_floor", low=0.0, high=1.0,
                 low_open=True)

    def target(self, steer_norm: float | np.ndarray) -> np.ndarray:
        """Target speed [m/s] for normalised steering commands (any shape)."""
        frac = np.minimum(np.abs(np.asarray(steer_norm, dtype=np.float64))
                          / self.steer_at_floor, 1.0)
        return self.cruise_speed_mps - (self.cruise_speed_mps - self.min_speed_mps) * frac
