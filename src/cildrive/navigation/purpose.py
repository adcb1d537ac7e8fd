"""The driving purpose, as the paper defines it (sections II and IV).

Away from intersections the purpose is *follow*. Once the vehicle comes within
``alpha_m`` (0.7 m) of the next intersection zone on its route, the purpose becomes that
crossing's planned command (straight, left or right). The command is kept until the
vehicle, inside the zone or past it, heads within ``beta_rad`` (0.25 rad) of the
crossing's exit direction; then the purpose is *follow* again and the next crossing is
watched. A crossing the vehicle passes without ever coming within alpha (it left the
route) is skipped once the vehicle is past it.

The logic sees only the vehicle's pose (optionally with Gaussian noise, as the paper's
localisation is noisy) and the plan made before driving; it never sees obstacles. The
same selector decides the purpose for the expert while recording and for a learned
policy at test time. See docs/purposes.md for the rule with a figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from cildrive.core.checks import in_range, non_negative
from cildrive.core.purposes import DrivingPurpose
from cildrive.navigation.planner import Plan, wrap_angle

PROJECT_BACK_M = 3.0  # how far back the progress search looks [m]
PROJECT_AHEAD_M = 8.0  # and how far ahead


@dataclass(frozen=True, kw_only=True)
class PurposeConfig:
    """The paper's switching bounds, and the noise of the pose the logic sees."""

    alpha_m: float = 0.7
    beta_rad: float = 0.25
    position_noise_m: float = 0.0  # std of Gaussian noise on x and y
    yaw_noise_rad: float = 0.0  # std of Gaussian noise on the heading

    def __post_init__(self) -> None:
        for name in ("alpha_m", "position_noise_m", "yaw_noise_rad"):
            non_negative(getattr(self, name), f"purpose.{name}")
        in_range(self.beta_rad, "purpose.beta_rad", low=0.0, high=math.pi)


class PurposeSelector:
    """Decides the driving purpose of one vehicle along one plan, step by step."""

    def __init__(self, plan: Plan, config: PurposeConfig | None = None,
                 rng: np.random.Generator | None = None):
        self.plan = plan
        self.config = config or PurposeConfig()
        if (self.config.position_noise_m or self.config.yaw_noise_rad) and rng is None:
            raise ValueError("pose noise needs a seeded generator (rng)")
        self.rng = rng
        self.next_index = 0  # the crossing watched now
        self.active = False  # its command is the purpose
        self.entered = False  # the vehicle has been inside its zone
        self.progress_m = 0.0

    @property
    def purpose(self) -> DrivingPurpose:
        if self.active:
            return self.plan.crossings[self.next_index].command
        return DrivingPurpose.FOLLOW

    def update(self, pose: np.ndarray) -> DrivingPurpose:
        """The purpose for the vehicle at ``pose`` [x, y, yaw] (the true pose; noise is
        added here)."""
        x, y, yaw = (float(v) for v in pose[:3])
        cfg = self.config
        if self.rng is not None and (cfg.position_noise_m or cfg.yaw_noise_rad):
            x += float(self.rng.normal(0.0, cfg.position_noise_m))
            y += float(self.rng.normal(0.0, cfg.position_noise_m))
            yaw += float(self.rng.normal(0.0, cfg.yaw_noise_rad))
        route = self.plan.route
        self.progress_m, _ = route.project(
            np.array([x, y]), self.progress_m - PROJECT_BACK_M, self.progress_m + PROJECT_AHEAD_M
        )
        crossings = self.plan.crossings
        while self.next_index < len(crossings):
            c = crossings[self.next_index]
            zone = c.intersection.shape
            inside = bool(shapely.contains_xy(zone, x, y))
            if not self.active:
                if zone.distance(shapely.Point(x, y)) <= cfg.alpha_m:
                    self.active = True
                    self.entered = inside
                elif self.progress_m > c.exit_arc_m:
                    self.next_index += 1  # passed without approaching: skip it
                    continue
                break
            self.entered = self.entered or inside or self.progress_m > c.exit_arc_m
            aligned = abs(float(wrap_angle(yaw - c.exit_heading_rad))) <= cfg.beta_rad
            if self.entered and aligned:
                self.active = False
                self.entered = False
                self.next_index += 1
                continue  # the next zone may already be within alpha
            break
        return self.purpose
