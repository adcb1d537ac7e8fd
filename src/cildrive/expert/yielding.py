"""The expert yields to moving agents: it slows or stops for one in or entering its path.

For each vehicle and control step (:meth:`Yielding.speed_cap`):

1. Each agent's poses over the next ``horizon_s`` seconds are read off its own motion
   (the expert is privileged; an agent not started yet is taken to start as soon as its
   time trigger allows, which is the cautious reading of a distance trigger).
2. Each future position is projected onto the stretch of the pursued path ahead. It is
   *in the path* if its lateral offset is within half the car's width, the agent's
   bounding radius and ``lateral_margin_m``.
3. Driving on at the cruise speed, the car's body would cover that point of the path
   from ``time_margin_s`` before its front reaches it to ``time_margin_s`` after its rear
   has passed it. If the agent is in the path at such a time, it is a conflict.
   An agent wholly behind the rear bumper (in line with the car) is left out: braking
   would not keep clear of it.
4. The car must then stop ``stop_gap_m`` before the nearest conflict (less the agent's
   radius): the speed cap is ``sqrt(2 * decel_mps2 * room)``, zero without room. It
   drives on at the speed rule's pace once no conflict is left (the agent has crossed,
   or is far enough ahead: a slow car ahead is followed at a distance).

Judging conflicts by the cruise speed rather than the current one keeps the decision from
flickering: a car that has stopped waits until going on *at cruise* would be safe.
Agents moving along the path (a slow or stopped one ahead, or one coming the other way)
are passed where there is room (:mod:`cildrive.expert.passing`); the caps here then leave
them out and watch the others over the wider strip the car drives on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from cildrive.core.checks import non_negative, positive
from cildrive.sim.agents import AgentWorld
from cildrive.sim.roadgraph import Route
from cildrive.sim.vehicle import VehicleParams

WINDOW_STEP = 4  # route points (0.25 m apart) per chord of the path conflicts are found on


@dataclass(frozen=True, kw_only=True)
class YieldConfig:
    """How the expert yields to moving agents."""

    horizon_s: float = 6.0  # how far ahead in time agents are followed
    step_s: float = 0.25  # their sampling in time
    look_m: float = 30.0  # how far along the path ahead conflicts are looked for
    lateral_margin_m: float = 0.6  # beyond the half widths, sideways
    time_margin_s: float = 1.5  # before the front arrives and after the rear has passed
    stop_gap_m: float = 2.0  # wanted gap between the front bumper and the agent
    decel_mps2: float = 1.5  # the braking the speed cap plans with

    def __post_init__(self) -> None:
        for f in fields(self):
            non_negative(getattr(self, f.name), f"expert.yielding.{f.name}")
        for name in ("horizon_s", "step_s", "look_m", "decel_mps2"):
            positive(getattr(self, name), f"expert.yielding.{name}")


class Yielding:
    """Speed caps for the vehicles of a batch whose scene has agents."""

    def __init__(self, vehicle: VehicleParams, config: YieldConfig, cruise_mps: float):
        self.vehicle, self.config = vehicle, config
        self.cruise_mps = max(float(cruise_mps), 0.5)
        self.taus = np.arange(0.0, config.horizon_s + 1e-9, config.step_s)
        self.last_conflict: dict[int, tuple[str, float] | None] = {}  # for tests and plots

    def speed_cap(self, slot: int, agents: AgentWorld, path: Route, progress_m: float,
                  now_s: float, skip: frozenset[str] = frozenset(),
                  widen_m: tuple[float, float] = (0.0, 0.0)) -> float:
        """The highest target speed [m/s] that leaves room to stop for agents (inf: none
        in the way) for the vehicle in ``slot``, at ``progress_m`` along ``path``.

        The agents in ``skip`` are being passed (:mod:`cildrive.expert.passing`) and are
        not yielded to; ``widen_m`` (right, left) [m] stretches the path's corridor
        sideways over the offsets the car drives at while it passes them."""
        cfg, veh = self.config, self.vehicle
        front_m = veh.length_m - veh.rear_overhang_m  # rear axle to the front bumper
        s_front = progress_m + front_m
        window = path_window(path, progress_m - veh.rear_overhang_m, s_front + cfg.look_m)
        best, who = math.inf, None
        corridor = 0.5 * veh.width_m + cfg.lateral_margin_m
        k = min(int(np.searchsorted(path.arc_m, progress_m)), len(path.arc_m) - 1)
        base = np.array([np.interp(progress_m, path.arc_m, path.points[:, 0]),
                         np.interp(progress_m, path.arc_m, path.points[:, 1])])
        ahead = np.array([math.cos(path.headings_rad[k]), math.sin(path.headings_rad[k])])
        for j, track in enumerate(agents.tracks):
            agent = track.agent
            if agent.id in skip:
                continue
            # wholly behind the rear bumper, in line: braking would not help (a slow car
            # just passed, a walker who crossed behind)
            rel = agents.poses[slot, j, :2] - base
            x_rel = rel[0] * ahead[0] + rel[1] * ahead[1]
            y_rel = rel[1] * ahead[0] - rel[0] * ahead[1]
            if x_rel + track.radius_m < -veh.rear_overhang_m and \
                    abs(y_rel) <= corridor + track.radius_m + 1.0:
                continue
            # too far from the stretch ahead to reach it within the horizon at top speed
            reach = corridor + track.radius_m + cfg.horizon_s * max(agent.speeds_mps) + 1.0
            gap = np.linalg.norm(window[0] - agents.poses[slot, j, :2], axis=1).min()
            if gap > reach:
                continue
            poses = future_poses(agents, slot, j, now_s, self.taus)
            arc, lateral = project_onto(window, poses[:, :2])
            r = track.radius_m
            inside = (lateral >= widen_m[0] - corridor - r) & (
                lateral <= widen_m[1] + corridor + r) & (
                arc >= progress_m - veh.rear_overhang_m - r)
            if not inside.any():
                continue
            # when the body would cover each point driving on at cruise
            arrive = (arc - r - s_front) / self.cruise_mps - cfg.time_margin_s
            leave = (arc + r - progress_m + veh.rear_overhang_m) / self.cruise_mps \
                + cfg.time_margin_s
            conflict = inside & (self.taus >= arrive) & (self.taus <= leave)
            if conflict.any():
                a = float(arc[conflict].min()) - r
                if a < best:
                    best, who = a, agent.id
        self.last_conflict[int(slot)] = None if who is None else (who, best)
        if who is None:
            return math.inf
        room = best - cfg.stop_gap_m - s_front
        return math.sqrt(2.0 * cfg.decel_mps2 * room) if room > 0.0 else 0.0


def future_poses(agents: AgentWorld, slot: int, j: int, now_s: float, taus: np.ndarray
                 ) -> np.ndarray:
    """Poses (T, 3) of agent ``j`` of episode ``slot`` at ``taus`` (T,) seconds from now.
    An agent not started yet is taken to start as soon as its time trigger allows."""
    track = agents.tracks[j]
    if agents.started(slot)[j]:
        elapsed = (agents.steps[slot] - agents.start_step[slot, j]) * agents.dt
        future = elapsed + taus
    else:
        future = taus - max(track.agent.start_after_s - now_s, 0.0)
    poses, _ = track.pose(np.where(future > 0.0, future, np.nan))
    return poses


def path_window(path: Route, lo_m: float, hi_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The path's points (K, 2) and arc lengths (K,) between ``lo_m`` and ``hi_m``."""
    arc = path.arc_m
    i0 = min(max(int(np.searchsorted(arc, lo_m)) - 1, 0), len(arc) - 2)
    i1 = min(int(np.searchsorted(arc, hi_m)) + 1, len(arc) - 1)
    # every WINDOW_STEP-th point (the chords of a 1 m step bulge by under 2 cm on the
    # tightest curve, 7 m radius): a quarter of the work of projecting onto every point
    keep = np.unique(np.append(np.arange(i0, i1 + 1, WINDOW_STEP), i1))
    pts, s = path.points[keep], arc[keep]
    if hi_m > arc[-1]:  # the car's body reaches past the route's end: straight on from it
        heading = path.points[-1] - path.points[-2]
        heading = heading / max(float(np.linalg.norm(heading)), 1e-12)
        pts = np.vstack([pts, path.points[-1] + (hi_m - arc[-1]) * heading])
        s = np.append(s, hi_m)
    return pts, s


def project_onto(window: tuple[np.ndarray, np.ndarray], xy: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """Arc length (M,) and signed lateral offset (M,) of points (M, 2) on the window."""
    pts, arc = window
    a, ab = pts[:-1], np.diff(pts, axis=0)  # (K-1, 2)
    ab2 = np.maximum((ab * ab).sum(axis=1), 1e-12)
    rel = xy[:, None, :] - a[None]  # (M, K-1, 2)
    t = np.clip((rel * ab).sum(axis=2) / ab2, 0.0, 1.0)
    d = rel - t[..., None] * ab
    d2 = (d * d).sum(axis=2)
    j = d2.argmin(axis=1)
    rows = np.arange(len(xy))
    cross = ab[j, 0] * rel[rows, j, 1] - ab[j, 1] * rel[rows, j, 0]
    along = arc[j] + t[rows, j] * np.sqrt(ab2[j])
    return along, np.copysign(np.sqrt(d2[rows, j]), cross)
