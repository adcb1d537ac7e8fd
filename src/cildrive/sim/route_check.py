"""Route following: whether a vehicle has left its planned route, and where.

A running vehicle's episode ends as ``route_deviation`` (:data:`cildrive.core.outcomes.
Outcome.ROUTE_DEVIATION`) when its reference point (the rear axle):

- **wrong exit**: leaves an intersection zone by a road other than the one its route
  leaves that zone's node by. The road left by is the road arm of the zone's node whose
  centerline is nearest the point where it crossed the zone's boundary; the expected
  road is the outgoing edge of the route's visit of that node nearest ahead of the
  vehicle's progress when it entered the zone (no visit there, e.g. the route ends
  inside the zone before its node: nothing is expected, so no exit is wrong);
- **off route**: outside every zone, lies within the half width of a road that is not on
  its route and farther than that road's half width plus :data:`OFF_ROUTE_MARGIN_M`
  from every point of its route (the half width taken from the route's road at the
  nearest route point).

The check runs once per control step, after the physics; :class:`RouteCheck` keeps
per-vehicle state (the zone it is in, what its route expects there, the zones it has
passed). The common case costs a bounding-box test over all vehicles and zones, one
vectorised point-in-polygon call for the few candidates, and a vectorised comparison of
the lateral error with a per-vehicle bound; the exact tests run only at zone
boundaries and for vehicles far from their route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from cildrive.sim.roadgraph import Route, nearest_segment
from cildrive.sim.scene import Scene

OFF_ROUTE_MARGIN_M = 1.0  # beyond the route road's half width before "off route" [m]
ARM_LENGTH_M = 12.0  # how far beyond a zone's extent a road arm is compared at an exit [m]
ENTRY_BACK_M = 5.0  # a node visit may lie this far behind the progress at zone entry [m]

WRONG_EXIT = "wrong_exit"
OFF_ROUTE = "off_route"


@dataclass(frozen=True)
class _Arm:
    """One road leaving a zone's node, as a centerline pointing away from the node."""

    road: str
    points: np.ndarray  # (K, 2) [m], from the node outwards, truncated


class _Vehicle:
    """Per-vehicle state of the check for the current episode."""

    __slots__ = ("expected", "half_width_m", "passes", "point_road", "route",
                 "route_roads", "visit_arcs", "visit_nodes", "visit_out", "zone")

    def __init__(self, route: Route, road_index: dict[str, int], widths_m: np.ndarray):
        self.route = route
        self.visit_arcs = np.array([v.arc_m for v in route.visits], dtype=np.float64)
        self.visit_nodes = [v.node for v in route.visits]
        self.visit_out = [v.outgoing.road for v in route.visits]
        # Which edge (so which road) each route point lies on: edge k ends at visit k.
        k = np.searchsorted(self.visit_arcs, route.arc_m, side="right")
        edge_road = np.array([road_index[e.road] for e in route.edges], dtype=np.int64)
        self.point_road = edge_road[np.minimum(k, len(edge_road) - 1)]
        self.half_width_m = 0.5 * widths_m[self.point_road]
        self.route_roads = {e.road for e in route.edges}
        self.zone = -1  # index of the zone the vehicle is in, -1 for none
        self.expected: str | None = None  # the road the route leaves the current zone by
        self.passes: list[dict[str, Any]] = []


