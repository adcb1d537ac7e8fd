"""Start poses drawn anywhere on a scene's road graph ("starts anywhere").

Instead of one of the scene's listed start poses, an episode can start at a seeded pose
anywhere on the roads: a road chosen with probability proportional to its usable length
(the part of its centerline far enough from every intersection zone), a point along it,
a small sideways and heading offset, and either direction (50/50). A draw is kept only if

- the car's footprint (:meth:`cildrive.sim.vehicle.VehicleParams.local_corners`, the pose
  being the rear axle) lies inside the drivable area shrunk by ``edge_margin_m``;
- the footprint is more than ``obstacle_margin_m`` from every obstacle's footprint;
- the footprint stretched ``zone_clearance_m`` forward does not touch an intersection
  zone (so a run never starts inside a zone or just before one, where the driving
  purpose would already have to be the turn);
- the footprint is more than ``agent_margin_m`` from the path any moving agent sweeps
  (a car standing still at the start cannot get out of the way of a pedestrian that
  walks into it: no driver could avoid that crash).

Otherwise it is drawn again, at most ``max_tries`` times, then a :class:`SceneError`.
Every try takes the same draws from the generator (three uniforms, then two standard
normals), whatever is rejected, so a seed gives the same poses on every machine.

Units: metres and radians, world frame (see :mod:`cildrive.sim.scene`).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Polygon

from cildrive.core.checks import integer, non_negative
from cildrive.core.errors import SceneError
from cildrive.sim.scene import Scene, transform_points
from cildrive.sim.vehicle import VehicleParams

EDGE_MARGIN_M = 0.3  # footprint to the drivable area's edge, at least [m]
OBSTACLE_MARGIN_M = 1.0  # footprint to any obstacle, more than [m]
ZONE_CLEARANCE_M = 6.0  # free of intersection zones ahead of the front bumper [m]
AGENT_MARGIN_M = 6.0  # footprint to the path a moving agent sweeps, more than [m]
MAX_TRIES = 1000  # draws before giving up
NOISE_CLIP_STD = 3.0  # sideways and heading offsets are clipped to this many std

RoadPose = tuple[float, float, float, str]  # x [m], y [m], yaw [rad], road id


class RoadStarts:
    """A scene's geometry prepared for drawing start poses on its roads.

    Build once per scene (the shrunk drivable area and the zone distances cost a few
    milliseconds) and call :meth:`sample` for each episode.
    """

    def __init__(
        self,
        scene: Scene,
        vehicle: VehicleParams | None = None,
        *,
        edge_margin_m: float = EDGE_MARGIN_M,
        obstacle_margin_m: float = OBSTACLE_MARGIN_M,
        zone_clearance_m: float = ZONE_CLEARANCE_M,
        max_tries: int = MAX_TRIES,
        agent_margin_m: float = AGENT_MARGIN_M,
    ) -> None:
        self.scene = scene
        self.vehicle = vehicle = vehicle or VehicleParams()
        self.edge_margin_m = non_negative(edge_margin_m, "edge_margin_m")
        self.obstacle_margin_m = non_negative(obstacle_margin_m, "obstacle_margin_m")
        self.zone_clearance_m = non_negative(zone_clearance_m, "zone_clearance_m")
        self.agent_margin_m = non_negative(agent_margin_m, "agent_margin_m")
        self.sweeps = shapely.union_all([
            shapely.LineString(a.path).buffer(0.5 * max(a.length_m, a.width_m))
            for a in scene.agents])
        shapely.prepare(self.sweeps)
        self.max_tries = integer(max_tries, "max_tries", low=1)
        self.inside = scene.drivable.buffer(-edge_margin_m) if edge_margin_m else scene.drivable
        shapely.prepare(self.inside)
        self.obstacles = shapely.union_all([o.footprint for o in scene.obstacles])
        shapely.prepare(self.obstacles)
        self.zones = shapely.union_all([z.shape for z in scene.intersections])
        shapely.prepare(self.zones)
        front_m = vehicle.length_m - vehicle.rear_overhang_m
        back, hw = -vehicle.rear_overhang_m, 0.5 * vehicle.width_m
        self._body = np.array([[front_m, hw], [back, hw], [back, -hw], [front_m, -hw]])
        ahead = front_m + zone_clearance_m
        self._reach = np.array([[ahead, hw], [back, hw], [back, -hw], [ahead, -hw]])
        # A centerline point is usable if a car there could be clear of the zones facing
        # one way at least: farther from them than a rear corner (facing away).
        clear_m = math.hypot(vehicle.rear_overhang_m, hw)
        self.road_ids: list[str] = []
        self._arcs: list[np.ndarray] = []  # per road: arc length at each point [m]
        self._usable: list[np.ndarray] = []  # per road: usable segments (bool)
        lengths = []
        for road in scene.roads:
            pts = scene.centerlines[road.id]
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
            if scene.intersections:
                far = shapely.distance(shapely.points(pts), self.zones) > clear_m
            else:
                far = np.ones(len(pts), dtype=bool)
            seg = far[:-1] & far[1:]
            self.road_ids.append(road.id)
            self._arcs.append(arc)
            self._usable.append(seg)
            lengths.append(float(np.sum(np.diff(arc)[seg])))
        self.usable_length_m = np.asarray(lengths)  # per road [m]

    # ------------------------------------------------------------------------- checks
    def footprint(self, x: float, y: float, yaw: float) -> Polygon:
        """The car's footprint at a rear-axle pose."""
        return Polygon(transform_points(self._body, x, y, yaw))

    def rejection(self, x: float, y: float, yaw: float) -> str | None:
        """Why a pose is not a valid start ("edge", "obstacle", "zone", "agent"), or None."""
        body = self.footprint(x, y, yaw)
        if not self.inside.covers(body):
            return "edge"
        if self.scene.obstacles and shapely.dwithin(self.obstacles, body,
                                                    self.obstacle_margin_m):
            return "obstacle"
        if self.scene.intersections and self.zones.intersects(
                Polygon(transform_points(self._reach, x, y, yaw))):
            return "zone"
        if self.scene.agents and shapely.dwithin(self.sweeps, body, self.agent_margin_m):
            return "agent"
        return None

    # ----------------------------------------------------------------------- sampling
    def sample(self, rng: np.random.Generator, *, lateral_noise_m: float = 0.0,
               yaw_noise_rad: float = 0.0) -> RoadPose:
        """A start pose (x, y, yaw, road id); the offsets are normal, with these std
        [m] and [rad], clipped to :data:`NOISE_CLIP_STD` std."""
        total = float(self.usable_length_m.sum())
        cum = np.cumsum(self.usable_length_m)
        for _ in range(self.max_tries):
            u = rng.random(3)
            z = np.clip(rng.standard_normal(2), -NOISE_CLIP_STD, NOISE_CLIP_STD)
            if total <= 0.0:
                continue  # the draws are still taken: one pattern per try
            k = min(int(np.searchsorted(cum, u[0] * total, side="right")), len(cum) - 1)
            x, y, tangent = self._point(k, u[1])
            yaw = tangent + (math.pi if u[2] < 0.5 else 0.0) + z[1] * yaw_noise_rad
            lat = z[0] * lateral_noise_m
            x, y = x - lat * math.sin(tangent), y + lat * math.cos(tangent)
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
            if self.rejection(x, y, yaw) is None:
                return x, y, yaw, self.road_ids[k]
        raise SceneError(f"scene {self.scene.name!r}: no road pose clear of obstacles, "
                         f"intersection zones and agents' paths after {self.max_tries} tries",
                         key="roads")

    def _point(self, k: int, u: float) -> tuple[float, float, float]:
        """The point at share ``u`` of road ``k``'s usable length, and the tangent there."""
        pts = self.scene.centerlines[self.road_ids[k]]
        seg_len = np.diff(self._arcs[k])
        usable = np.where(self._usable[k], seg_len, 0.0)
        cum = np.cumsum(usable)
        target = u * float(cum[-1])
        j = min(int(np.searchsorted(cum, target, side="right")), len(cum) - 1)
        while not self._usable[k][j]:  # only at target == cum[-1]: step back onto one
            j -= 1
        t = 1.0 - (float(cum[j]) - target) / float(seg_len[j])
        a, b = pts[j], pts[j + 1]
        xy = a + min(max(t, 0.0), 1.0) * (b - a)
        return float(xy[0]), float(xy[1]), math.atan2(b[1] - a[1], b[0] - a[0])


def sample_road_pose(
    scene: Scene,
    rng: np.random.Generator,
    *,
    vehicle: VehicleParams | None = None,
    lateral_noise_m: float = 0.0,
    yaw_noise_rad: float = 0.0,
    edge_margin_m: float = EDGE_MARGIN_M,
    obstacle_margin_m: float = OBSTACLE_MARGIN_M,
    zone_clearance_m: float = ZONE_CLEARANCE_M,
    max_tries: int = MAX_TRIES,
) -> RoadPose:
    """One start pose (x [m], y [m], yaw [rad], road id) anywhere on the scene's roads.

    For many draws in one scene, build a :class:`RoadStarts` once and call its
    ``sample``; this gives the same poses for the same generator.
    """
    starts = RoadStarts(scene, vehicle, edge_margin_m=edge_margin_m,
                        obstacle_margin_m=obstacle_margin_m,
                        zone_clearance_m=zone_clearance_m, max_tries=max_tries)
    return starts.sample(rng, lateral_noise_m=lateral_noise_m, yaw_noise_rad=yaw_noise_rad)
