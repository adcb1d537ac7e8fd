"""The learned policy at run time: predict, low-pass filter, speed rule (paper, III.B).

Every control step (10 Hz) :class:`PolicyDriver` reads only what a real car's policy
would have, ``obs["image"]`` (N, H, W, 3) uint8, ``obs["purpose"]`` (N,) and
``obs["speed"]`` (N, 1) [m/s], and never the simulator's privileged state (the ``batch``
and ``plan`` the harness offers are ignored; both may be ``None``). Then:

1. ``predictor.predict(images, purposes, speeds)`` gives a steering-wheel angle per car
   [deg, positive left] (:mod:`cildrive.policy.predictor`);
2. a first-order low-pass filter per car smooths it ("a is passed through the low pass
   filter for smooth driving"): with cut-off ``fc`` and step ``dt``, exact for an input
   held over each step (zero-order hold),

       a = 1 - exp(-2 pi fc dt),    y_k = y_{k-1} + a (x_k - y_{k-1}),

   so a step from 0 to 1 gives ``y_k = 1 - exp(-2 pi fc k dt)``. The state starts at 0
   (wheels straight) on every :meth:`PolicyDriver.reset` of a slot. ``fc`` = 4 Hz by
   default (a = 0.919 at 10 Hz; 2 Hz, a = 0.715, lagged the cpu policy into more
   crashes: docs/evaluation.md); ``None`` or 0 turns the filter off (y = x);
3. the filtered angle, clipped to full lock, is normalised by 540 deg (the action's
   steer in -1 .. 1), and the target speed comes from the paper's rule: 15 km/h,
   lowered in proportion to |filtered steering| down to ``min_speed_mps`` at
   ``steer_at_floor`` (:class:`cildrive.expert.speed.SpeedRule`). The vehicle's own PI
   controller holds that speed.
4. A checkpoint trained with a target-speed head (``model.target_speed``) predicts the
   speed itself, and with ``speed_source`` ``auto`` (the default) or ``learned`` the car
   follows it: the predicted speed, never above the rule's speed for the filtered
   steering (so a curve is still taken slowly), and 0 below ``stop_below_mps`` (a clear
   stop, not a crawl into a pedestrian). ``rule`` keeps the paper's rule for any
   checkpoint; ``learned`` refuses a checkpoint without the head.

This module imports nothing from :mod:`cildrive.sim`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from cildrive.core.checks import all_finite, finite, in_range, non_negative, positive
from cildrive.core.errors import ConfigError
from cildrive.core.units import FULL_LOCK_WHEEL_DEG, KMH
from cildrive.expert.speed import SpeedRule

STEER_NORM_WHEEL_DEG = FULL_LOCK_WHEEL_DEG  # [deg] the action's steer of 1: full lock


class Predictor(Protocol):
    """What :class:`PolicyDriver` drives with (:mod:`cildrive.policy.predictor`)."""

    camera_hw: tuple[int, int]  # (H, W) [px] of the images it expects
    info: dict[str, Any]  # JSON-ready: checkpoint, config, epoch, metrics, code version

    def predict(self, images: np.ndarray, purposes: np.ndarray,
                speeds_mps: np.ndarray) -> np.ndarray:
        """(N, H, W, 3) uint8, (N,) int, (N,) [m/s] -> (N,) steering-wheel angle [deg]."""
        ...

    # A predictor with a target-speed head also has ``has_target_speed = True`` and
    # ``predict_controls(images, purposes, speeds) -> (angles, target speeds [m/s])``.


SPEED_SOURCES = ("auto", "rule", "learned")


@dataclass(frozen=True, kw_only=True)
class RuntimeConfig:
    """How the learned policy's output becomes a command (see the module docstring)."""

    filter_cutoff_hz: float | None = 4.0  # low-pass cut-off; None or 0: no filter
    cruise_speed_kmh: float = 15.0  # the paper's target speed when driving straight
    min_speed_mps: float = 1.5  # the floor of the speed rule
    steer_at_floor: float = 1.0  # |normalised steering| where the floor is reached
    speed_source: str = "auto"  # auto: learned when the checkpoint has it; rule; learned
    stop_below_mps: float = 0.5  # learned targets under this [m/s] become a stop

    def __post_init__(self) -> None:
        if self.speed_source not in SPEED_SOURCES:
            raise ConfigError(f"runtime.speed_source: must be one of "
                              f"{', '.join(SPEED_SOURCES)}, got {self.speed_source!r}")
        non_negative(finite(self.stop_below_mps, "runtime.stop_below_mps"),
                     "runtime.stop_below_mps")
        if self.filter_cutoff_hz is not None:
            non_negative(self.filter_cutoff_hz, "runtime.filter_cutoff_hz")
        for key in ("cruise_speed_kmh", "min_speed_mps", "steer_at_floor"):
            finite(getattr(self, key), f"runtime.{key}")
        cruise_mps = positive(self.cruise_speed_kmh, "runtime.cruise_speed_kmh") * KMH
        # the floor of the speed rule may not lie above the cruise speed [m/s]
        in_range(self.min_speed_mps, "runtime.min_speed_mps", low=0, high=cruise_mps)
        in_range(self.steer_at_floor, "runtime.steer_at_floor", low=0, high=1, low_open=True)

    @property
    def filtered(self) -> bool:
        """Whether the low-pass filter is on."""
        return bool(self.filter_cutoff_hz)

    def speed_rule(self) -> SpeedRule:
        """The speed rule with these numbers."""
        return SpeedRule(cruise_speed_mps=self.cruise_speed_kmh * KMH,
                         min_speed_mps=self.min_speed_mps, steer_at_floor=self.steer_at_floor)


