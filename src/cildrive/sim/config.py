"""Configuration of a simulated driving environment."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from cildrive.core.checks import in_range, integer, non_negative, positive
from cildrive.core.config import check
from cildrive.core.units import KMH
from cildrive.sim.camera import AppearanceStyle, CameraConfig
from cildrive.sim.vehicle import VehicleParams


class ActionMode(enum.StrEnum):
    """What an action holds."""

    STEER = "steer"  # [steer]; the speed is held at ``cruise_speed_mps``
    STEER_SPEED = "steer_speed"  # [steer, target speed in m/s]


class StartMode(enum.StrEnum):
    """Where episodes start."""

    LISTED = "listed"  # one of the scene's start poses
    ANYWHERE = "anywhere"  # a seeded pose anywhere on the roads (cildrive.sim.starts)


MAX_ROUTE_INTERSECTIONS = 50  # the most min_route_intersections may ask for


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Everything that decides how an environment steps, renders and ends.

    The steering action is normalised: -1 .. 1 is full lock either way at the steering
    wheel (``vehicle.max_steer_wheel_rad``, by default
    :data:`cildrive.core.units.FULL_LOCK_WHEEL_DEG` = 540 degrees), positive to the left.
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
    start_mode: StartMode = StartMode.LISTED
    # A route goes on past route_length_m until it has passed this many intersection
    # zones (or meets a dead end); 0: no minimum.
    min_route_intersections: int = 0
    randomize_appearance: bool = False  # seeded lighting, colour and texture per episode
    appearance_style: AppearanceStyle = AppearanceStyle.DAY  # which looks randomize draws
    render: bool = True  # False: no camera (the image is all zeros), for fast expert runs
    crash_penalty: float = 10.0  # subtracted from the reward on a crash

    def __post_init__(self) -> None:
        check(isinstance(self.camera, CameraConfig), "sim.camera", "must be a CameraConfig")
        check(isinstance(self.vehicle, VehicleParams), "sim.vehicle", "must be a VehicleParams")
        positive(self.physics_dt_s, "sim.physics_dt_s")
        control_dt_s = positive(self.control_dt_s, "sim.control_dt_s")
        ratio = control_dt_s / self.physics_dt_s
        check(abs(ratio - round(ratio)) <= 1e-6, "sim.control_dt_s",
              f"must be a positive whole multiple of physics_dt_s ({self.physics_dt_s}), "
              f"got {self.control_dt_s}")
        in_range(self.cruise_speed_mps, "sim.cruise_speed_mps", low=0.0, low_open=True,
                 high=self.vehicle.max_speed_mps)
        positive(self.route_length_m, "sim.route_length_m")
        if self.timeout_s is not None:
            positive(self.timeout_s, "sim.timeout_s")
        for name in ("start_lateral_noise_m", "start_yaw_noise_rad", "crash_penalty"):
            non_negative(getattr(self, name), f"sim.{name}")
        check(isinstance(self.appearance_style, AppearanceStyle), "sim.appearance_style",
              f"one of {[m.value for m in AppearanceStyle]}, got {self.appearance_style!r}")
        check(isinstance(self.action_mode, ActionMode), "sim.action_mode",
              f"one of {[m.value for m in ActionMode]}, got {self.action_mode!r}")
        check(isinstance(self.start_mode, StartMode), "sim.start_mode",
              f"must be one of {[m.value for m in StartMode]}, got {self.start_mode!r}")
        integer(self.min_route_intersections, "sim.min_route_intersections", low=0,
                high=MAX_ROUTE_INTERSECTIONS)

    @property
    def substeps(self) -> int:
        return round(self.control_dt_s / self.physics_dt_s)

    def timeout_for(self, route_length_m: float) -> float:
        """The time [s] an episode on a route of this length may take."""
        if self.timeout_s is not None:
            return self.timeout_s
        return route_length_m / 2.0 + 20.0
