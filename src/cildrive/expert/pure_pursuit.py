"""Pure pursuit: the expert's steering law on the reference path (paper, section III.C).

The vehicle's reference point is the rear axle (as in :mod:`cildrive.sim.vehicle`). The
look-ahead point is where the reference path, walked forward from the vehicle's
projection onto it, first reaches the distance ``Ld`` from the rear axle (the circle of
radius ``Ld`` around the rear axle cut with the path). Seen from the rear axle, the point
lies at the angle ``alpha`` from the vehicle's heading, and the circular arc through the
rear axle, tangent to the heading, that reaches it has the road-wheel angle

    delta = atan(2 L sin(alpha) / Ld)            L: wheelbase [m]

The look-ahead distance may grow with speed: ``Ld = k v + Ld0``. A short ``Ld`` tracks
tightly but oscillates; a long one is smooth but cuts corners.

Past its end the path continues as a straight ray along its last heading, so that a
vehicle near the end still has a point to steer to.
"""

from __future__ import annotations

import math

import numpy as np

from cildrive.sim.roadgraph import Route

SEARCH_SLACK_M = 6.0  # the circle cut is searched this far beyond Ld along the path [m]


def lookahead_distance(speed_mps: float | np.ndarray, base_m: float, gain_s: float,
                       max_m: float = math.inf) -> float | np.ndarray:
    """``Ld = gain_s * v + base_m`` [m], at most ``max_m``."""
    return np.minimum(gain_s * np.maximum(speed_mps, 0.0) + base_m, max_m)


def pure_pursuit_delta(pose: np.ndarray, target_xy: np.ndarray, wheelbase_m: float
                       ) -> np.ndarray:
    """Road-wheel angle [rad] that steers rear-axle poses (..., 3) onto targets (..., 2).

    ``Ld`` is the actual distance from the rear axle to the target, so this is the
    closed form ``atan(2 L sin(alpha) / Ld)`` exactly.
    """
    pose = np.asarray(pose, dtype=np.float64)
    d = np.asarray(target_xy, dtype=np.float64) - pose[..., :2]
    ld = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-6)
    alpha = np.arctan2(d[..., 1], d[..., 0]) - pose[..., 2]
    return np.arctan(2.0 * wheelbase_m * np.sin(alpha) / ld)


def wheel_from_delta(delta_rad: np.ndarray | float, steering_ratio: float,
                     max_wheel_rad: float) -> np.ndarray:
    """Steering-wheel angle [rad] for a road-wheel angle, clipped to full lock."""
    return np.clip(np.asarray(delta_rad) * steering_ratio, -max_wheel_rad, max_wheel_rad)


