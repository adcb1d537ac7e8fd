"""The expert driver: pure pursuit on the planned route, obstacle avoidance, speed rule.

The expert is privileged: it reads the route, the vehicle's pose and speed, the
scene's obstacles and drivable area, and where the moving agents are and will be.
Nothing else in cildrive may (a learned policy sees only its observation). It drives N
vehicles of one :class:`~cildrive.sim.batch.DriveBatch` at once:
:meth:`ExpertDriver.reset` gives slot ``i`` its plan (and builds the route's avoidance
zones, once), :meth:`ExpertDriver.act` returns the (N, 2) actions
``[steer_norm, target_speed_mps]`` of every slot.

Per vehicle and control step:

1. ``Ld = lookahead_gain_s * v + lookahead_base_m`` (at most ``lookahead_max_m``);
2. the look-ahead point: where the route first leaves the circle of radius ``Ld``
   around the rear axle (:mod:`cildrive.expert.pure_pursuit`);
3. avoidance: the point moves orthogonal to the vehicle's heading by the offset of the
   zone ahead (:mod:`cildrive.expert.avoidance`), divided by the cosine of the angle
   between heading and path, so that it lands on the line offset from the path;
4. ``delta = atan(2 L sin(alpha) / Ld)`` to that point; steering wheel = ``delta`` times
   the steering ratio, clipped to full lock (+-540 deg,
   :data:`cildrive.core.units.FULL_LOCK_WHEEL_DEG`); normalised by full lock;
5. target speed from the normalised steering (:mod:`cildrive.expert.speed`);
6. in a scene with moving agents, at most the speed that leaves room to stop for one in or
   entering the path (:mod:`cildrive.expert.yielding`); before step 3, a slow or stopped
   agent ahead, or one coming the other way, is passed where there is room: it joins the
   obstacles of step 3 and is not yielded to (:mod:`cildrive.expert.passing`).

See docs/expert.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from cildrive.core.checks import finite, non_negative, positive
from cildrive.core.config import build, check
from cildrive.core.outcomes import Outcome
from cildrive.expert.avoidance import AvoidanceConfig, AvoidanceProfile, ObstacleMap
from cildrive.expert.passing import PassConfig, Passing, PassPlan
from cildrive.expert.pure_pursuit import (
    lookahead_distance,
    lookahead_point,
    pure_pursuit_delta,
    round_corners,
    wheel_from_delta,
)
from cildrive.expert.speed import SpeedRule
from cildrive.expert.yielding import YieldConfig, Yielding
from cildrive.navigation.planner import GlobalPlanner, Plan
from cildrive.sim.roadgraph import Route
from cildrive.sim.scene import Scene
from cildrive.sim.vehicle import VehicleParams

if TYPE_CHECKING:
    from cildrive.sim.batch import DriveBatch

MIN_COS = 0.5  # the shift is stretched by at most 2 when heading across the path
PROJECT_BACK_M = 3.0  # progress along the pursued path is searched in this window [m]
PROJECT_AHEAD_M = 8.0


@dataclass(frozen=True, kw_only=True)
class ExpertConfig:
    """How the expert drives. ``avoidance=None`` drives the route blind to obstacles,
    ``yielding=None`` blind to moving agents, ``passing=None`` never passes one (it
    follows or waits; passing needs avoidance and yielding on)."""

    lookahead_base_m: float = 2.5  # Ld0
    lookahead_gain_s: float = 0.4  # k: Ld grows by k metres per m/s
    lookahead_max_m: float = 8.0
    corner_radius_m: float = 4.0  # corners of the route at nodes are rounded to this; 0: not
    avoidance: AvoidanceConfig | None = field(default_factory=AvoidanceConfig)
    speed: SpeedRule = field(default_factory=SpeedRule)
    yielding: YieldConfig | None = field(default_factory=YieldConfig)  # None: blind to agents
    passing: PassConfig | None = field(default_factory=PassConfig)  # None: never passes

    def __post_init__(self) -> None:
        positive(self.lookahead_base_m, "expert.lookahead_base_m")
        non_negative(self.lookahead_gain_s, "expert.lookahead_gain_s")
        check(finite(self.lookahead_max_m, "expert.lookahead_max_m") >= self.lookahead_base_m,
              "expert.lookahead_max_m", f"must be >= lookahead_base_m "
              f"({self.lookahead_base_m}), got {self.lookahead_max_m}")
        non_negative(self.corner_radius_m, "expert.corner_radius_m")
        check(self.avoidance is None or isinstance(self.avoidance, AvoidanceConfig),
              "expert.avoidance", "must be an AvoidanceConfig or None")
        check(isinstance(self.speed, SpeedRule), "expert.speed", "must be a SpeedRule")
        check(self.yielding is None or isinstance(self.yielding, YieldConfig),
              "expert.yielding", "must be a YieldConfig or None")
        check(self.passing is None or isinstance(self.passing, PassConfig),
              "expert.passing", "must be a PassConfig or None")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ExpertConfig:
        """An ExpertConfig from plain values (nested dicts for ``avoidance`` and ``speed``;
        ``avoidance: null`` turns avoidance off), through the typed config loader."""
        return build(cls, values, "expert.")


@dataclass
class _Slot:
    plan: Plan
    path: Route  # the route with rounded corners: what is pursued
    profile: AvoidanceProfile
    progress_m: float = 0.0  # along ``path``


class ExpertDriver:
    """Pure pursuit with obstacle avoidance for the vehicles of one batch.

    Follows the driver protocol of :mod:`cildrive.rollout.harness`: ``reset(slot, plan, rng)``
    and ``act(obs, batch)``. After each :meth:`act`, ``lookahead_xy`` (N, 2) and
    ``shift_m`` (N,) hold the look-ahead points and shifts used, for plots and tests.
    """

    def __init__(self, scene: Scene, vehicle: VehicleParams | None = None,
                 config: ExpertConfig | None = None):
        self.scene = scene
        self.vehicle = vehicle or VehicleParams()
        self.config = config or ExpertConfig()
        self.obstacles = ObstacleMap(scene)
        self.planner = GlobalPlanner(scene)
        self.slots: dict[int, _Slot] = {}
        self.lookahead_xy = np.zeros((0, 2))
        self.shift_m = np.zeros(0)
        cfg = self.config
        self.yielding = (None if cfg.yielding is None else Yielding(
            self.vehicle, cfg.yielding, cfg.speed.cruise_speed_mps))
        self.passing = (None if cfg.passing is None or cfg.yielding is None
                        or cfg.avoidance is None else Passing(
            self.vehicle, cfg.passing, cfg.avoidance, cfg.yielding, self.obstacles,
            cfg.speed.cruise_speed_mps))
        self.plans: dict[int, PassPlan] = {}  # this step's pass plan of each slot

    def reset(self, slot: int, plan: Plan, rng: np.random.Generator | None = None) -> None:
        """Give ``slot`` a new plan (a new episode); the expert draws no random numbers."""
        cfg = self.config
        path = round_corners(plan.route, cfg.corner_radius_m)
        profile = (self.obstacles.profile(path, self.vehicle, cfg.avoidance)
                   if cfg.avoidance is not None else AvoidanceProfile(()))
        self.slots[int(slot)] = _Slot(plan, path, profile)
        if self.passing is not None:
            self.passing.reset(slot)

    def path(self, slot: int) -> Route:
        """The path ``slot`` pursues: its route with the corners rounded."""
        return self.slots[int(slot)].path

    def profile(self, slot: int) -> AvoidanceProfile:
        """The avoidance zones of ``slot``'s route."""
        return self.slots[int(slot)].profile

    def act(self, obs: dict[str, np.ndarray] | None, batch: DriveBatch) -> np.ndarray:
        """Actions (N, 2) ``[steer_norm, target_speed_mps]`` for every vehicle of ``batch``;
        zeros for slots whose episode has ended. A slot whose route is not the one of its
        plan (an env reset the expert was not told of, e.g. an autoreset) is planned anew,
        so the expert can drive any env over this scene; ``obs`` is not used."""

        n = batch.n
        poses = batch.vehicles.poses()
        speeds = batch.vehicles.speed_mps
        out = np.zeros((n, 2))
        targets = poses[:, :2].copy()
        self.shift_m = np.zeros(n)
        self.plans = {}
        live = np.zeros(n, dtype=bool)
        for i in range(n):
            route = batch.routes[i]
            if route is None or batch.outcome[i] != Outcome.RUNNING:
                continue
            st = self.slots.get(i)
            if st is None or st.plan.route is not route:  # a reset the expert was not told of
                self.reset(i, self.planner.plan(route))
                st = self.slots[i]
            st.progress_m, _ = st.path.project(
                poses[i, :2], st.progress_m - PROJECT_BACK_M, st.progress_m + PROJECT_AHEAD_M)
            profile = st.profile
            if batch.agents is not None and self.passing is not None:
                pp = self.passing.plan(i, batch.agents, st.path, st.progress_m,
                                       float(batch.time_s[i]), st.profile)
                self.plans[i], profile = pp, pp.profile
            targets[i], self.shift_m[i] = self._target(st, poses[i], float(speeds[i]), profile)
            live[i] = True
        self.lookahead_xy = targets
        if live.any():
            p = self.vehicle
            delta = pure_pursuit_delta(poses[live], targets[live], p.wheelbase_m)
            wheel = wheel_from_delta(delta, p.steering_ratio, p.max_steer_wheel_rad)
            steer = wheel / p.max_steer_wheel_rad
            out[live, 0] = steer
            out[live, 1] = self.config.speed.target(steer)
            if batch.agents is not None and self.yielding is not None:  # 6. moving agents
                for i in np.flatnonzero(live).tolist():
                    st = self.slots[i]
                    plan = self.plans.get(i)
                    cap = self.yielding.speed_cap(
                        i, batch.agents, st.path, st.progress_m, float(batch.time_s[i]),
                        skip=frozenset() if plan is None else plan.passed,
                        widen_m=(0.0, 0.0) if plan is None else plan.widen_m)
                    out[i, 1] = min(out[i, 1], cap)
        return out

    def command(self, slot: int, pose: np.ndarray, speed_mps: float, progress_m: float
                ) -> tuple[float, float]:
        """``(steer_norm, target_speed_mps)`` for one vehicle outside a batch, with its
        progress ``progress_m`` along :meth:`path` given (for tests)."""
        st = self.slots[int(slot)]
        st.progress_m = float(progress_m)
        target, _ = self._target(st, np.asarray(pose, dtype=np.float64), float(speed_mps),
                                 st.profile)
        p = self.vehicle
        delta = float(pure_pursuit_delta(pose, target, p.wheelbase_m))
        steer = float(wheel_from_delta(delta, p.steering_ratio, p.max_steer_wheel_rad)
                      ) / p.max_steer_wheel_rad
        return steer, float(self.config.speed.target(steer))

    def _target(self, st: _Slot, pose: np.ndarray, speed_mps: float,
                profile: AvoidanceProfile) -> tuple[np.ndarray, float]:
        """The (shifted, by ``profile``) look-ahead point of one vehicle, and its shift [m]."""
        cfg = self.config
        route = st.path
        ld = float(lookahead_distance(speed_mps, cfg.lookahead_base_m, cfg.lookahead_gain_s,
                                      cfg.lookahead_max_m))
        point, s_look = lookahead_point(route, pose[:2], st.progress_m, ld)
        if cfg.avoidance is None or not profile.zones:
            return point, 0.0
        shift = profile.shift(st.progress_m, s_look)
        if shift == 0.0:
            return point, 0.0
        k = min(int(np.searchsorted(route.arc_m, s_look)), len(route.arc_m) - 1)
        cos = max(math.cos(float(pose[2]) - float(route.headings_rad[k])), MIN_COS)
        yaw = float(pose[2])
        normal = np.array([-math.sin(yaw), math.cos(yaw)])  # the vehicle's left
        return point + (shift / cos) * normal, shift