class RouteCheck:
    """A scene's route-following geometry and the per-vehicle state of N vehicles."""

    def __init__(self, scene: Scene, n: int):
        self.scene = scene
        zones = scene.intersections
        self.zone_ids = [z.id for z in zones]
        self.zone_nodes = [z.node for z in zones]
        self.zone_geoms = np.array([shapely.Polygon(z.polygon) for z in zones], dtype=object)
        shapely.prepare(self.zone_geoms)
        self.zone_boxes = (np.array([g.bounds for g in self.zone_geoms], dtype=np.float64)
                           .reshape(-1, 4))
        self.road_ids = [r.id for r in scene.roads]
        self.road_index = {rid: k for k, rid in enumerate(self.road_ids)}
        self.road_widths_m = np.array([r.width_m for r in scene.roads], dtype=np.float64)
        self.road_lines = np.array([shapely.LineString(scene.centerlines[r.id])
                                    for r in scene.roads], dtype=object)
        self.road_tree = shapely.STRtree(self.road_lines)
        self.arms = [self._arms(scene, k) for k in range(len(zones))]
        self.vehicles: list[_Vehicle | None] = [None] * n
        self.min_bound_m = np.full(n, math.inf)  # below this lateral error: on the route [m]

    def _arms(self, scene: Scene, k: int) -> list[_Arm]:
        node = scene.node_by_id[self.zone_nodes[k]]
        x0, y0, x1, y1 = self.zone_boxes[k]
        reach = math.hypot(x1 - x0, y1 - y0) + ARM_LENGTH_M
        arms = []
        for road in scene.roads:
            pts = scene.centerlines[road.id]
            for at_start, oriented in ((road.start, pts), (road.end, pts[::-1])):
                if at_start != node.id:
                    continue
                arc = np.concatenate([[0.0], np.cumsum(
                    np.linalg.norm(np.diff(oriented, axis=0), axis=1))])
                keep = max(int(np.searchsorted(arc, reach)) + 1, 2)
                arms.append(_Arm(road.id, np.ascontiguousarray(oriented[:keep])))
        return arms

    # ---------------------------------------------------------------------- episodes
    def reset(self, i: int, route: Route, xy: np.ndarray, progress_m: float) -> None:
        """Vehicle ``i`` starts an episode on ``route`` at ``xy`` [m]."""
        v = _Vehicle(route, self.road_index, self.road_widths_m)
        self.vehicles[i] = v
        self.min_bound_m[i] = float(v.half_width_m.min()) + OFF_ROUTE_MARGIN_M
        inside = self._zones_of(np.asarray(xy, dtype=np.float64).reshape(1, 2))
        if inside[0] >= 0:
            self._enter(v, int(inside[0]), progress_m)

    def passes(self, i: int) -> list[dict[str, Any]]:
        """The zones vehicle ``i`` has left this episode, in order (see :meth:`check`)."""
        v = self.vehicles[i]
        return [dict(p) for p in v.passes] if v is not None else []

    def current_zone(self, i: int) -> str | None:
        """The id of the zone vehicle ``i``'s reference point is in, or None."""
        v = self.vehicles[i]
        return self.zone_ids[v.zone] if v is not None and v.zone >= 0 else None

    # ------------------------------------------------------------------------- check
    def check(self, idx: np.ndarray, xy: np.ndarray, progress_m: np.ndarray,
              lateral_m: np.ndarray, time_s: np.ndarray) -> dict[int, dict[str, Any]]:
        """Update vehicles ``idx`` at positions ``xy`` (N, 2) [m]; their deviations.

        ``progress_m``, ``lateral_m`` and ``time_s`` are (N,) arrays over all vehicles.
        Returns ``{i: deviation}`` for the vehicles of ``idx`` that left their route in
        this step: ``kind`` ("wrong_exit" or "off_route"), ``x``, ``y`` [m], ``time_s``,
        ``intersection`` (the zone whose wrong exit was taken; for off route the last
        zone passed, or None), ``road_taken``, ``road_expected`` and ``exit_heading_rad``
        (the direction of the road taken, away from the zone's node, where the vehicle
        left the zone; None for off route).
        """
        out: dict[int, dict[str, Any]] = {}
        if idx.size == 0:
            return out
        zones = self._zones_of(xy[idx])
        for j, i in enumerate(idx.tolist()):
            v = self.vehicles[i]
            if v is None or zones[j] == v.zone:
                continue
            if v.zone >= 0:
                dev = self._leave(v, xy[i], float(time_s[i]))
                if dev is not None:
                    out[i] = dev
                    continue
            if zones[j] >= 0:
                self._enter(v, int(zones[j]), float(progress_m[i]))
        # Off route: only outside every zone, and only when the lateral error is large.
        far = np.flatnonzero((zones < 0) & (np.abs(lateral_m[idx]) > self.min_bound_m[idx]))
        for i in idx[far].tolist():
            if i in out:
                continue
            dev = self._off_route(i, xy[i], float(time_s[i]))
            if dev is not None:
                out[i] = dev
        return out

    def _zones_of(self, xy: np.ndarray) -> np.ndarray:
        """Index of the zone holding each point (M,), -1 for none (lowest index wins)."""
        found = np.full(len(xy), -1, dtype=np.int64)
        if not len(self.zone_ids) or not len(xy):
            return found
        b = self.zone_boxes
        x, y = xy[:, 0:1], xy[:, 1:2]
        cand = (x >= b[:, 0]) & (x <= b[:, 2]) & (y >= b[:, 1]) & (y <= b[:, 3])
        pj, pz = np.nonzero(cand)
        if pj.size == 0:
            return found
        hit = shapely.contains_xy(self.zone_geoms[pz], xy[pj, 0], xy[pj, 1])
        for j, z in zip(pj[hit][::-1].tolist(), pz[hit][::-1].tolist(), strict=True):
            found[j] = z  # reversed, so the lowest zone index is written last
        return found

    def _enter(self, v: _Vehicle, zone: int, progress_m: float) -> None:
        v.zone = zone
        v.expected = None
        x0, y0, x1, y1 = self.zone_boxes[zone]
        ahead = math.hypot(x1 - x0, y1 - y0)
        node = self.zone_nodes[zone]
        for k, (arc, n) in enumerate(zip(v.visit_arcs.tolist(), v.visit_nodes, strict=True)):
            if n == node and progress_m - ENTRY_BACK_M <= arc <= progress_m + ahead:
                v.expected = v.visit_out[k]
                break

    def _leave(self, v: _Vehicle, xy: np.ndarray, time_s: float) -> dict[str, Any] | None:
        zone, v.zone = v.zone, -1
        arms = self.arms[zone]
        road, heading = None, None
        if arms:
            best = math.inf
            for arm in arms:
                d, h = _nearest_on(arm.points, xy)
                if d < best:
                    best, road, heading = d, arm.road, h
        correct = None if v.expected is None or road is None else road == v.expected
        v.passes.append({"intersection": self.zone_ids[zone], "road_taken": road,
                         "road_expected": v.expected, "correct": correct,
                         "exit_heading_rad": heading, "time_s": time_s})
        if correct is not False:
            return None
        return {"kind": WRONG_EXIT, "x": float(xy[0]), "y": float(xy[1]), "time_s": time_s,
                "intersection": self.zone_ids[zone], "road_taken": road,
                "road_expected": v.expected, "exit_heading_rad": heading}

    def _off_route(self, i: int, xy: np.ndarray, time_s: float) -> dict[str, Any] | None:
        v = self.vehicles[i]
        assert v is not None
        arc, lateral = v.route.project(xy)
        k = min(int(np.searchsorted(v.route.arc_m, arc)), len(v.point_road) - 1)
        if abs(lateral) <= v.half_width_m[k] + OFF_ROUTE_MARGIN_M:
            return None
        point = shapely.Point(float(xy[0]), float(xy[1]))
        near = self.road_tree.query(point, predicate="dwithin",
                                    distance=float(self.road_widths_m.max()) / 2.0)
        dist = {r: float(shapely.distance(self.road_lines[r], point)) for r in near.tolist()}
        for r in sorted(dist, key=dist.__getitem__):
            rid = self.road_ids[r]
            if rid in v.route_roads:
                continue
            if dist[r] <= self.road_widths_m[r] / 2.0:
                last = v.passes[-1]["intersection"] if v.passes else None
                return {"kind": OFF_ROUTE, "x": float(xy[0]), "y": float(xy[1]),
                        "time_s": time_s, "intersection": last, "road_taken": rid,
                        "road_expected": self.road_ids[int(v.point_road[k])],
                        "exit_heading_rad": None}
        return None


def _nearest_on(points: np.ndarray, xy: np.ndarray) -> tuple[float, float]:
    """(distance [m] from ``xy`` to the polyline, its heading there [rad])."""
    j, _, d2, _ = nearest_segment(points, xy)
    d = points[j + 1] - points[j]
    return math.sqrt(d2), math.atan2(float(d[1]), float(d[0]))