def lookahead_point(route: Route, xy: np.ndarray, progress_m: float, ld_m: float
                    ) -> tuple[np.ndarray, float]:
    """The look-ahead point (2,) [m] on ``route`` and its arc length [m].

    The first point, walking forward from ``progress_m``, at distance ``ld_m`` from
    ``xy``. If the vehicle is already ``ld_m`` or more away from its projection (far off
    the path), the point ``ld_m`` further along the path is used instead.
    """
    arc, pts = route.arc_m, route.points
    xy = np.asarray(xy, dtype=np.float64)
    i0 = max(int(np.searchsorted(arc, progress_m, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(arc, progress_m + ld_m + SEARCH_SLACK_M)) + 1, len(arc))
    window = pts[i0:i1]
    dist = np.hypot(window[:, 0] - xy[0], window[:, 1] - xy[1])
    if dist[0] < ld_m:
        out = np.flatnonzero(dist >= ld_m)
        if out.size:  # the path leaves the circle between points k - 1 and k
            k = int(out[0])
            a, b = window[k - 1], window[k]
            t = _circle_cut(a - xy, b - a, ld_m)
            s = arc[i0 + k - 1] + t * (arc[i0 + k] - arc[i0 + k - 1])
            return a + t * (b - a), float(s)
        if i1 == len(arc):  # the path ends inside the circle: cut its continuing ray
            end, u = pts[-1], _end_direction(route)
            t = _circle_cut(end - xy, u, ld_m)
            return end + t * u, float(arc[-1] + t)
    s = progress_m + ld_m
    if s >= arc[-1]:
        return pts[-1] + (s - arc[-1]) * _end_direction(route), float(s)
    j = min(max(int(np.searchsorted(arc, s)), 1), len(arc) - 1)
    t = (s - arc[j - 1]) / max(arc[j] - arc[j - 1], 1e-12)
    return pts[j - 1] + t * (pts[j] - pts[j - 1]), float(s)


def _end_direction(route: Route) -> np.ndarray:
    h = float(route.headings_rad[-1])
    return np.array([math.cos(h), math.sin(h)])


def _circle_cut(p: np.ndarray, d: np.ndarray, r: float) -> float:
    """The largest t >= 0 with |p + t d| = r (p inside the circle, or 0 if none)."""
    a = float(d @ d)
    if a < 1e-18:
        return 0.0
    b = 2.0 * float(p @ d)
    c = float(p @ p) - r * r
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return 0.0
    return max((-b + math.sqrt(disc)) / (2.0 * a), 0.0)


# ------------------------------------------------------------------- the path pursued
CORNER_MIN_RAD = math.radians(5.0)  # heading changes at a node below this stay as they are
CORNER_PROBE_M = 1.0  # the headings into and out of a node are taken this far from it [m]


def round_corners(route: Route, radius_m: float, step_m: float = 0.25) -> Route:
    """The route with its corners at nodes rounded, as the path for pure pursuit.

    A route is a chain of road centrelines; where it turns at a node it has a sharp
    corner, which no car can follow. Each such corner (a heading change of more than
    ``CORNER_MIN_RAD``) is replaced by a curve tangent to the route at both ends: a cubic
    Bezier that is a close approximation of a circular arc of ``radius_m``, starting
    ``radius_m * tan(turn / 2)`` before the node. That distance is shortened where the
    route starts, ends or turns again sooner (the arc is then tighter). ``radius_m = 0``
    returns the route unchanged.

    The result is what the expert pursues; the env keeps measuring progress and lateral
    error against the original route.
    """
    if radius_m <= 0 or not route.visits:
        return route
    arc, length = route.arc_m, route.length_m
    corners = []  # (arc at the node, turn angle, heading in, heading out)
    for v in route.visits:
        if not CORNER_PROBE_M < v.arc_m < length - CORNER_PROBE_M:
            continue
        h_in = _heading_at(route, v.arc_m - CORNER_PROBE_M)
        h_out = _heading_at(route, v.arc_m + CORNER_PROBE_M)
        turn = (h_out - h_in + math.pi) % (2.0 * math.pi) - math.pi
        if abs(turn) >= CORNER_MIN_RAD:
            corners.append((v.arc_m, turn))
    if not corners:
        return route
    pieces, s_done = [], 0.0
    for j, (a, turn) in enumerate(corners):
        room_before = a - (s_done if j == 0 else 0.5 * (a + corners[j - 1][0]))
        room_before = min(room_before, a - s_done)
        room_after = (length - a) if j == len(corners) - 1 else 0.5 * (corners[j + 1][0] - a)
        t = min(radius_m * math.tan(0.5 * abs(turn)), room_before, room_after)
        if t <= step_m:
            continue
        s0, s1 = a - t, a + t
        keep = (arc >= s_done) & (arc < s0)
        p0, p3 = _point_at(route, s0), _point_at(route, s1)
        u0 = _unit(_heading_at(route, s0 + 1e-6))
        u1 = _unit(_heading_at(route, s1 - 1e-6))
        r_eff = t / math.tan(0.5 * abs(turn))
        k = (4.0 / 3.0) * math.tan(0.25 * abs(turn)) * r_eff
        n = max(math.ceil(2.0 * t / step_m), 2)
        u = np.linspace(0.0, 1.0, n + 1)[:, None]
        c1, c2 = p0 + k * u0, p3 - k * u1
        curve = ((1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * c1 + 3 * (1 - u) * u ** 2 * c2
                 + u ** 3 * p3)
        pieces += [route.points[keep], curve[:-1]]
        s_done = s1
    pieces.append(np.vstack([_point_at(route, s_done)[None], route.points[arc > s_done]]))
    points = np.concatenate(pieces, axis=0)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    points = points[np.concatenate([[True], seg > 1e-9])]
    # Node visits are left out: their arc lengths belong to the original route.
    return Route(points=points, edges=route.edges, visits=())


def _point_at(route: Route, s: float) -> np.ndarray:
    arc, pts = route.arc_m, route.points
    return np.array([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])])


def _heading_at(route: Route, s: float) -> float:
    arc = route.arc_m
    j = min(max(int(np.searchsorted(arc, s, side="right")), 1), len(arc) - 1)
    d = route.points[j] - route.points[j - 1]
    return math.atan2(float(d[1]), float(d[0]))


def _unit(h: float) -> np.ndarray:
    return np.array([math.cos(h), math.sin(h)])
