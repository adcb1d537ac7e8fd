"""Obstacle avoidance: how far, and to which side, the look-ahead point moves.

The paper's expert "moves the look-ahead point orthogonal to the vehicle's direction" at
obstacles. How far, and when, is decided here, once per route (the obstacles are static
and the expert is privileged, so it may look at the whole route ahead):

1. Obstacles within reach of the reference path are found with a shapely STRtree, and
   their outlines densified to points ``OUTLINE_STEP_M`` apart.
2. The route is cut into stations ``station_step_m`` apart. A station is a place of the
   rear axle, the car heading along the path there. In that station's vehicle frame the
   body covers ``x`` in ``[-(rear overhang + clear_behind_m), front + clear_ahead_m]``;
   the outline points of each obstacle in that range block the lateral offsets ``c`` of
   the car's centre line in the open interval ``(y_min - half width - margin,
   y_max + half width + margin)``. Working in the vehicle frame (not in path
   coordinates) counts the straight body sticking out of a curve.
3. Where offset 0 (the path itself) is blocked, the station is in a *zone*. For each
   zone, the drivable area is probed across the body from its rear to its front (a shift
   must not go into the edge: the centre line stays ``half width + edge margin`` inside
   it) and one side is chosen for the whole zone: the side whose nearest free offset,
   over all its stations, is smallest. Where no offset is free with the full margins,
   both margins are scaled down together (3/4, 1/2, 1/4, 0) until one is: in a tight
   place the car keeps equal room to both sides.

At run time (:meth:`AvoidanceProfile.shift`) the look-ahead point is shifted by a
trapezoid per zone: the shift ramps in linearly (over ``ramp_per_m`` metres per metre of
offset, at least ``min_ramp_m``) as the look-ahead point approaches the zone, is complete
``lead_m`` before it, is held until the rear axle leaves the zone (the zone's stations
include the body length, so the rear bumper has passed the obstacle), and ramps back out
over the same length: the car moves over before the obstacle and returns to the path
after it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, fields

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import LineString

from cildrive.core.checks import non_negative, positive
from cildrive.sim.roadgraph import Route
from cildrive.sim.scene import Scene
from cildrive.sim.vehicle import VehicleParams

log = logging.getLogger(__name__)

MARGIN_SCALES = (1.0, 0.75, 0.5, 0.25, 0.0)  # tried in order when room is short
OUTLINE_STEP_M = 0.25  # obstacle outlines are densified to this spacing [m]
EDGE_CACHE_ROUTES = 64  # routes whose drivable bounds per station are remembered


@dataclass(frozen=True, kw_only=True)
class AvoidanceConfig:
    """How the expert passes obstacles near its path."""

    margin_m: float = 0.5  # wanted gap between the car's side and an obstacle
    edge_margin_m: float = 0.3  # wanted gap to the drivable edge while shifted
    lead_m: float = 3.0  # the shift is complete when the look-ahead is this far before a zone
    ramp_per_m: float = 4.0  # the shift ramps in over this many metres per metre of offset
    min_ramp_m: float = 4.0  # and over at least this length
    clear_ahead_m: float = 0.5  # extra length in front of the body that must be clear
    clear_behind_m: float = 0.5  # and behind it: the shift is held until the rear passed
    station_step_m: float = 0.5  # spacing of the stations along the route
    probe_m: float = 8.0  # how far across the path the drivable edge is looked for

    def __post_init__(self) -> None:
        for f in fields(self):
            non_negative(getattr(self, f.name), f"expert.avoidance.{f.name}")
        positive(self.station_step_m, "expert.avoidance.station_step_m")
        positive(self.probe_m, "expert.avoidance.probe_m")


@dataclass(frozen=True)
class Zone:
    """A stretch of rear-axle stations where the path itself is blocked."""

    start_m: float  # first blocked station [m along the route]
    end_m: float  # last blocked station [m]
    offset_m: float  # lateral offset of the car's centre line to drive at, left positive
    obstacles: tuple[str, ...]  # ids of the obstacles that block it
    margin_scale: float  # 1.0: full margins; less where room is short


@dataclass(frozen=True)
class AvoidanceProfile:
    """The zones of one route, in route order, and how the shift ramps in and out."""

    zones: tuple[Zone, ...]
    lead_m: float = 3.0
    ramp_per_m: float = 4.0
    min_ramp_m: float = 4.0

    def ramp_m(self, zone: Zone) -> float:
        """Length [m] over which the shift towards ``zone`` ramps in (and back out)."""
        return max(self.min_ramp_m, self.ramp_per_m * abs(zone.offset_m))

    def shift(self, s_car_m: float, s_look_m: float) -> float:
        """Offset [m] (left positive) of the look-ahead point, with the rear axle at
        ``s_car_m`` and the look-ahead point at ``s_look_m`` along the path.

        Per zone, a trapezoid: 0 until the look-ahead point is ``ramp + lead`` before
        the zone, rising linearly to the zone's offset ``lead`` before it, held until the
        rear axle leaves the zone (the rear bumper has passed the obstacle), then falling
        back to 0 over the next ``ramp`` metres of the rear axle. Of overlapping zones the
        largest shift wins.
        """
        best = 0.0
        for z in self.zones:
            ramp = self.ramp_m(z)
            if s_car_m > z.end_m + ramp:
                continue
            if s_look_m < z.start_m - self.lead_m - ramp:
                break  # zones are in route order: the later ones start later still
            rise = (s_look_m - (z.start_m - self.lead_m - ramp)) / ramp
            fall = 1.0 - (s_car_m - z.end_m) / ramp
            value = z.offset_m * min(max(min(rise, fall), 0.0), 1.0)
            if abs(value) > abs(best):
                best = value
        return best


class ObstacleMap:
    """A scene's obstacles and drivable area, prepared for building profiles."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.obstacles = tuple(scene.obstacles)
        self.geoms = np.array([o.footprint for o in self.obstacles], dtype=object)
        self.tree = shapely.STRtree(self.geoms) if self.obstacles else None
        self.drivable = scene.drivable
        self._outlines: dict[int, np.ndarray] = {}
        # drivable bounds of the body at stations of recent routes (the area is static;
        # a pass re-plans the same stations every step): id(route) -> (route, bounds)
        self._edge_cache: dict[int, tuple[Route, dict[tuple[float, float, float, float],
                                                       tuple[float, float]]]] = {}

    def outline(self, k: int) -> np.ndarray:
        """Densified outline points (M, 2) of obstacle ``k``."""
        if k not in self._outlines:
            ring = shapely.segmentize(self.geoms[k].exterior, OUTLINE_STEP_M)
            self._outlines[k] = shapely.get_coordinates(ring)[:-1]
        return self._outlines[k]

    def profile(self, route: Route, vehicle: VehicleParams, config: AvoidanceConfig
                ) -> AvoidanceProfile:
        """The avoidance zones along ``route`` (see the module docstring)."""
        return self._profile(self.zones(route, vehicle, config), config)

    def zones(self, route: Route, vehicle: VehicleParams, config: AvoidanceConfig,
              lo_m: float = 0.0, hi_m: float = math.inf,
              extra: tuple[tuple[str, np.ndarray], ...] = ()) -> tuple[Zone, ...]:
        """The zones of the stations of ``route`` between ``lo_m`` and ``hi_m`` [m], with
        the scene's obstacles and ``extra`` ones: (id, outline points (M, 2)) each, such as
        the ground a moving agent will sweep (:mod:`cildrive.expert.passing`)."""
        hw = 0.5 * vehicle.width_m
        reach = hw + config.margin_m
        back = vehicle.rear_overhang_m + config.clear_behind_m
        front = vehicle.length_m - vehicle.rear_overhang_m + config.clear_ahead_m
        step = config.station_step_m
        stations = np.arange(0.0, route.length_m + 1e-9, step)
        if lo_m > 0.0 or hi_m < route.length_m:
            stations = stations[(stations >= lo_m) & (stations <= hi_m)]
        if stations.size == 0:
            return ()
        ids: list[str] = []
        outlines: list[np.ndarray] = []
        if self.tree is not None:
            i0, i1 = np.searchsorted(route.arc_m, [stations[0], stations[-1]])
            piece = route.points[max(int(i0) - 1, 0): int(i1) + 1]
            line = LineString(piece) if len(piece) >= 2 else shapely.Point(piece[0])
            near = np.sort(self.tree.query(line, predicate="dwithin",
                                           distance=reach + max(back, front)))
            ids = [self.obstacles[int(k)].id for k in near]
            outlines = [self.outline(int(k)) for k in near]
        for name, points in extra:
            ids.append(name)
            outlines.append(np.asarray(points, np.float64).reshape(-1, 2))
        if not outlines:
            return ()
        pts = np.concatenate(outlines)
        first = np.concatenate([[0], np.cumsum([len(o) for o in outlines])[:-1]])
        xy, tangent, normal = _frames(route, stations)
        # Outline points in each station's vehicle frame (K, M): rear axle on the path,
        # heading along it.
        rel = pts[None, :, :] - xy[:, None, :]
        x_loc = np.einsum("kmj,kj->km", rel, tangent)
        y_loc = np.einsum("kmj,kj->km", rel, normal)
        seen = (x_loc >= -back) & (x_loc <= front) & (np.abs(y_loc) <= config.probe_m)
        lo = np.minimum.reduceat(np.where(seen, y_loc, np.inf), first, axis=1)  # (K, J)
        hi = np.maximum.reduceat(np.where(seen, y_loc, -np.inf), first, axis=1)
        blocked = ((lo - reach < 0.0) & (hi + reach > 0.0)).any(axis=1)
        return tuple(self._zone(route, stations, lo, hi, ids, k0, k1, hw, back, front, config)
                     for k0, k1 in _runs(blocked))

    @staticmethod
    def _profile(zones: tuple[Zone, ...], config: AvoidanceConfig) -> AvoidanceProfile:
        return AvoidanceProfile(zones, lead_m=config.lead_m, ramp_per_m=config.ramp_per_m,
                                min_ramp_m=config.min_ramp_m)

    # ------------------------------------------------------------------------ helpers
    def _edges(self, route: Route, s: np.ndarray, back: float, front: float, probe_m: float
               ) -> np.ndarray:
        """Drivable lateral bounds (K, 2) [right, left] of the body at stations ``s``: the
        tightest over probes across it from its rear to its front (remembered per route
        and station)."""
        entry = self._edge_cache.get(id(route))
        if entry is None or entry[0] is not route:
            if len(self._edge_cache) >= EDGE_CACHE_ROUTES:
                self._edge_cache.pop(next(iter(self._edge_cache)))
            entry = self._edge_cache[id(route)] = (route, {})
        known = entry[1]
        keys = [(float(v), back, front, probe_m) for v in s]
        todo = [i for i, k in enumerate(keys) if k not in known]
        if todo:
            fresh = self._probe_edges(route, s[todo], back, front, probe_m)
            for i, row in zip(todo, fresh, strict=True):
                known[keys[i]] = (float(row[0]), float(row[1]))
        return np.array([known[k] for k in keys], dtype=np.float64).reshape(-1, 2)

    def _probe_edges(self, route: Route, s: np.ndarray, back: float, front: float,
                     probe_m: float) -> np.ndarray:
        xy, tangent, normal = _frames(route, s)
        out = np.zeros((s.size, 2))
        out[:, 0], out[:, 1] = -np.inf, np.inf
        for x in np.arange(-back, front + 1e-9, 0.5):
            base = xy + x * tangent
            lines = shapely.linestrings(np.stack([base - probe_m * normal,
                                                  base + probe_m * normal], axis=1))
            cut = shapely.intersection(lines, self.drivable)
            for i, g in enumerate(cut):
                lo, hi = _piece_near_zero(g, base[i], normal[i])
                out[i, 0] = max(out[i, 0], lo)
                out[i, 1] = min(out[i, 1], hi)
        return out

    def _zone(self, route: Route, stations: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              names: list[str], k0: int, k1: int, hw: float, back: float, front: float,
              cfg: AvoidanceConfig) -> Zone:
        """One blocked stretch of stations k0..k1: its side and offset."""
        ks = np.arange(k0, k1 + 1)
        edges = self._edges(route, stations[ks], back, front, cfg.probe_m)
        full = hw + cfg.margin_m
        hit = ((lo[ks] - full < 0.0) & (hi[ks] + full > 0.0)).any(axis=0)
        ids = tuple(sorted(names[j] for j in np.flatnonzero(hit)))
        for scale in MARGIN_SCALES:
            reach = hw + scale * cfg.margin_m
            e = scale * cfg.edge_margin_m
            best: tuple[float, float] | None = None
            for sign in (1.0, -1.0):
                need = 0.0
                for j, k in enumerate(ks):
                    c = _nearest_free(sign, lo[k], hi[k], reach,
                                      edges[j, 0] + hw + e, edges[j, 1] - hw - e)
                    if c is None:
                        need = math.inf
                        break
                    need = max(need, abs(c))
                if math.isfinite(need) and (best is None or need < abs(best[0]) - 1e-9):
                    best = (sign * need, scale)
            if best is not None:
                return Zone(float(stations[k0]), float(stations[k1]), best[0], ids, best[1])
        # Near the route's end the body reaches past it, straight on, where the route
        # would have turned: a dead end there is no sign of trouble.
        level = logging.INFO if stations[k1] + front > route.length_m else logging.WARNING
        log.log(level, "no free way past %s at %.1f-%.1f m along the route",
                ", ".join(ids), stations[k0], stations[k1])
        return Zone(float(stations[k0]), float(stations[k1]), 0.0, ids, 0.0)


