"""The vehicle: a kinematic bicycle model of a compact car, for N vehicles at once.

State is held as arrays over vehicles (structure of arrays), so one :meth:`VehicleBatch.step`
advances every vehicle of a batched env with a handful of numpy operations.

Model (rear-axle reference point, world frame x east, y north, yaw counter-clockwise)::

    x'   = v cos(yaw)
    y'   = v sin(yaw)
    yaw' = v tan(delta) / L          delta = steer_wheel / steering_ratio

The driver commands the *steering-wheel* angle (as in the paper: +-540 deg at the wheel is
full lock, :data:`cildrive.core.units.FULL_LOCK_WHEEL_DEG`; 36 deg at the road wheels with
a ratio of 15) and a target speed.

Steering actuator, per physics step, in this order:

1. the command is clipped to +-``max_steer_wheel_rad``;
2. a first-order lag with time constant ``steer_lag_s`` moves the wheel towards it
   (discretised exactly: ``s + (cmd - s) * (1 - exp(-dt / tau))``);
3. the change of that step is clipped to ``max_steer_wheel_rate_radps * dt``.

So the actuator follows ``s' = clip((cmd - s) / tau, -rate, rate)``: a servo that responds
like a first-order system to small changes and slews at its motor's top speed on large
ones. The rate limit comes last so that it bounds the *actual* wheel, as a real steering
motor does; with the lag after the limiter the wheel would still respect the rate, but its
slew would be rounded off and the top rate never quite reached.

Longitudinal: a PI controller on the speed error ``target - v`` gives an acceleration,
clipped to ``[-max_brake_mps2, max_accel_mps2]``. Anti-windup by conditional integration:
the integral is frozen while the output is saturated in the direction of the error, and
cleared while the vehicle stands still with a target of zero (it is holding the brake).
The speed never goes below zero (no reversing) nor above ``max_speed_mps``.

Integration: over one step the acceleration is held (zero-order hold) and the road-wheel
angle is held at its mid-step value, so the path of the step is an exact circular arc of
curvature ``tan(delta) / L`` and length equal to the exact distance travelled under the held
acceleration (including stopping at zero or reaching the top speed within the step). With a
constant steering angle and speed this is the closed-form solution, to rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from cildrive.core.checks import all_finite, finite, non_negative, positive
from cildrive.core.config import check
from cildrive.core.units import FULL_LOCK_WHEEL_RAD

PHYSICS_DT_S = 0.02  # default physics step [s]; the env steps 5 of them per 0.1 s control step

_POSITIVE = (
    "length_m",
    "width_m",
    "wheelbase_m",
    "steering_ratio",
    "max_steer_wheel_rad",
    "max_steer_wheel_rate_radps",
    "max_accel_mps2",
    "max_brake_mps2",
    "max_speed_mps",
)
_NON_NEGATIVE = ("rear_overhang_m", "steer_lag_s", "speed_kp", "speed_ki")


@dataclass(frozen=True, kw_only=True)
class VehicleParams:
    """Geometry, steering and longitudinal limits of one car model; all vehicles share it."""

    length_m: float = 4.7  # bumper to bumper
    width_m: float = 1.9
    wheelbase_m: float = 2.9
    rear_overhang_m: float = 0.9  # rear axle to rear bumper
    steering_ratio: float = 15.0  # steering-wheel angle / road-wheel angle
    max_steer_wheel_rad: float = FULL_LOCK_WHEEL_RAD  # full lock at the steering wheel
    max_steer_wheel_rate_radps: float = math.radians(720.0)
    steer_lag_s: float = 0.1  # first-order actuator time constant; 0 = no lag
    max_accel_mps2: float = 2.5
    max_brake_mps2: float = 6.0
    max_speed_mps: float = 10.0
    # P gives a 0.5 s time constant on the speed error when not saturated. The plant (speed
    # is the integral of the acceleration) has no steady-state error to remove, and a larger
    # integral gain only makes it overshoot, so ki is small: it is there to absorb offsets.
    speed_kp: float = 2.0  # [1/s] acceleration per unit speed error
    speed_ki: float = 0.05  # [1/s^2] acceleration per unit integrated speed error

    def __post_init__(self) -> None:
        for f in fields(self):
            finite(getattr(self, f.name), f"vehicle.{f.name}")
        for name in _POSITIVE:
            positive(getattr(self, name), f"vehicle.{name}")
        for name in _NON_NEGATIVE:
            non_negative(getattr(self, name), f"vehicle.{name}")
        check(self.wheelbase_m + self.rear_overhang_m <= self.length_m, "vehicle.wheelbase_m",
              f"wheelbase_m + rear_overhang_m ({self.wheelbase_m} + {self.rear_overhang_m}) "
              f"exceeds length_m ({self.length_m})")
        check(self.max_road_wheel_rad < math.radians(80.0), "vehicle.max_steer_wheel_rad",
              f"max_steer_wheel_rad / steering_ratio is "
              f"{math.degrees(self.max_road_wheel_rad):.1f} deg at the road wheels; "
              "must be < 80 deg")

    @property
    def max_road_wheel_rad(self) -> float:
        """Full lock at the road wheels [rad]."""
        return self.max_steer_wheel_rad / self.steering_ratio

    @property
    def min_turn_radius_m(self) -> float:
        """Radius of the rear axle's circle at full lock [m]."""
        return self.wheelbase_m / math.tan(self.max_road_wheel_rad)

    def local_corners(self) -> np.ndarray:
        """Body rectangle (4, 2) in the vehicle frame (origin at the rear axle), CCW."""
        back, front = -self.rear_overhang_m, self.length_m - self.rear_overhang_m
        hw = 0.5 * self.width_m
        return np.array([[back, -hw], [front, -hw], [front, hw], [back, hw]], dtype=np.float64)


