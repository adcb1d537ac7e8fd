"""Measurements of a scene's geometry: widths, curvatures, junction turns, clearances.

Everything here is measured from a built or loaded :class:`~cildrive.sim.scene.Scene`
(its sampled centerlines and its drivable polygon), never read back from the numbers a
builder was given, so that tests and docs can check the geometry a vehicle really meets.
:func:`scene_problems` gathers the validity checks the builders and the generator rely on.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from cildrive.sim.scene import Pose2D, Scene, transform_points

CAR_LENGTH_M = 4.7  # the compact car of the vehicle model
CAR_WIDTH_M = 1.9
CAR_REAR_OVERHANG_M = 0.9  # rear bumper to rear axle (the pose's reference point)
MIN_FREE_WIDTH_M = 2.9  # the free width a route must keep beside any obstacle


# ---------------------------------------------------------------------- polylines
def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length (K,) [m] along a polyline (K, 2), starting at 0."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def point_and_tangent(points: np.ndarray, s_m: float, ds_m: float = 0.5) -> tuple:
    """The point (2,) at arc length ``s_m`` and the unit tangent (2,) there."""
    s = arc_length(points)
    at = np.array([np.interp(s_m, s, points[:, 0]), np.interp(s_m, s, points[:, 1])])
    a, b = max(0.0, s_m - ds_m), min(s[-1], s_m + ds_m)
    d = np.array([np.interp(b, s, points[:, 0]) - np.interp(a, s, points[:, 0]),
                  np.interp(b, s, points[:, 1]) - np.interp(a, s, points[:, 1])])
    return at, d / max(_length(float(d[0]), float(d[1])), 1e-12)


def _length(x: float, y: float) -> float:
    """|(x, y)| as ``sqrt(fma(y, y, x * x))``, the fused multiply-add computed exactly.

    Not ``np.linalg.norm``: a 1-D norm is a BLAS dot, whose kernel, and so the last bit
    of the tangent and of every start yaw built from it, depends on the CPU. This is the
    value the AVX-512 kernel gave when the frozen benchmark scenes were pinned
    (``tests/rollout/test_suite.py``), now the same on every CPU.
    """
    return math.sqrt(float(Fraction(y) * Fraction(y) + Fraction(x * x)))


def curvature_samples(points: np.ndarray, window_m: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Signed curvature [1/m] (left positive) along a polyline, and the arc lengths.

    Menger curvature of the circle through the points ``window_m`` behind, at, and
    ``window_m`` ahead of each sample: exact on a sampled circle whatever the sample
    spacing, and not inflated by the spacing's jitter the way neighbouring triples are.
    """
    s = arc_length(points)
    keep = np.nonzero((s >= s[0] + window_m) & (s <= s[-1] - window_m))[0]
    if keep.size == 0:
        return np.zeros(0), np.zeros(0)
    j = np.searchsorted(s, s[keep] - window_m, side="right") - 1
    k = np.searchsorted(s, s[keep] + window_m, side="left")
    a, b, c = points[j], points[keep], points[k]
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    denom = (np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1)
             * np.linalg.norm(ca, axis=1))
    return s[keep], 2.0 * cross / np.maximum(denom, 1e-12)


def max_curvature(scene: Scene, window_m: float = 1.0) -> dict[str, float]:
    """The largest |curvature| [1/m] along each road's centerline."""
    out = {}
    for road_id, pts in scene.centerlines.items():
        _, kappa = curvature_samples(pts, window_m)
        out[road_id] = float(np.max(np.abs(kappa))) if kappa.size else 0.0
    return out


# ---------------------------------------------------------------------- widths
def _end_clearance_m(scene: Scene, node_id: str, margin_m: float) -> float:
    """How far from a node the cross-sections of a road are free of the node's fill."""
    widths = [r.width_m for r in scene.roads if node_id in (r.start, r.end)]
    return (max(widths) / 2.0 if scene.node_degree[node_id] >= 2 else 0.0) + margin_m


def cross_section(area: BaseGeometry, at: np.ndarray, normal: np.ndarray,
                  half_m: float) -> LineString | None:
    """The piece of ``area`` along the line through ``at`` in direction ``normal``.

    Returns the LineString piece that contains ``at``, or ``None``.
    """
    line = LineString([at - half_m * normal, at + half_m * normal])
    cut = area.intersection(line)
    p = Point(at)
    for piece in getattr(cut, "geoms", [cut]):
        if isinstance(piece, LineString) and not piece.is_empty and piece.distance(p) < 1e-6:
            return piece
    return None


