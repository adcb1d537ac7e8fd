"""Steering noise injection while recording: how a dataset learns recovery.

Off by default (the paper has none). When on, it follows the CIL data collector
(see ../shared/references.md):

* an episode is noisy with probability ``episode_probability`` (0.2), drawn once at its
  start;
* in a noisy episode, while no event runs, each second has probability
  ``event_probability_per_s`` (0.25) of starting one (per control step of ``dt`` seconds:
  ``1 - (1 - p) ** dt``);
* an event lasts ``U(min_duration_s, max_duration_s)`` (2.5 to 4 s); its steering offset
  ramps linearly from 0 up to its peak at half time and back to 0 (a triangle); the peak
  is ``sign * U(min_peak_fraction, 1) * max_steer`` of full lock, ``max_steer`` = 0.55;
* the offset is scaled down with speed: times ``1 / (1 + v / speed_halving_mps)``, so at
  ``speed_halving_mps`` it is half as strong as at standstill.

The car executes ``clip(expert + offset, -1, 1)``; the label stays the expert's clean
steering, which keeps correcting for the drift the noise caused. Every draw comes from
the episode's own generator, so a seed gives the same noise.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from cildrive.core.checks import finite, in_range, positive
from cildrive.core.config import check
from cildrive.core.units import KMH


@dataclass(frozen=True, kw_only=True)
class NoiseConfig:
    """Temporally correlated steering perturbations (see the module docstring)."""

    episode_probability: float = 0.2
    event_probability_per_s: float = 0.25
    min_duration_s: float = 2.5
    max_duration_s: float = 4.0
    max_steer: float = 0.55  # peak offset, as a fraction of full lock
    min_peak_fraction: float = 0.25  # the smallest peak, as a fraction of max_steer
    speed_halving_mps: float = 15.0 * KMH  # speed at which the offset is halved [m/s]

    def __post_init__(self) -> None:
        for f in fields(self):
            finite(getattr(self, f.name), f"noise.{f.name}")
        for name in ("episode_probability", "event_probability_per_s", "max_steer",
                     "min_peak_fraction"):
            in_range(getattr(self, name), f"noise.{name}", low=0.0, high=1.0)
        check(0 < self.min_duration_s <= self.max_duration_s, "noise.min_duration_s",
              f"must be > 0 and <= max_duration_s ({self.max_duration_s}), "
              f"got {self.min_duration_s}")
        positive(self.speed_halving_mps, "noise.speed_halving_mps")


class SteeringNoise:
    """The noise of one episode: call :meth:`step` once per control step."""

    def __init__(self, config: NoiseConfig, rng: np.random.Generator, control_dt_s: float):
        if not control_dt_s > 0:
            raise ValueError(f"control_dt_s must be > 0, got {control_dt_s}")
        self.config, self.rng, self.dt_s = config, rng, float(control_dt_s)
        self.enabled = bool(rng.random() < config.episode_probability)
        self._p_start = 1.0 - (1.0 - config.event_probability_per_s) ** self.dt_s
        self._t_s = 0.0  # time into the running event
        self._duration_s = 0.0  # 0: no event running
        self._peak = 0.0  # signed peak offset of the running event
        self.events = 0  # events started so far

    @property
    def in_event(self) -> bool:
        return self._duration_s > 0.0

    def step(self, speed_mps: float) -> float:
        """The steering offset (normalised, full lock = 1) for this control step."""
        if not self.enabled:
            return 0.0
        cfg = self.config
        if not self.in_event:
            if self.rng.random() >= self._p_start:
                return 0.0
            self._duration_s = float(self.rng.uniform(cfg.min_duration_s, cfg.max_duration_s))
            sign = 1.0 if self.rng.random() < 0.5 else -1.0
            self._peak = sign * cfg.max_steer * float(self.rng.uniform(cfg.min_peak_fraction, 1))
            self._t_s = 0.0
            self.events += 1
        phase = self._t_s / self._duration_s
        triangle = 1.0 - abs(2.0 * phase - 1.0)
        offset = self._peak * triangle / (1.0 + max(speed_mps, 0.0) / cfg.speed_halving_mps)
        self._t_s += self.dt_s
        if self._t_s >= self._duration_s:
            self._duration_s = 0.0
        return offset