_STATE_FIELDS = ("x", "y", "yaw", "speed_mps", "steer_wheel_rad", "speed_integral_m", "accel_mps2")


class VehicleBatch:
    """State of N vehicles as arrays (structure of arrays).

    Public state, each an array of shape (N,): ``x``, ``y`` [m] (rear axle), ``yaw`` [rad],
    ``speed_mps``, ``steer_wheel_rad`` (the actual steering-wheel angle, after lag and rate
    limit). Internal: ``speed_integral_m`` (the PI integral of the speed error) and
    ``accel_mps2`` (the mean acceleration of the last step). The arrays are updated in
    place, so views of them stay valid.
    """

    # the state arrays (N,), all float64; declared for the type checker, made in __init__
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed_mps: np.ndarray
    steer_wheel_rad: np.ndarray
    speed_integral_m: np.ndarray
    accel_mps2: np.ndarray

    def __init__(self, n: int, params: VehicleParams | None = None) -> None:
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"VehicleBatch: n must be a positive integer, got {n!r}")
        self.n = int(n)
        self.params = params if params is not None else VehicleParams()
        for name in _STATE_FIELDS:
            setattr(self, name, np.zeros(self.n, dtype=np.float64))
        self._corners = self.params.local_corners()

    # ---------------------------------------------------------------------------- state
    def reset(
        self,
        index: np.ndarray | slice | int,
        poses: np.ndarray,
        speed_mps: float | np.ndarray = 0.0,
        steer_wheel_rad: float | np.ndarray = 0.0,
    ) -> None:
        """Place vehicles ``index`` at ``poses`` (k, 3) = (x, y, yaw), at rest in the controller.

        The controller integral is cleared. ``steer_wheel_rad`` sets the actual wheel angle
        (default straight ahead, clipped to full lock); ``speed_mps`` must lie in
        [0, max_speed_mps].
        """
        sel = np.atleast_1d(np.arange(self.n)[index])
        k = sel.size
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        if poses.shape[0] not in (1, k):
            raise ValueError(f"VehicleBatch.reset: {poses.shape[0]} poses for {k} vehicles")
        poses = np.broadcast_to(poses, (k, 3))
        speed = np.broadcast_to(np.asarray(speed_mps, dtype=np.float64), (k,))
        all_finite(poses, "VehicleBatch.reset: poses", error=ValueError)
        all_finite(speed, "VehicleBatch.reset: speed_mps", error=ValueError)
        if np.any(speed < 0) or np.any(speed > self.params.max_speed_mps):
            raise ValueError(
                f"VehicleBatch.reset: speed_mps must be in [0, {self.params.max_speed_mps}]"
            )
        lim = self.params.max_steer_wheel_rad
        self.x[sel], self.y[sel] = poses[:, 0], poses[:, 1]
        self.yaw[sel] = _wrap(poses[:, 2])
        self.speed_mps[sel] = speed
        self.steer_wheel_rad[sel] = np.clip(
            np.asarray(steer_wheel_rad, dtype=np.float64), -lim, lim
        )
        self.speed_integral_m[sel] = 0.0
        self.accel_mps2[sel] = 0.0

    def state_dict(self) -> dict[str, np.ndarray]:
        """Copies of every state array, for snapshots and determinism checks."""
        return {name: getattr(self, name).copy() for name in _STATE_FIELDS}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore a :meth:`state_dict`."""
        for name in _STATE_FIELDS:
            arr = np.asarray(state[name], dtype=np.float64)
            if arr.shape != (self.n,):
                raise ValueError(f"VehicleBatch.load_state_dict: {name} has shape {arr.shape}")
            getattr(self, name)[:] = arr

    # -------------------------------------------------------------------------- queries
    @property
    def steer_road_rad(self) -> np.ndarray:
        """Actual road-wheel angle (N,) [rad]."""
        return self.steer_wheel_rad / self.params.steering_ratio

    @property
    def curvature_per_m(self) -> np.ndarray:
        """Curvature of the rear axle's path (N,) [1/m], positive turning left."""
        return np.tan(self.steer_road_rad) / self.params.wheelbase_m

    def poses(self) -> np.ndarray:
        """Rear-axle poses (N, 3): x, y [m], yaw [rad] in (-pi, pi]."""
        return np.stack([self.x, self.y, self.yaw], axis=1)

    def centers(self) -> np.ndarray:
        """Centres (N, 2) [m] of the body rectangles."""
        off = 0.5 * self.params.length_m - self.params.rear_overhang_m
        return np.stack([self.x + off * np.cos(self.yaw), self.y + off * np.sin(self.yaw)], axis=1)

    def footprints(self) -> np.ndarray:
        """Corners (N, 4, 2) [m] of each car's body rectangle in the world frame, CCW."""
        c, s = np.cos(self.yaw)[:, None], np.sin(self.yaw)[:, None]
        lx, ly = self._corners[:, 0][None, :], self._corners[:, 1][None, :]
        wx = self.x[:, None] + c * lx - s * ly
        wy = self.y[:, None] + s * lx + c * ly
        return np.stack([wx, wy], axis=2)

    # ----------------------------------------------------------------------------- step
    def step(
        self,
        steer_wheel_cmd_rad: np.ndarray | float,
        target_speed_mps: np.ndarray | float,
        dt_s: float,
        active: np.ndarray | None = None,
    ) -> None:
        """Advance the vehicles (all, or where ``active``) by one physics step of ``dt_s``.

        Commands are (N,) arrays or scalars; they are clipped to full lock and to
        [0, max_speed_mps]. Inactive vehicles keep their whole state.
        """
        p = self.params
        positive(dt_s, "VehicleBatch.step: dt_s", error=ValueError)
        cmd = _per_vehicle(steer_wheel_cmd_rad, self.n)
        target = _per_vehicle(target_speed_mps, self.n)
        mask = None if active is None else np.asarray(active, dtype=bool).reshape(self.n)
        act_cmd = cmd if mask is None else cmd[mask]
        act_target = target if mask is None else target[mask]
        all_finite(act_cmd, "VehicleBatch.step: steer_wheel_cmd_rad", error=ValueError)
        all_finite(act_target, "VehicleBatch.step: target_speed_mps", error=ValueError)

        # Steering: clip -> first-order lag (exact) -> rate limit.
        lim = p.max_steer_wheel_rad
        cmd = _clip(cmd, -lim, lim)
        s0 = self.steer_wheel_rad
        gain = 1.0 if p.steer_lag_s == 0 else -math.expm1(-dt_s / p.steer_lag_s)
        max_ds = p.max_steer_wheel_rate_radps * dt_s
        s1 = s0 + _clip((cmd - s0) * gain, -max_ds, max_ds)

        # Speed: PI with conditional-integration anti-windup, held over the step.
        v0 = self.speed_mps
        target = _clip(target, 0.0, p.max_speed_mps)
        err = target - v0
        integral = self.speed_integral_m + err * dt_s
        a_raw = p.speed_kp * err + p.speed_ki * integral
        accel = _clip(a_raw, -p.max_brake_mps2, p.max_accel_mps2)
        wound = ((a_raw > p.max_accel_mps2) & (err > 0)) | ((a_raw < -p.max_brake_mps2) & (err < 0))
        integral = np.where(wound, self.speed_integral_m, integral)
        v1 = _clip(v0 + accel * dt_s, 0.0, p.max_speed_mps)
        integral = np.where((v1 == 0.0) & (target == 0.0), 0.0, integral)
        # Time until the speed hits its bound (0 or the top speed) within the step.
        coasting = accel == 0.0
        t_free = np.where(coasting, dt_s, (v1 - v0) / np.where(coasting, 1.0, accel))
        t_free = _clip(t_free, 0.0, dt_s)
        dist = 0.5 * (v0 + v1) * t_free + v1 * (dt_s - t_free)  # [m]

        # Pose: an exact arc at the mid-step road-wheel angle.
        kappa = np.tan(0.5 * (s0 + s1) / p.steering_ratio) / p.wheelbase_m
        dyaw = kappa * dist
        chord = dist * np.sinc(dyaw / (2.0 * math.pi))  # sin(dyaw/2)/(dyaw/2), safe at 0
        heading = self.yaw + 0.5 * dyaw
        new = {
            "x": self.x + chord * np.cos(heading),
            "y": self.y + chord * np.sin(heading),
            "yaw": _wrap(self.yaw + dyaw),
            "speed_mps": v1,
            "steer_wheel_rad": s1,
            "speed_integral_m": integral,
            "accel_mps2": (v1 - v0) / dt_s,  # effective, after the speed bounds
        }
        # In place, so that views of the state arrays held by the env stay valid.
        for name, value in new.items():
            if mask is None:
                getattr(self, name)[:] = value
            else:
                getattr(self, name)[mask] = value[mask]


def _clip(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``np.clip`` for floats, without its Python overhead (this is the hot path)."""
    return np.minimum(np.maximum(a, lo), hi)


def _per_vehicle(value: np.ndarray | float, n: int) -> np.ndarray:
    """A command as an (n,) float array (a scalar applies to every vehicle)."""
    arr = np.asarray(value, dtype=np.float64)
    return arr if arr.shape == (n,) else np.broadcast_to(arr, (n,))


def _wrap(angle_rad: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return math.pi - np.mod(math.pi - angle_rad, 2.0 * math.pi)
