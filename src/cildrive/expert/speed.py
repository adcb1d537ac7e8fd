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

import math
from dataclasses import dataclass, fields

import numpy as np

from cildrive.core.errors import ConfigError

KMH = 1.0 / 3.6  # [m/s] per [km/h]


@dataclass(frozen=True, kw_only=True)
class SpeedRule:
    """Target speed from the steering command."""

    cruise_speed_mps: float = 15.0 * KMH  # the paper's 15 km/h
    min_speed_mps: float = 1.5  # the floor, reached at ``steer_at_floor``
    steer_at_floor: float = 1.0  # |normalised steering| where the floor is reached

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"expert.speed.{f.name}: must be a finite number, got {v!r}")
        if not self.cruise_speed_mps > 0:
            raise ConfigError(f"expert.speed.cruise_speed_mps: must be > 0, "
                              f"got {self.cruise_speed_mps}")
        if not 0 <= self.min_speed_mps <= self.cruise_speed_mps:
            raise ConfigError(f"expert.speed.min_speed_mps: must be in [0, cruise_speed_mps "
                              f"= {self.cruise_speed_mps:.3f}], got {self.min_speed_mps}")
        if not 0 < self.steer_at_floor <= 1:
            raise ConfigError(f"expert.speed.steer_at_floor: must be in (0, 1], "
                              f"got {self.steer_at_floor}")

    def target(self, steer_norm: float | np.ndarray) -> np.ndarray:
        """Target speed [m/s] for normalised steering commands (any shape)."""
        frac = np.minimum(np.abs(np.asarray(steer_norm, dtype=np.float64))
                          / self.steer_at_floor, 1.0)
        return self.cruise_speed_mps - (self.cruise_speed_mps - self.min_speed_mps) * frac
