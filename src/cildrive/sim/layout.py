"""Layout builders for ring-and-grid road networks, and narrow tracks built on them.

Every scene here is a *ring* (a closed road around a rectangle, its corners rounded by
circular arcs, optionally bulged outwards by S-shaped bumps) with a grid of straight cross
roads inside it. Where a cross road meets the ring there is a T-junction; where two cross
roads cross, a 4-way crossing. :func:`build_track` turns such a layout into a narrow
track; :func:`cildrive.sim.lot_layout.build_lot` into a parking lot. The built-in scenes
(:mod:`cildrive.sim.builtin`) are fixed layouts; :mod:`cildrive.sim.generator` draws
random ones.

Grid indices: column ``i`` runs along ``x = xs[i]``, row ``j`` along ``y = ys[j]``; the
ring lies on the outer columns and rows; node ``n{i}_{j}`` sits at ``(xs[i], ys[j])``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from cildrive.core.errors import SceneError
from cildrive.sim import measure
from cildrive.sim.scene import (
    ArcSegment,
    AreaEdits,
    Ground,
    GroundMaterial,
    Intersection,
    LineSegment,
    Marking,
    MarkingKind,
    Node,
    Pose2D,
    Road,
    Scene,
    Segment,
    StartPose,
    rectangle,
    segments_end,
    transform_points,
)

WHITE = (0.85, 0.85, 0.8)  # linear RGB
YELLOW = (0.8, 0.55, 0.02)


# ====================================================================== the road network
@dataclass(frozen=True, kw_only=True)
class Bump:
    """An outward bulge on one ring side: arcs turning by -a, +2a, -a (net zero)."""

    side: int  # 0 south, 1 east, 2 north, 3 west
    radius_m: float
    angle_rad: float

    @property
    def length_m(self) -> float:  # along the side
        return 4.0 * self.radius_m * math.sin(self.angle_rad)


@dataclass(frozen=True, kw_only=True)
class Gate:
    """A short straight narrow passage in the middle of one inner grid edge."""

    line: str  # "col" or "row"
    index: int  # inner column 1..n-2 or inner row 1..m-2
    segment: int  # the edge between grid nodes ``segment`` and ``segment + 1`` along it
    width_m: float
    length_m: float


@dataclass(frozen=True, kw_only=True)
class RingGrid:
    """A ring road with rounded corners around a grid of straight cross roads.

    Widths given as one value apply to all roads of that kind. Ring roads are numbered
    counter-clockwise from the first junction met going east along the south side
    (then up the east side, west along the north side, down the west side).
    """

    xs: tuple[float, ...]  # [m] column centerlines; xs[0] and xs[-1] are ring sides
    ys: tuple[float, ...]  # [m] row centerlines
    corner_radii_m: tuple[float, float, float, float]  # SW, SE, NE, NW
    ring_widths_m: tuple[float, ...]
    col_widths_m: tuple[float, ...] = ()
    row_widths_m: tuple[float, ...] = ()
    bumps: tuple[Bump, ...] = ()
    gates: tuple[Gate, ...] = ()
    drop_unfit_bumps: bool = False  # the generator's bumps may not fit; skip those

    def __post_init__(self) -> None:
        if len(self.xs) < 2 or len(self.ys) < 2 or len(self.xs) + len(self.ys) < 5:
            raise SceneError("a ring grid needs at least one inner column or row")
        if any(b <= a for a, b in zip(self.xs, self.xs[1:], strict=False)) or any(
            b <= a for a, b in zip(self.ys, self.ys[1:], strict=False)
        ):
            raise SceneError("grid positions must increase")

    @property
    def n_ring_roads(self) -> int:
        return 2 * (len(self.xs) - 2) + 2 * (len(self.ys) - 2)


def _broadcast(values: tuple[float, ...], count: int, what: str) -> list[float]:
    if len(values) == 1:
        return [float(values[0])] * count
    if len(values) != count:
        raise SceneError(f"{what}: {len(values)} widths given for {count} roads")
    return [float(v) for v in values]


def _node_id(key: tuple[int, int]) -> str:
    return f"n{key[0]}_{key[1]}"


def _ring_sides(g: RingGrid, clear_m: float) -> list[list[tuple]]:
    """The ring as four sides of primitives ('L', length), ('N', key), bumps as ('A', r, a)."""
    xs, ys, (r_sw, r_se, r_ne, r_nw) = g.xs, g.ys, g.corner_radii_m
    n, m = len(xs), len(ys)
    lo_x, hi_x = xs[0] + r_sw, xs[-1] - r_se  # the south side's straight
    lo_y, hi_y = ys[0] + r_se, ys[-1] - r_ne  # the east side's
    top_x, top_lo = xs[-1] - r_ne, xs[0] + r_nw  # the north side's, walked westwards
    left_y, left_lo = ys[-1] - r_nw, ys[0] + r_sw  # the west side's, walked southwards
    specs = [
        (hi_x - lo_x, [(xs[i] - lo_x, (i, 0)) for i in range(1, n - 1)]),
        (hi_y - lo_y, [(ys[j] - lo_y, (n - 1, j)) for j in range(1, m - 1)]),
        (top_x - top_lo, [(top_x - xs[i], (i, m - 1)) for i in range(n - 2, 0, -1)]),
        (left_y - left_lo, [(left_y - ys[j], (0, j)) for j in range(m - 2, 0, -1)]),
    ]
    sides = []
    for k, (length, events) in enumerate(specs):
        # tagged pieces: ("L", length), ("N", node key), ("A", radius, angle)
        prims: list[tuple[Any, ...]] = []
        pos = 0.0
        for at, key in events:
            prims += [("L", at - pos), ("N", key)]
            pos = at
        prims.append(("L", length - pos))
        for idx, p in enumerate(prims):
            near_node = any(q[0] == "N" for q in prims[max(0, idx - 1): idx + 2])
            if p[0] == "L" and p[1] < (clear_m if near_node else 0.0) - 1e-9:
                raise SceneError(f"ring side {k}: a straight of {p[1]:.2f} m is too short "
                                 "between a corner and a junction")
        for bump in (b for b in g.bumps if b.side == k):
            idx = max((i for i, p in enumerate(prims) if p[0] == "L"), key=lambda i: prims[i][1])
            rest = (prims[idx][1] - bump.length_m) / 2.0
            if rest < clear_m:
                if g.drop_unfit_bumps:
                    continue
                raise SceneError(f"ring side {k}: a bump of {bump.length_m:.1f} m does not fit")
            r, a = bump.radius_m, bump.angle_rad
            prims[idx: idx + 1] = [("L", rest), ("A", r, -a), ("A", r, 2 * a), ("A", r, -a),
                                   ("L", rest)]
        sides.append(prims)
    return sides


def _advance(x: float, y: float, h: float, seg: Segment) -> tuple[float, float, float]:
    return segments_end((x, y), h, (seg,))


def _to_segment(p: tuple[Any, ...]) -> Segment:
    return LineSegment(length_m=float(p[1])) if p[0] == "L" else ArcSegment(
        radius_m=float(p[1]), angle_rad=float(p[2]))


def _wrap(a: float) -> float:
    return float(math.atan2(math.sin(a), math.cos(a)))


def ring_grid_roads(g: RingGrid, material: GroundMaterial) -> tuple[list[Node], list[Road]]:
    """The nodes and roads of a ring grid (gates split their edge into three roads)."""
    n, m = len(g.xs), len(g.ys)
    ring_w = _broadcast(g.ring_widths_m, g.n_ring_roads, "ring_widths_m")
    col_w = _broadcast(g.col_widths_m or (ring_w[0],), n - 2, "col_widths_m")
    row_w = _broadcast(g.row_widths_m or (ring_w[0],), m - 2, "row_widths_m")
    clear = max(ring_w + col_w + row_w) / 2.0 + 1.0
    corners = [g.corner_radii_m[(k + 1) % 4] for k in range(4)]
    prims: list[tuple] = []
    for side, r in zip(_ring_sides(g, clear), corners, strict=True):
        prims += [*side, ("A", r, math.pi / 2)]
    # Walk the ring once to find the node poses, then cut it into roads at the nodes.
    x, y, h = g.xs[0] + g.corner_radii_m[0], g.ys[0], 0.0
    poses = []
    for p in prims:
        if p[0] == "N":
            poses.append((x, y, h))
            if math.hypot(x - g.xs[p[1][0]], y - g.ys[p[1][1]]) > 1e-6:
                raise SceneError(f"ring does not reach node {_node_id(p[1])}")
        elif p[0] == "L" and p[1] <= 1e-9:
            continue
        else:
            x, y, h = _advance(x, y, h, _to_segment(p))
    first = next(i for i, p in enumerate(prims) if p[0] == "N")
    order = prims[first:] + prims[:first] + [prims[first]]
    roads: list[Road] = []
    start_key, pose_iter = order[0][1], iter(poses)
    start_h = next(pose_iter)[2]
    segs: list[Segment] = []
    for p in order[1:]:
        if p[0] != "N":
            if not (p[0] == "L" and p[1] <= 1e-9):
                segs.append(_to_segment(p))
            continue
        k = len(roads)
        roads.append(Road(id=f"ring{k}", start=_node_id(start_key), end=_node_id(p[1]),
                          width_m=ring_w[k], segments=tuple(segs), heading_rad=_wrap(start_h),
                          material=material))
        start_key, segs = p[1], []
        start_h = next(pose_iter, (0.0, 0.0, 0.0))[2]
    keys = {(i, 0) for i in range(1, n - 1)} | {(i, m - 1) for i in range(1, n - 1)}
    keys |= {(0, j) for j in range(1, m - 1)} | {(n - 1, j) for j in range(1, m - 1)}
    inner: list[tuple[str, tuple, tuple, float, float, float]] = []  # id, a, b, w, len, h
    for i in range(1, n - 1):
        for j in range(m - 1):
            inner.append((f"col{i}_{j}", (i, j), (i, j + 1), col_w[i - 1],
                          g.ys[j + 1] - g.ys[j], math.pi / 2))
            keys |= {(i, j), (i, j + 1)}
    for j in range(1, m - 1):
        for i in range(n - 1):
            inner.append((f"row{j}_{i}", (i, j), (i + 1, j), row_w[j - 1],
                          g.xs[i + 1] - g.xs[i], 0.0))
            keys |= {(i, j), (i + 1, j)}
    nodes = [Node(id=_node_id(k), x=float(g.xs[k[0]]), y=float(g.ys[k[1]])) for k in sorted(keys)]
    gates = {(f"{gt.line}{gt.index}_{gt.segment}"): gt for gt in g.gates}
    for rid, a, b, w, length, h in inner:
        gate = gates.pop(rid, None)
        if gate is None:
            roads.append(Road(id=rid, start=_node_id(a), end=_node_id(b), width_m=w,
                              segments=(LineSegment(length_m=float(length)),), heading_rad=h,
                              material=material))
            continue
        approach = (length - gate.length_m) / 2.0
        if approach < clear + 2.0:
            raise SceneError(f"gate on {rid}: {approach:.1f} m of approach is too short")
        ax, ay = g.xs[a[0]], g.ys[a[1]]
        ga = (ax + approach * math.cos(h), ay + approach * math.sin(h))
        gb = (ax + (approach + gate.length_m) * math.cos(h),
              ay + (approach + gate.length_m) * math.sin(h))
        nodes += [Node(id=f"{rid}_ga", x=float(ga[0]), y=float(ga[1])),
                  Node(id=f"{rid}_gb", x=float(gb[0]), y=float(gb[1]))]
        for part, s, e, pw, pl in (("a", _node_id(a), f"{rid}_ga", w, approach),
                                   ("gate", f"{rid}_ga", f"{rid}_gb", gate.width_m, gate.length_m),
                                   ("b", f"{rid}_gb", _node_id(b), w, approach)):
            roads.append(Road(id=f"{rid}{part}", start=s, end=e, width_m=float(pw),
                              segments=(LineSegment(length_m=float(pl)),), heading_rad=h,
                              material=material))
    if gates:
        raise SceneError(f"gates on edges that do not exist: {', '.join(gates)}")
    return nodes, roads


# ====================================================================== shared helpers
def _coords(poly: Polygon) -> tuple[tuple[float, float], ...]:
    return tuple((float(x), float(y)) for x, y in poly.exterior.coords[:-1])


def fill_trims(nodes: list[Node], roads: list[Road]) -> tuple[tuple[tuple[float, float], ...], ...]:
    """Polygons to cut from the drivable area where a node's junction disc bulges.

    :class:`Scene` fills every node with a disc as wide as its widest road; where roads of
    different widths meet (a gate, a T whose stem is wider than its bar, a width step),
    that disc sticks out past the narrower roads. The cut leaves their clean outline.
    """
    probe = Scene(name="_", nodes=tuple(nodes), roads=tuple(roads))
    bufs = {r.id: LineString(probe.centerlines[r.id]).buffer(
        r.width_m / 2.0, cap_style="flat", join_style="round") for r in roads}
    # Closed by a micrometre: where two flat road ends meet, their union keeps a hairline
    # crack that the disc hides, but a cut would turn into a slit.
    every = shapely.union_all(list(bufs.values())).buffer(1e-6)
    cuts = []
    for node in nodes:
        at = [r for r in roads if node.id in (r.start, r.end)]
        if len(at) < 2:
            continue
        disc = Point(node.x, node.y).buffer(max(r.width_m for r in at) / 2.0, quad_segs=16)
        excess = disc.difference(every)
        for piece in getattr(excess, "geoms", [excess]):
            if isinstance(piece, Polygon) and piece.area > 1e-4:
                cuts.append(_coords(piece))
    return tuple(cuts)


JUNCTION_ZONE_MARGIN_M = 4.0  # how far a zone reaches beyond the crossing roads' edges
PLACEMENT_ZONE_MARGIN_M = 0.5  # the zones that obstacles keep their gaps from


def junction_zones(scene: Scene, margin_m: float = JUNCTION_ZONE_MARGIN_M
                   ) -> tuple[Intersection, ...]:
    """A box around every node where three or more roads meet, ``margin_m`` beyond the roads.

    The box is aligned with the first road at the node; its extent along that road is
    the width of the crossing roads, across it the width of the roads along it, each plus
    ``2 margin_m``. The margin covers where a turn through the junction begins: the
    expert rounds a route's corners to 4 m and pursues a point about 4 m ahead, so it
    starts steering into a turn some 8 m before the node. With zones only as wide as the
    roads, those frames carried the purpose ``follow`` with the steering of a turn, and
    the follow branch cannot tell from the image which way to turn; with the margin the
    command is active (alpha = 0.7 m before the zone) before the turn begins.
    """
    zones = []
    for node_id in measure.junction_nodes(scene):
        ends = measure.road_ends(scene, node_id)
        widths = {r.id: r.width_m for r in scene.roads}
        u = ends[0][1]
        along = [widths[rid] for rid, d in ends if abs(u[0] * d[1] - u[1] * d[0]) < 0.5]
        across = [widths[rid] for rid, d in ends if abs(u[0] * d[1] - u[1] * d[0]) >= 0.5]
        half_u = max(across or along) / 2.0 + margin_m
        half_v = max(along) / 2.0 + margin_m
        node = scene.node_by_id[node_id]
        local = rectangle(2.0 * half_u, 2.0 * half_v)
        pts = transform_points(local, node.x, node.y, math.atan2(u[1], u[0]))
        zones.append(Intersection(id=f"x_{node_id}", node=node_id,
                                  polygon=tuple((float(a), float(b)) for a, b in pts)))
    return tuple(zones)


def edge_markings(
    drivable: BaseGeometry, inset_m: float, width_m: float, colour: tuple[float, float, float],
    dash_m: tuple[float, float] | None = None,
) -> tuple[Marking, ...]:
    """Lines painted along every edge of the drivable area, ``inset_m`` inside it."""
    inner = drivable.buffer(-inset_m, join_style="mitre").simplify(0.02)
    out = []
    for poly in getattr(inner, "geoms", [inner]):
        for ring in [poly.exterior, *poly.interiors]:
            pts = tuple((round(float(x), 4), round(float(y), 4)) for x, y in ring.coords)
            if len(pts) >= 3:
                out.append(Marking(kind=MarkingKind.LANE_LINE, points=pts, width_m=width_m,
                                   colour=colour, dash_m=dash_m))
    return tuple(out)


START_CLEAR_AHEAD_M = 10.0  # no intruding obstacle this far ahead of a start [m]


def pick_starts(
    scene: Scene, count: int, *, min_width_m: float = 4.5, zone_gap_m: float = 4.0,
    obstacle_gap_m: float = 0.6, spacing_m: float = 10.0, step_m: float = 1.0,
) -> tuple[StartPose, ...]:
    """Up to ``count`` start poses on road centerlines, clear of junctions and obstacles.

    Roads are visited longest first, one start per road and round: near the middle first,
    then near the quarters and eighths, on straight stretches where there are any.
    Every other start faces against its road's direction, so both ways are used.
    """
    zones = shapely.union_all([z.shape for z in scene.intersections])
    blocked = measure.obstacle_union(scene).buffer(obstacle_gap_m)
    inner = scene.drivable.buffer(-0.2)
    roads = [r for r in scene.roads if r.width_m >= min_width_m]
    lengths = {r.id: measure.arc_length(scene.centerlines[r.id])[-1] for r in roads}
    roads.sort(key=lambda r: -lengths[r.id])
    curv = {r.id: measure.curvature_samples(scene.centerlines[r.id]) for r in roads}

    # Obstacles that reach into the drivable area must not stand in the first metres
    # ahead of a start: a car starting from rest cannot swerve around them.
    intruders = shapely.union_all(
        [o.footprint for o in scene.obstacles if o.footprint.intersects(scene.drivable)]
    ).buffer(obstacle_gap_m)

    def fits(pose: Pose2D) -> bool:
        fp = measure.car_footprint(pose)
        ahead = shapely.affinity.translate(
            fp, START_CLEAR_AHEAD_M * math.cos(pose.yaw), START_CLEAR_AHEAD_M * math.sin(pose.yaw))
        lane = shapely.union_all([fp, ahead]).convex_hull
        return (inner.contains(fp) and not fp.intersects(blocked)
                and (intruders.is_empty or not lane.intersects(intruders))
                and (zones.is_empty or fp.distance(zones) >= zone_gap_m)
                and all(math.dist((pose.x, pose.y), (o.pose.x, o.pose.y)) >= spacing_m
                        for o in starts))

    starts: list[StartPose] = []
    for frac in (0.5, 0.25, 0.75, 0.125, 0.375, 0.625, 0.875):
        for road in roads:
            if len(starts) >= count:
                return tuple(starts)
            pts, total = scene.centerlines[road.id], lengths[road.id]
            s_k, kappa = curv[road.id]
            reach = int(total / 8.0 / step_m)
            cands = [frac * total + sgn * k * step_m for k in range(reach + 1) for sgn in (1, -1)]
            straight = [c for c in cands
                        if np.all(np.abs(kappa[(s_k > c - 6.0) & (s_k < c + 6.0)]) < 1e-3)]
            backwards = len(starts) % 2 == 1
            for s_m in straight + cands:
                if not 0.0 < s_m < total:
                    continue
                at, t = measure.point_and_tangent(pts, s_m)
                yaw = math.atan2(t[1], t[0]) + (math.pi if backwards else 0.0)
                pose = Pose2D(x=round(float(at[0]), 4), y=round(float(at[1]), 4), yaw=_wrap(yaw))
                if fits(pose):
                    starts.append(StartPose(id=f"start{len(starts)}", pose=pose))
                    break
    return tuple(starts)


def _checked(scene: Scene) -> Scene:
    problems = measure.scene_problems(scene)
    if problems:
        raise SceneError("; ".join(problems), key=scene.name)
    return scene


# ====================================================================== narrow tracks
@dataclass(frozen=True, kw_only=True)
class TrackLayout:
    """A narrow track: a ring grid whose roads all share one width, with edge lines."""

    name: str
    description: str = ""
    grid: RingGrid
    road_material: GroundMaterial = GroundMaterial.ASPHALT
    offroad: GroundMaterial = GroundMaterial.GRASS
    edge_colour: tuple[float, float, float] = WHITE
    edge_dash_m: tuple[float, float] | None = None
    n_starts: int = 8


def build_track(layout: TrackLayout) -> Scene:
    """A track scene from its layout, checked with :func:`measure.scene_problems`."""
    nodes, roads = ring_grid_roads(layout.grid, layout.road_material)
    scene = Scene(name=layout.name, description=layout.description, nodes=tuple(nodes),
                  roads=tuple(roads), ground=Ground(offroad=layout.offroad),
                  area=AreaEdits(subtract=fill_trims(nodes, roads)))
    scene = replace(scene, intersections=junction_zones(scene, PLACEMENT_ZONE_MARGIN_M),
                    markings=edge_markings(scene.drivable, 0.3, 0.15, layout.edge_colour,
                                           layout.edge_dash_m))
    scene = replace(scene, intersections=junction_zones(scene))
    return _checked(replace(scene, starts=pick_starts(scene, layout.n_starts)))

