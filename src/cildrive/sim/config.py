"""Configuration of a simulated driving environment."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from cildrive.core.errors import ConfigError
from cildrive.sim.camera import CameraConfig
from cildrive.sim.vehicle import VehicleParams

KMH = 1.0 / 3.6  # [m/s] per [km/h]


class ActionMode(enum.StrEnum):
    """What an action holds."""

    STEER = "steer"  # [steer]; the speed is held at ``cruise_speed_mps``
    STEER_SPEED = "steer_speed"  # [steer, target speed in m/s]


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Everything that decides how an environment steps, renders and ends.

    The steering action is normalised: -1 .. 1 is -540 .. 540 degrees at the steering
    wheel (``vehicle.max_steer_wheel_rad``), positive to the left.
    """

    camera: CameraConfig = field(default_factory=CameraConfig)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    physics_dt_s: float = 0.02  # the vehicle model's integration step
    control_dt_s: float = 0.1  # one env step: the paper's 10 Hz
    action_mode: ActionMode = ActionMode.STEER_SPEED
    cruise_speed_mps: float = 15.0 * KMH  # the paper's 15 km/h
    route_length_m: float = 150.0
    timeout_s: float | None = None  # None: route length at 2 m/s, plus 20 s
    start_lateral_noise_m: float = 0.0  # std of the sideways offset of a start pose
    start_yaw_noise_rad: float = 0.0  # std of the heading offset of a start pose
    randomize_appearance: bool = False  # seeded lighting, colour and texture per episode
    render: bool = True  # False: no camera (the image is all zeros), for fast expert runs
    crash_penalty: float = 10.0  # subtracted from the reward on a crash

    def __post_init__(self) -> None:
        if not self.physics_dt_s > 0:
            raise ConfigError(f"sim.physics_dt_s: must be > 0, got {self.physics_dt_s}")
        ratio = self.control_dt_s / self.physics_dt_s
        if self.control_dt_s <= 0 or abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(
                f"sim.control_dt_s: must be a positive whole multiple of physics_dt_s "
                f"({self.physics_dt_s}), got {self.control_dt_s}"
            )
        if not 0 < self.cruise_speed_mps <= self.vehicle.max_speed_mps:
            raise ConfigError(
                f"sim.cruise_speed_mps: must be in (0, {self.vehicle.max_speed_mps}], "
                f"got {self.cruise_speed_mps}"
            )
        if not self.route_length_m > 0:
            raise ConfigError(f"sim.route_length_m: must be > 0, got {self.route_length_m}")
        if self.timeout_s is not None and not self.timeout_s > 0:
            raise ConfigError(f"sim.timeout_s: must be > 0 or null, got {self.timeout_s}")
        for name in ("start_lateral_noise_m", "start_yaw_noise_rad", "crash_penalty"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"sim.{name}: must be a finite number >= 0, got {v}")
        if not isinstance(self.action_mode, ActionMode):
            raise ConfigError(f"sim.action_mode: one of {[m.value for m in ActionMode]}")

    @property
    def substeps(self) -> int:
        return round(self.control_dt_s / self.physics_dt_s)

    def timeout_for(self, route_length_m: float) -> float:
        """The time [s] an episode on a route of this length may take."""
        if self.timeout_s is not None:
            return self.timeout_s
        return route_length_m / 2.0 + 20.0