class LowPassFilter:
    """First-order low-pass filters on an array of slots, exact for a held input.

    ``gain`` is ``1 - exp(-2 pi cutoff_hz dt_s)`` (1 without a cut-off: no filtering).
    Slots are added as needed when a longer array comes in; a new slot starts at 0.
    """

    def __init__(self, cutoff_hz: float | None, dt_s: float, slots: int = 0):
        positive(dt_s, "runtime.control_dt_s")
        if cutoff_hz is not None:
            non_negative(cutoff_hz, "runtime.filter_cutoff_hz")
        self.cutoff_hz, self.dt_s = cutoff_hz, float(dt_s)
        self.gain = -math.expm1(-2.0 * math.pi * cutoff_hz * dt_s) if cutoff_hz else 1.0
        self.state = np.zeros(slots, dtype=np.float64)

    def reset(self, slot: int, value: float = 0.0) -> None:
        """Start slot ``slot`` afresh at ``value``."""
        self._grow(slot + 1)
        self.state[slot] = value

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample per slot, (N,) in, (N,) out (a copy of the new state)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        self._grow(x.size)
        y = self.state[:x.size]
        y += self.gain * (x - y)
        return y.copy()

    def _grow(self, n: int) -> None:
        if n > self.state.size:
            self.state = np.concatenate([self.state, np.zeros(n - self.state.size)])


class PolicyDriver:
    """A :class:`cildrive.rollout.harness.Driver` from a predictor, for any number of slots.

    ``control_dt_s`` is the env's control step (0.1 s); ``max_steer_wheel_deg`` is full
    lock and the normaliser of the action's steer (540 deg). After each :meth:`act`,
    ``last_predicted_wheel_deg`` and ``last_command_wheel_deg`` (N,) hold the predictor's
    raw output and the filtered command, for displays.
    """

    def __init__(self, predictor: Predictor, config: RuntimeConfig | None = None, *,
                 control_dt_s: float, max_steer_wheel_deg: float = STEER_NORM_WHEEL_DEG):
        positive(max_steer_wheel_deg, "runtime.max_steer_wheel_deg")
        self.predictor = predictor
        self.config = config if config is not None else RuntimeConfig()
        self.control_dt_s = float(control_dt_s)
        self.max_steer_wheel_deg = float(max_steer_wheel_deg)
        self.filter = LowPassFilter(self.config.filter_cutoff_hz, self.control_dt_s)
        self.speed_rule = self.config.speed_rule()
        has_head = bool(getattr(predictor, "has_target_speed", False))
        if self.config.speed_source == "learned" and not has_head:
            raise ConfigError("runtime.speed_source: 'learned' needs a checkpoint trained "
                              "with model.target_speed; this one has no target-speed head")
        self._controls: Any = (getattr(predictor, "predict_controls", None)
                               if has_head and self.config.speed_source != "rule" else None)
        self.last_predicted_wheel_deg = np.zeros(0)
        self.last_command_wheel_deg = np.zeros(0)
        self.last_predicted_speed_mps: np.ndarray | None = None

    @property
    def learned_speed(self) -> bool:
        """Whether the car follows the checkpoint's predicted speed (else the rule's)."""
        return self._controls is not None

    def reset(self, slot: int, plan: Any = None, rng: np.random.Generator | None = None) -> None:
        """A new episode in ``slot``: its filter starts at 0 (``plan``, ``rng`` unused)."""
        self.filter.reset(int(slot))

    def act(self, obs: dict[str, np.ndarray], batch: Any = None) -> np.ndarray:
        """Actions (N, 2) ``[steer_norm, target_speed_mps]`` from ``obs`` alone."""
        images = np.asarray(obs["image"])
        if images.ndim != 4 or images.shape[3] != 3 or images.dtype != np.uint8:
            raise ConfigError(f"runtime: obs['image'] must be (N, H, W, 3) uint8, got "
                              f"{images.shape} {images.dtype}")
        n = images.shape[0]
        hw = tuple(int(v) for v in self.predictor.camera_hw)
        if tuple(images.shape[1:3]) != hw:
            raise ConfigError(f"runtime: the camera gives {images.shape[1]}x{images.shape[2]} "
                              f"images (H x W); the policy expects {hw[0]}x{hw[1]}")
        purposes = np.asarray(obs["purpose"]).reshape(n).astype(np.int64)
        speeds = np.asarray(obs["speed"], dtype=np.float64).reshape(n)
        learned: np.ndarray | None = None
        if self._controls is not None:
            angles, learned = self._controls(images, purposes, speeds)
            raw = np.asarray(angles, dtype=np.float64).reshape(-1)
        else:
            raw = np.asarray(self.predictor.predict(images, purposes, speeds),
                             dtype=np.float64).reshape(-1)
        if raw.size != n:
            raise ConfigError(f"runtime: the predictor must return {n} angles, got {raw.size}")
        all_finite(raw, "runtime: the predictor's angles")
        lim = self.max_steer_wheel_deg
        command = np.clip(self.filter(raw), -lim, lim)
        steer = command / lim
        self.last_predicted_wheel_deg, self.last_command_wheel_deg = raw, command
        target = self.speed_rule.target(steer)
        if learned is not None:
            learned = np.asarray(learned, dtype=np.float64).reshape(-1)
            if learned.size != n:
                raise ConfigError(f"runtime: the predictor must return {n} speeds, got "
                                  f"{learned.size}")
            all_finite(learned, "runtime: the predictor's target speeds")
            learned = np.maximum(learned, 0.0)
            self.last_predicted_speed_mps = learned
            target = np.where(learned < self.config.stop_below_mps, 0.0,
                              np.minimum(learned, target))
        return np.column_stack([steer, target])
