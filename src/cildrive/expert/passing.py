"""The expert passes a slow or stopped agent ahead, or one coming the other way, where
there is room; otherwise it follows or waits (:mod:`cildrive.expert.yielding`).

Per vehicle and control step (:meth:`Passing.plan`), for the agents of its episode:

1. *Candidates*: agents standing in the path's corridor now (their centre projects onto
   the stretch of path ahead within half the car's width, ``lateral_margin_m`` of the
   yielding and their bounding radius) and not yet behind the car. Their velocity over
   the next half second, taken along and across the path, sorts them: one moving across
   faster than ``crossing_above_mps`` is crossing and is only yielded to; one moving
   along it faster than ``slow_below_mps`` is followed; the others, slow, stopped, not
   started yet, or oncoming, may be passed.
2. *The time the pass takes*: at cruise speed, until the car's rear axle is ``clear_m``
   beyond the agent's far end, closing at ``cruise - v_along`` (``v_along`` is negative
   for an oncoming agent). A pass longer than ``horizon_s`` is not tried.
3. *The ground the agent sweeps meanwhile*: the union of its footprints at its own future
   poses (the expert is privileged) every ``step_s``, from now to the end of the pass.
4. That ground is an obstacle for the avoidance planner
   (:meth:`cildrive.expert.avoidance.ObstacleMap.zones`), together with the scene's own
   obstacles, over the stations from the car's rear to ``look_m`` past its front. *Room*
   is a way past with the full avoidance margins (``min_margin_scale``): then the car
   shifts by that zone's offset, its yielding leaves the passed agents out and watches
   the others over the strip between the path and the offset. Without room, nothing
   changes: the yielding follows the agent, or waits for it.

A pass, once begun, is held with its last zones while the car is alongside the agent,
even if a later step finds no room (a car beside an agent cannot stop behind it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import shapely

from cildrive.core.checks import non_negative, positive
from cildrive.core.config import check
from cildrive.expert.avoidance import (
    OUTLINE_STEP_M,
    AvoidanceConfig,
    AvoidanceProfile,
    ObstacleMap,
    Zone,
)
from cildrive.expert.yielding import YieldConfig, future_poses, path_window, project_onto
from cildrive.sim.agents import AgentWorld
from cildrive.sim.roadgraph import Route
from cildrive.sim.vehicle import VehicleParams

AGENT_PREFIX = "agent:"  # the zones of a pass name the agents they pass so
VELOCITY_DT_S = 0.5  # an agent's velocity is its displacement over this time


@dataclass(frozen=True, kw_only=True)
class PassConfig:
    """When and how the expert passes agents moving along its path."""

    slow_below_mps: float = 2.5  # an agent ahead is passed only if it moves at most this fast
    crossing_above_mps: float = 0.5  # moving across the path faster than this: never passed
    horizon_s: float = 20.0  # the longest pass that is tried [s]
    step_s: float = 0.25  # the sampling of the ground an agent sweeps [s]
    look_m: float = 30.0  # how far past the front bumper agents are looked for [m]
    clear_m: float = 2.0  # the pass ends with the rear axle this far beyond the agent [m]
    min_margin_scale: float = 1.0  # room: a way past with this share of the margins

    def __post_init__(self) -> None:
        for f in fields(self):
            non_negative(getattr(self, f.name), f"expert.passing.{f.name}")
        for name in ("horizon_s", "step_s", "look_m"):
            positive(getattr(self, name), f"expert.passing.{name}")
        check(self.min_margin_scale <= 1.0, "expert.passing.min_margin_scale",
              f"must be at most 1, got {self.min_margin_scale}")


@dataclass(frozen=True)
class PassPlan:
    """What one vehicle does this step: the avoidance profile to steer by, the agents it
    passes (not yielded to) and the lateral strip (right, left) [m] its yielding watches."""

    profile: AvoidanceProfile
    passed: frozenset[str] = frozenset()
    widen_m: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class _Held:
    zones: tuple[Zone, ...]
    passed: frozenset[str]
    widen_m: tuple[float, float]


class Passing:
    """Passes for the vehicles of a batch whose scene has agents."""

    def __init__(self, vehicle: VehicleParams, config: PassConfig, avoidance: AvoidanceConfig,
                 yielding: YieldConfig, obstacles: ObstacleMap, cruise_mps: float):
        self.vehicle, self.config = vehicle, config
        self.avoidance, self.obstacles = avoidance, obstacles
        self.corridor_m = 0.5 * vehicle.width_m + yielding.lateral_margin_m
        self.cruise_mps = max(float(cruise_mps), 0.5)
        self.held: dict[int, _Held] = {}
        self.last_candidates: dict[int, tuple[str, ...]] = {}  # for tests and plots

    def reset(self, slot: int) -> None:
        """A new episode in ``slot``: no pass under way."""
        self.held.pop(int(slot), None)
        self.last_candidates.pop(int(slot), None)

    def plan(self, slot: int, agents: AgentWorld, path: Route, progress_m: float,
             now_s: float, static: AvoidanceProfile) -> PassPlan:
        """The pass plan of the vehicle in ``slot`` at ``progress_m`` along ``path``;
        ``static`` is its route's profile for the scene's obstacles alone."""
        cfg, veh = self.config, self.vehicle
        slot = int(slot)
        rear = progress_m - veh.rear_overhang_m
        front = progress_m + veh.length_m - veh.rear_overhang_m
        window = path_window(path, rear, front + cfg.look_m)
        strips: list[tuple[str, np.ndarray]] = []
        alongside: set[str] = set()
        for j, track in enumerate(agents.tracks):
            r = track.radius_m
            xy = agents.poses[slot, j, :2]
            if np.abs(window[0] - xy).max(axis=1).min() > self.corridor_m + r + 1.0:
                continue
            now = future_poses(agents, slot, j, now_s, np.array([0.0, VELOCITY_DT_S]))
            arc, lateral = project_onto(window, now[:, :2])
            if abs(float(lateral[0])) > self.corridor_m + r:
                continue
            beyond = float(arc[0]) + r + cfg.clear_m - rear  # how far the rear must still go
            if beyond <= 0.0:
                continue  # behind the car
            k = min(int(np.searchsorted(path.arc_m, arc[0])), len(path.arc_m) - 1)
            heading = float(path.headings_rad[k])
            v = (now[1, :2] - now[0, :2]) / VELOCITY_DT_S
            along = v[0] * math.cos(heading) + v[1] * math.sin(heading)
            across = abs(v[1] * math.cos(heading) - v[0] * math.sin(heading))
            if across > cfg.crossing_above_mps or along > cfg.slow_below_mps:
                continue
            duration = beyond / (self.cruise_mps - along)
            if duration > cfg.horizon_s:
                continue
            taus = np.arange(0.0, duration + cfg.step_s, cfg.step_s)
            poses = future_poses(agents, slot, j, now_s, taus)
            strips.append((AGENT_PREFIX + track.agent.id, _swept(track.footprint_local, poses)))
            if front >= float(arc[0]) - r:
                alongside.add(track.agent.id)
        self.last_candidates[slot] = tuple(name[len(AGENT_PREFIX):] for name, _ in strips)
        if not strips:
            self.held.pop(slot, None)
            return PassPlan(static)
        zones = self.obstacles.zones(path, veh, self.avoidance, lo_m=rear - 1.0,
                                     hi_m=front + cfg.look_m + 10.0, extra=tuple(strips))
        mine = [z for z in zones if any(o.startswith(AGENT_PREFIX) for o in z.obstacles)]
        roomy = all(z.margin_scale >= cfg.min_margin_scale - 1e-9 and
                    (z.offset_m != 0.0 or z.margin_scale > 0.0) for z in mine)
        held = self.held.get(slot)
        if not roomy:
            if held is not None and alongside & held.passed:
                return self._from(static, held)
            self.held.pop(slot, None)
            return PassPlan(static)
        offsets = [z.offset_m for z in mine]
        plan = _Held(tuple(mine), frozenset(name[len(AGENT_PREFIX):] for name, _ in strips),
                     (min([0.0, *offsets]), max([0.0, *offsets])))
        self.held[slot] = plan
        return self._from(static, plan)

    @staticmethod
    def _from(static: AvoidanceProfile, plan: _Held) -> PassPlan:
        """The static profile with the pass's zones in place of the ones they overlap."""
        keep = [z for z in static.zones
                if not any(z.start_m <= m.end_m and m.start_m <= z.end_m for m in plan.zones)]
        zones = tuple(sorted((*keep, *plan.zones), key=lambda z: (z.start_m, z.end_m)))
        profile = AvoidanceProfile(zones, lead_m=static.lead_m, ramp_per_m=static.ramp_per_m,
                                   min_ramp_m=static.min_ramp_m)
        return PassPlan(profile, plan.passed, plan.widen_m)


def _swept(local: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Outline points (M, 2), ``OUTLINE_STEP_M`` apart, of the ground covered by a
    footprint with corners ``local`` (4, 2) at ``poses`` (T, 3)."""
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    x = poses[:, 0:1] + c * local[:, 0] - s * local[:, 1]
    y = poses[:, 1:2] + s * local[:, 0] + c * local[:, 1]
    union = shapely.union_all(shapely.polygons(np.stack([x, y], axis=-1)))
    return shapely.get_coordinates(shapely.segmentize(union.boundary, OUTLINE_STEP_M))