def road_width_samples(
    scene: Scene, step_m: float = 1.0, margin_m: float = 0.5
) -> dict[str, np.ndarray]:
    """Widths [m] of the drivable area across each road, sampled away from its ends.

    At each sample the line perpendicular to the centerline is cut by the drivable area
    and the piece containing the centerline point is measured. Samples closer to a node
    than half the widest road there (plus ``margin_m``) are left out: junction fill and
    neighbouring roads would widen them.
    """
    area = scene.drivable
    out = {}
    for road in scene.roads:
        pts = scene.centerlines[road.id]
        total = arc_length(pts)[-1]
        lo = _end_clearance_m(scene, road.start, margin_m)
        hi = total - _end_clearance_m(scene, road.end, margin_m)
        widths = []
        for s_m in np.arange(lo, hi + 1e-9, step_m):
            at, t = point_and_tangent(pts, float(s_m))
            piece = cross_section(area, at, np.array([-t[1], t[0]]), 1.5 * road.width_m + 1.0)
            widths.append(piece.length if piece is not None else 0.0)
        out[road.id] = np.asarray(widths)
    return out


def road_widths(scene: Scene, step_m: float = 1.0) -> dict[str, float]:
    """The median measured width [m] of each road (NaN for a road too short to sample)."""
    return {k: float(np.median(v)) if v.size else math.nan
            for k, v in road_width_samples(scene, step_m).items()}


# ---------------------------------------------------------------------- junctions
def junction_nodes(scene: Scene) -> list[str]:
    """Nodes where three or more road ends meet (where routes branch)."""
    return [n.id for n in scene.nodes if scene.node_degree[n.id] >= 3]


def intersection_nodes(scene: Scene) -> list[str]:
    """Nodes that carry an intersection zone."""
    return [i.node for i in scene.intersections]


def road_ends(scene: Scene, node_id: str, probe_m: float = 1.0) -> list[tuple[str, np.ndarray]]:
    """(road id, unit direction leaving the node along that road) for each road end."""
    out = []
    for road in scene.roads:
        pts = scene.centerlines[road.id]
        total = arc_length(pts)[-1]
        if road.start == node_id:
            _, t = point_and_tangent(pts, min(probe_m, total / 2), probe_m)
            out.append((road.id, t))
        if road.end == node_id:
            _, t = point_and_tangent(pts, max(total - probe_m, total / 2), probe_m)
            out.append((road.id, -t))
    return out


def junction_turns(scene: Scene) -> dict[str, list[tuple[str, str, float]]]:
    """For each junction node: (road in, road out, heading change [rad], left positive)."""
    out = {}
    for node_id in junction_nodes(scene):
        ends = road_ends(scene, node_id)
        turns = []
        for i, (road_in, d_in) in enumerate(ends):
            arrive = -d_in  # driving towards the node
            for j, (road_out, d_out) in enumerate(ends):
                if i == j:
                    continue
                dh = math.atan2(arrive[0] * d_out[1] - arrive[1] * d_out[0],
                                float(arrive[0] * d_out[0] + arrive[1] * d_out[1]))
                turns.append((road_in, road_out, dh))
        out[node_id] = turns
    return out


def classify_turn(dh_rad: float) -> str:
    """'straight', 'left', 'right' or 'u_turn' for a heading change through a junction."""
    if abs(dh_rad) < math.pi / 4:
        return "straight"
    if abs(dh_rad) > 3 * math.pi / 4:
        return "u_turn"
    return "left" if dh_rad > 0 else "right"


def turn_kinds(scene: Scene) -> set[str]:
    """Which of straight, left and right the junctions of a scene admit."""
    return {classify_turn(dh) for turns in junction_turns(scene).values()
            for _, _, dh in turns} - {"u_turn"}


def graph_connected(scene: Scene) -> bool:
    """Whether every node can be reached from every other along the roads."""
    if not scene.nodes:
        return False
    adj: dict[str, set[str]] = {n.id: set() for n in scene.nodes}
    for r in scene.roads:
        adj[r.start].add(r.end)
        adj[r.end].add(r.start)
    seen, todo = {scene.nodes[0].id}, [scene.nodes[0].id]
    while todo:
        for nxt in adj[todo.pop()] - seen:
            seen.add(nxt)
            todo.append(nxt)
    return len(seen) == len(scene.nodes)