def _frames(route: Route, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (K, 2), unit tangents and left normals of ``route`` at arc lengths ``s``."""
    arc, pts = route.arc_m, route.points
    xy = np.stack([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])], axis=1)
    j = np.clip(np.searchsorted(arc, s, side="right"), 1, len(arc) - 1)
    d = pts[j] - pts[j - 1]
    t = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return xy, t, np.stack([-t[:, 1], t[:, 0]], axis=1)


def _piece_near_zero(geom: object, base: np.ndarray, normal: np.ndarray) -> tuple[float, float]:
    """[lo, hi] of the piece of a probe (cut with the drivable area) at or nearest to 0."""
    best, best_gap = (0.0, 0.0), math.inf
    for part in getattr(geom, "geoms", [geom]):
        if part.is_empty or part.geom_type != "LineString":
            continue
        t = (shapely.get_coordinates(part) - base) @ normal
        a, b = float(t.min()), float(t.max())
        gap = 0.0 if a <= 0.0 <= b else min(abs(a), abs(b))
        if gap < best_gap:
            best, best_gap = (a, b), gap
    return best


def _nearest_free(sign: float, lo: np.ndarray, hi: np.ndarray, reach: float,
                  low: float, high: float) -> float | None:
    """The free centre-line offset nearest to 0 on one side (``sign``) that stays within
    [low, high]; obstacle j blocks the open interval (lo[j] - reach, hi[j] + reach)."""
    a, b = lo - reach, hi + reach
    c = 0.0
    moved = True
    while moved:  # push c out of every interval it lies in, away from the path
        inside = (a < c) & (c < b)
        moved = bool(inside.any())
        if moved:
            c = float(b[inside].max()) if sign > 0 else float(a[inside].min())
    if c < low - 1e-9 or c > high + 1e-9:
        return None
    return c


def _runs(mask: ArrayLike) -> list[tuple[int, int]]:
    """(first, last) index of every run of True in a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]]).astype(np.int8)
    edges = np.diff(m)
    return list(zip(np.flatnonzero(edges == 1).tolist(),
                    (np.flatnonzero(edges == -1) - 1).tolist(), strict=True))
