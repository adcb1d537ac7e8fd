"""The simulation core: N vehicles in one scene, stepped and rendered together.

Both the single Gymnasium env and the batched vector env are thin shells around a
:class:`DriveBatch`, so that one code path decides physics, collisions, progress, episode
ends and the camera. State is held as arrays over the N vehicles; all cameras render in
one OpenGL context and one framebuffer.

One control step (``control_dt_s``, 0.1 s by default) is ``substeps`` physics steps; the
footprint is checked for collisions after every physics step, and a vehicle that crashes
is frozen where it hit. Progress is the arc length of the vehicle's projection onto its
route, tracked in a window around the last value so that routes that cross themselves
are followed along the right branch.

Episode ends, decided here and nowhere else: a crash (any physics step), then a route
deviation (:mod:`cildrive.sim.route_check`, once per control step: a wrong exit of an
intersection zone, or driving onto a road off the route), then success (progress within
:data:`ROUTE_END_TOLERANCE_M` of the route's end), then the timeout. A vehicle that
crashes in a step ends as a crash even if it also left its route in that step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from cildrive.core.checks import all_finite, positive
from cildrive.core.outcomes import Outcome
from cildrive.core.purposes import DrivingPurpose
from cildrive.sim.agents import AgentWorld
from cildrive.sim.camera import Appearance, Renderer
from cildrive.sim.collision import CollisionWorld
from cildrive.sim.config import ActionMode, SimConfig, StartMode
from cildrive.sim.roadgraph import RoadGraph, Route
from cildrive.sim.route_check import RouteCheck
from cildrive.sim.scene import Scene
from cildrive.sim.starts import RoadStarts
from cildrive.sim.vehicle import VehicleBatch

ROUTE_END_TOLERANCE_M = 1.0  # a route counts as finished this close to its end [m]
PROGRESS_BACK_WINDOW_M = 3.0  # how far back the progress search looks [m]
PROGRESS_AHEAD_WINDOW_M = 6.0  # how far ahead, beyond the distance driven in a step [m]

# A purpose provider decides the driving purpose of vehicle i from its route and pose.
PurposeProvider = Callable[[int, Route, np.ndarray], DrivingPurpose]




@dataclass
class StepResult:
    """What one control step gave, as arrays over the N vehicles."""

    reward: np.ndarray  # (N,) float
    terminated: np.ndarray  # (N,) bool: crash or route finished
    truncated: np.ndarray  # (N,) bool: out of time


class DriveBatch:
    """N vehicles driving routes in one scene."""

    def __init__(self, scene: Scene, n: int, config: SimConfig | None = None):
        if n < 1:
            raise ValueError(f"need at least one vehicle, got {n}")
        scene.start()  # SceneError (one line) for a scene without start poses
        self.scene, self.n = scene, n
        self.config = config = config or SimConfig()
        self.graph = RoadGraph(scene)
        self.vehicles = VehicleBatch(n, config.vehicle)
        self.collisions = CollisionWorld(scene)
        self.route_check = RouteCheck(scene, n)
        self.agents = AgentWorld(scene, n, config.physics_dt_s) if scene.agents else None
        self.renderer = Renderer(scene, config.camera, max_batch=n) if config.render else None
        cam = config.camera
        self.images = np.zeros((n, cam.height, cam.width, 3), dtype=np.uint8)
        self.routes: list[Route | None] = [None] * n
        self.progress_m = np.zeros(n)
        self.lateral_m = np.zeros(n)
        self.time_s = np.zeros(n)
        self.timeout_s = np.full(n, math.inf)
        self.outcome = np.full(n, Outcome.RUNNING, dtype=np.int8)
        self.purpose = np.zeros(n, dtype=np.int64)
        self.crash: list[dict[str, Any] | None] = [None] * n
        self.deviation: list[dict[str, Any] | None] = [None] * n
        self.start_id: list[str] = [""] * n
        self.purpose_provider: PurposeProvider | None = None

    # ------------------------------------------------------------------------ episodes
    def reset(
        self,
        indices: Sequence[int],
        rngs: Sequence[np.random.Generator],
        options: Sequence[dict[str, Any] | None] | None = None,
    ) -> None:
        """Start new episodes for the given vehicles, each drawing from its own generator.

        Options (per vehicle, all optional): ``start`` (a start id of the scene),
        ``pose`` ([x, y, yaw], instead of a start), ``route_choices`` (indices taken at
        successive nodes), ``route_length_m``.

        Without ``start`` or ``pose``, ``config.start_mode`` decides: a listed start drawn
        from the scene's, or (``anywhere``) a pose drawn on the roads by
        :class:`cildrive.sim.starts.RoadStarts`, whose start id is ``road:<road id>`` and
        whose sideways and heading noise is applied, and checked, by that sampler.
        """
        cfg = self.config
        options = options or [None] * len(indices)
        for i, rng, opt in zip(indices, rngs, options, strict=True):
            opt = opt or {}
            perturb = True
            if "pose" in opt:
                pose = all_finite(opt["pose"], "options.pose", error=ValueError)
                if pose.shape != (3,):
                    raise ValueError(f"options.pose: must be [x, y, yaw], got shape {pose.shape}")
                x, y, yaw = (float(v) for v in pose)
                self.start_id[i] = "custom"
            elif "start" not in opt and cfg.start_mode is StartMode.ANYWHERE:
                x, y, yaw, road = self.road_starts.sample(
                    rng, lateral_noise_m=cfg.start_lateral_noise_m,
                    yaw_noise_rad=cfg.start_yaw_noise_rad)
                self.start_id[i] = f"road:{road}"
                perturb = False
            else:
                start = (self.scene.start(opt["start"]) if "start" in opt
                         else self.scene.starts[int(rng.integers(len(self.scene.starts)))])
                x, y, yaw = start.pose.x, start.pose.y, start.pose.yaw
                self.start_id[i] = start.id
            if perturb:
                lat = (rng.normal(0.0, cfg.start_lateral_noise_m) if cfg.start_lateral_noise_m
                       else 0.0)
                dyaw = rng.normal(0.0, cfg.start_yaw_noise_rad) if cfg.start_yaw_noise_rad else 0.0
                x, y = x - lat * math.sin(yaw), y + lat * math.cos(yaw)
                yaw = yaw + dyaw
            length = opt.get("route_length_m", cfg.route_length_m)
            length = positive(length.item() if isinstance(length, np.generic) else length,
                              "options.route_length_m", error=ValueError)
            route = self.graph.route(x, y, yaw, length_m=length, rng=rng,
                                     choices=opt.get("route_choices"),
                                     min_intersections=cfg.min_route_intersections)
            self.routes[i] = route
            self.vehicles.reset(i, np.array([[x, y, yaw]]), speed_mps=0.0)
            if self.agents is not None:
                self.agents.reset(i)
            self.progress_m[i], self.lateral_m[i] = route.project(np.array([x, y]), 0.0, 5.0)
            self.time_s[i] = 0.0
            self.timeout_s[i] = cfg.timeout_for(route.length_m)
            self.outcome[i] = Outcome.RUNNING
            self.crash[i] = None
            self.deviation[i] = None
            self.route_check.reset(i, route, np.array([x, y]), float(self.progress_m[i]))
            if self.renderer is not None:
                app = (Appearance.draw(cfg.appearance_style, rng) if cfg.randomize_appearance
                       else Appearance.default())
                self.renderer.set_appearance(i, app)
        self._update_purpose(indices)

    @cached_property
    def road_starts(self) -> RoadStarts:
        """The scene prepared for starts anywhere (built on the first such reset)."""
        return RoadStarts(self.scene, self.config.vehicle)

    def _update_purpose(self, indices: Sequence[int] | np.ndarray) -> None:
        if self.purpose_provider is None:
            return
        poses = self.vehicles.poses()
        for i in indices:
            route = self.routes[i]
            assert route is not None
            self.purpose[i] = int(self.purpose_provider(int(i), route, poses[i]))

    # ---------------------------------------------------------------------------- step
    def commands(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Steering-wheel angle [rad] and target speed [m/s] from (N, A) actions."""
        cfg = self.config
        a = np.asarray(actions, dtype=np.float64).reshape(self.n, -1)
        all_finite(a, "actions", error=ValueError)
        steer = np.clip(a[:, 0], -1.0, 1.0) * cfg.vehicle.max_steer_wheel_rad
        if cfg.action_mode is ActionMode.STEER_SPEED:
            speed = np.clip(a[:, 1], 0.0, cfg.vehicle.max_speed_mps)
        else:
            speed = np.full(self.n, cfg.cruise_speed_mps)
        return steer, speed

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> StepResult:
        """One control step for the ``active`` vehicles (all running ones by default)."""
        cfg = self.config
        running = self.outcome == Outcome.RUNNING
        alive = running if active is None else (running & active)
        steer, speed = self.commands(actions)
        before = self.progress_m.copy()
        newly_crashed = np.zeros(self.n, dtype=bool)
        for _ in range(cfg.substeps):
            if not alive.any():
                break
            idx = np.flatnonzero(alive)
            agents = None
            if self.agents is not None:  # the triggers see the ego where the step starts
                self.agents.advance(idx, self.vehicles.poses()[idx, :2])
                agents = self.agents.footprints(idx)
            self.vehicles.step(steer, speed, cfg.physics_dt_s, active=alive)
            hit = self.collisions.check(self.vehicles.footprints()[idx], agents=agents)
            for j in np.flatnonzero(hit.crashed):
                i = int(idx[j])
                info = hit.describe(int(j))
                info["time_s"] = float(self.time_s[i])
                self.crash[i] = info
                self.outcome[i] = Outcome.CRASH
                newly_crashed[i] = True
                alive[i] = False
        stepped = running if active is None else (running & active)
        self._update_progress(np.flatnonzero(stepped))
        self.time_s[stepped] += cfg.control_dt_s
        for i in np.flatnonzero(stepped).tolist():
            crash = self.crash[i]
            if crash is not None:
                crash["time_s"] = float(self.time_s[i])
        newly_deviated = self._check_route(stepped & ~newly_crashed)
        route_len = np.array([r.length_m if r is not None else math.inf for r in self.routes])
        done_route = stepped & ~newly_crashed & ~newly_deviated & (
            self.progress_m >= route_len - ROUTE_END_TOLERANCE_M
        )
        self.outcome[done_route] = Outcome.SUCCESS
        # A tolerance, as time_s sums 0.1 s steps in floating point (120 of them < 12.0).
        timed_out = stepped & (self.outcome == Outcome.RUNNING) & (
            self.time_s >= self.timeout_s - 1e-9)
        self.outcome[timed_out] = Outcome.TIMEOUT
        self._update_purpose(np.flatnonzero(stepped))
        progress = np.where(stepped, self.progress_m - before, 0.0)
        reward = progress - cfg.crash_penalty * newly_crashed
        return StepResult(reward=reward, terminated=newly_crashed | newly_deviated | done_route,
                          truncated=timed_out)

    def _check_route(self, candidates: np.ndarray) -> np.ndarray:
        """Route deviations of the ``candidates`` (N,) this step; (N,) bool."""
        deviated = np.zeros(self.n, dtype=bool)
        found = self.route_check.check(np.flatnonzero(candidates), self.vehicles.poses()[:, :2],
                                       self.progress_m, self.lateral_m, self.time_s)
        for i, dev in found.items():
            self.deviation[i] = dev
            self.outcome[i] = Outcome.ROUTE_DEVIATION
            deviated[i] = True
        return deviated

    def _update_progress(self, indices: np.ndarray) -> None:
        xy = self.vehicles.poses()[:, :2]
        reach = self.config.vehicle.max_speed_mps * self.config.control_dt_s
        for i in indices:
            route = self.routes[i]
            assert route is not None
            s = float(self.progress_m[i])
            self.progress_m[i], self.lateral_m[i] = route.project(
                xy[i], s - PROGRESS_BACK_WINDOW_M, s + reach + PROGRESS_AHEAD_WINDOW_M
            )

    # ---------------------------------------------------------------------- observing
    def render(self) -> np.ndarray:
        """Camera images (N, H, W, 3) uint8 of every vehicle; zeros when rendering is off."""
        if self.renderer is not None:
            self.renderer.render(self.vehicles.poses(), out=self.images,
                                 agent_poses=None if self.agents is None else self.agents.poses)
        return self.images

    def info(self, i: int) -> dict[str, Any]:
        """What vehicle ``i``'s episode looks like now, for ``info`` dicts."""
        v = self.vehicles
        route = self.routes[i]
        length = route.length_m if route is not None else 0.0
        out = {
            "pose": v.poses()[i].copy(),
            "speed_mps": float(v.speed_mps[i]),
            "steer_wheel_rad": float(v.steer_wheel_rad[i]),
            "progress_m": float(self.progress_m[i]),
            "route_length_m": float(length),
            "route_completion": float(min(self.progress_m[i] / length, 1.0)) if length else 0.0,
            "lateral_error_m": float(self.lateral_m[i]),
            "time_s": float(self.time_s[i]),
            "outcome": Outcome(int(self.outcome[i])).label,
            "crashed": self.crash[i] is not None,
            "crash": self.crash[i],
            "deviation": self.deviation[i],
            "start": self.start_id[i],
            "purpose": int(self.purpose[i]),
        }
        if self.agents is not None:
            out["agents"] = self.agents.describe(i)
        return out

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