# ---------------------------------------------------------------------- clearances
def car_footprint(
    pose: Pose2D,
    length_m: float = CAR_LENGTH_M,
    width_m: float = CAR_WIDTH_M,
    rear_overhang_m: float = CAR_REAR_OVERHANG_M,
) -> Polygon:
    """The car's footprint for a rear-axle pose."""
    hw = width_m / 2.0
    r, f = -rear_overhang_m, length_m - rear_overhang_m
    local = np.array([[r, -hw], [f, -hw], [f, hw], [r, hw]], dtype=np.float64)
    return Polygon(transform_points(local, pose.x, pose.y, pose.yaw))


def obstacle_union(scene: Scene) -> BaseGeometry:
    """The union of all obstacle footprints (empty geometry when there are none)."""
    return shapely.union_all([o.footprint for o in scene.obstacles])


def intruding_obstacles(scene: Scene, tol_m: float = 1e-3) -> list[str]:
    """Ids of the obstacles whose footprint reaches into the drivable area."""
    area = scene.drivable.buffer(-tol_m)
    return [o.id for o in scene.obstacles if o.footprint.intersects(area)]


def _nearest_road(scene: Scene, p: Point) -> str:
    return min(scene.roads, key=lambda r: LineString(scene.centerlines[r.id]).distance(p)).id


def free_width_past(scene: Scene, obstacle_id: str, step_m: float = 0.25) -> float:
    """The least free width [m] left beside an obstacle, across the road it stands on.

    Cross-sections of the nearest road are taken along the stretch the obstacle covers;
    each is cut by the drivable area and then by every obstacle, and its longest free
    piece is measured.
    """
    obs = {o.id: o for o in scene.obstacles}[obstacle_id]
    road_id = _nearest_road(scene, obs.footprint.centroid)
    pts = scene.centerlines[road_id]
    line = LineString(pts)
    proj = [line.project(Point(c)) for c in obs.footprint.exterior.coords]
    blocked = obstacle_union(scene)
    half = 1.5 * scene.road_by_id[road_id].width_m + 1.0
    least = math.inf
    for s_m in np.arange(min(proj), max(proj) + 1e-9, step_m):
        at, t = point_and_tangent(pts, float(s_m))
        piece = cross_section(scene.drivable, at, np.array([-t[1], t[0]]), half)
        if piece is None:
            continue
        free = piece.difference(blocked)
        lengths = [g.length for g in getattr(free, "geoms", [free]) if not g.is_empty]
        least = min(least, max(lengths, default=0.0))
    return least


def free_space(scene: Scene, clearance_m: float = CAR_WIDTH_M / 2.0) -> BaseGeometry:
    """Where a disc of radius ``clearance_m`` fits: the drivable area, shrunk, less obstacles."""
    shrunk = scene.drivable.buffer(-clearance_m)
    if not scene.obstacles:
        return shrunk
    return shrunk.difference(obstacle_union(scene).buffer(clearance_m))


def n_pieces(geom: BaseGeometry, min_area_m2: float = 0.0) -> int:
    """The number of polygons of a (multi)polygon larger than ``min_area_m2``."""
    if geom.is_empty:
        return 0
    return sum(1 for g in getattr(geom, "geoms", [geom]) if g.area > min_area_m2)


def scene_problems(scene: Scene, min_free_width_m: float = MIN_FREE_WIDTH_M) -> list[str]:
    """What makes a scene unfit to drive in, as readable lines (empty when it is fit)."""
    problems = []
    if not graph_connected(scene):
        problems.append("the road graph is not connected")
    if n_pieces(scene.drivable) != 1:
        problems.append(f"the drivable area has {n_pieces(scene.drivable)} pieces, not 1")
    if not junction_nodes(scene):
        problems.append("no junction (a node where three or more roads meet)")
    zoned = set(intersection_nodes(scene))
    for node_id in junction_nodes(scene):
        if node_id not in zoned:
            problems.append(f"junction node {node_id!r} has no intersection zone")
    blocked = obstacle_union(scene)
    for st in scene.starts:
        fp = car_footprint(st.pose)
        if not scene.drivable.buffer(1e-6).contains(fp):
            problems.append(f"start {st.id!r}: the car is not inside the drivable area")
        if fp.intersects(blocked):
            problems.append(f"start {st.id!r}: the car overlaps an obstacle")
    for obs_id in intruding_obstacles(scene):
        free = free_width_past(scene, obs_id)
        if free < min_free_width_m:
            problems.append(f"obstacle {obs_id!r} leaves {free:.2f} m free, "
                            f"under {min_free_width_m} m")
    if n_pieces(free_space(scene), min_area_m2=1.0) != 1:
        problems.append("obstacles or narrows split the free space: some route is blocked")
    return problems
