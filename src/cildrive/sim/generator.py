"""Procedural scenes: builders for ring-and-grid road networks, and random layouts.

Every scene here is a *ring* (a closed road around a rectangle, its corners rounded by
circular arcs, optionally bulged outwards by S-shaped bumps) with a grid of straight cross
roads inside it. Where a cross road meets the ring there is a T-junction; where two cross
roads cross, a 4-way crossing. :func:`build_track` turns such a layout into a narrow
track; :func:`build_lot` into a parking lot with bays, parked cars, pillars, narrow gates
and obstacles that stick into the aisles. The built-in scenes (:mod:`cildrive.sim.builtin`)
are fixed layouts; :func:`generate_scene` draws random ones from one seeded generator, so
the same seed gives the same scene.

Grid indices: column ``i`` runs along ``x = xs[i]``, row ``j`` along ``y = ys[j]``; the
ring lies on the outer columns and rows; node ``n{i}_{j}`` sits at ``(xs[i], ys[j])``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import LineString, Point, Polygon

from cildrive.errors import SceneError
from cildrive.sim import measure
from cildrive.sim.scene import (
    DEFAULT_COLOUR,
    DEFAULT_HEIGHT_M,
    DEFAULT_SHAPE,
    ArcSegment,
    AreaEdits,
    Ground,
    GroundMaterial,
    Intersection,
    LineSegment,
    Marking,
    MarkingKind,
    Node,
    Obstacle,
    ObstacleKind,
    Pose2D,
    Road,
    Scene,
    StartPose,
    rectangle,
    segments_end,
    transform_points,
)

log = logging.getLogger(__name__)

TRACK_MAX_CURVATURE_PER_M = 0.14  # generated tracks curve no tighter than the paper's
LOT_MAX_CURVATURE_PER_M = 0.1  # generated lot corners likewise
LOT_WIDTH_RANGE_M = (2.7, 10.0)
WHITE = (0.85, 0.85, 0.8)  # linear RGB
YELLOW = (0.8, 0.55, 0.02)
CAR_PALETTE = (
    (0.55, 0.1, 0.1), (0.05, 0.12, 0.4), (0.7, 0.7, 0.7), (0.04, 0.04, 0.05),
    (0.85, 0.85, 0.82), (0.1, 0.3, 0.12), (0.6, 0.45, 0.05), (0.3, 0.32, 0.35),
)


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
        prims, pos = [], 0.0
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


def _advance(x: float, y: float, h: float, seg) -> tuple[float, float, float]:
    return segments_end((x, y), h, (seg,))


def _to_segment(p: tuple):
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
    roads, start_key, pose_iter = [], order[0][1], iter(poses)
    start_h, segs = next(pose_iter)[2], []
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


def junction_zones(scene: Scene, margin_m: float = 0.5) -> tuple[Intersection, ...]:
    """A box around every node where three or more roads meet, as wide as the roads.

    The box is aligned with the first road at the node; its extent along that road is
    the width of the crossing roads, across it the width of the roads along it.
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
    drivable, inset_m: float, width_m: float, colour: tuple[float, float, float],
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
    scene = replace(scene, intersections=junction_zones(scene),
                    markings=edge_markings(scene.drivable, 0.3, 0.15, layout.edge_colour,
                                           layout.edge_dash_m))
    return _checked(replace(scene, starts=pick_starts(scene, layout.n_starts)))


# ====================================================================== parking lots
@dataclass(frozen=True, kw_only=True)
class CarIntrusion:
    """A car parked badly: the bay nearest (x, y) gets a car sticking into its aisle."""

    x: float
    y: float
    depth_m: float  # how far its nose reaches past the aisle's edge


@dataclass(frozen=True, kw_only=True)
class EdgeIntrusion:
    """Pillars or cones standing partly in an aisle, at its edge."""

    kind: ObstacleKind
    road: str
    at: float  # where along the road, as a fraction of its length
    side: int  # +1: the road's left edge (seen from its start), -1: its right edge
    depth_m: float  # how far into the aisle the obstacles reach
    size_m: float  # across the road (and along it, unless ``along_m`` is given)
    along_m: float | None = None
    count: int = 1
    spacing_m: float = 1.2  # between consecutive ones, along the road


@dataclass(frozen=True, kw_only=True)
class LotLayout:
    """A parking lot: aisles on a ring grid, bays beside them, obstacles in and around."""

    name: str
    description: str = ""
    grid: RingGrid
    bay_width_m: float = 2.5
    bay_depth_m: float = 5.0
    block_orientation: tuple[tuple[tuple[int, int], str], ...] = ()  # "x" (default) or "y"
    outer_rows: tuple[bool, bool, bool, bool] = (True, True, True, True)  # S, E, N, W
    occupancy: float = 0.7  # the share of bays with a parked car
    pillar_every: int = 3  # a pillar every so many bays along the rows (0: none)
    pillar_size_m: float = 0.8
    car_intrusions: tuple[CarIntrusion, ...] = ()
    edge_intrusions: tuple[EdgeIntrusion, ...] = ()
    seed: int = 0  # for which bays are taken, the cars' colours and small offsets
    road_material: GroundMaterial = GroundMaterial.ASPHALT
    offroad: GroundMaterial = GroundMaterial.CONCRETE
    bay_line_colour: tuple[float, float, float] = WHITE
    edge_colour: tuple[float, float, float] = YELLOW
    car_colours: tuple[tuple[float, float, float], ...] = CAR_PALETTE
    perimeter_walls: bool = True
    n_starts: int = 8
    strict: bool = True  # raise for an intrusion that cannot be placed (else skip it)


@dataclass(frozen=True)
class _Bay:
    centre: tuple[float, float]
    normal: tuple[float, float]  # unit, from the bay towards its aisle
    width_m: float
    depth_m: float

    def polygon(self) -> Polygon:
        yaw = math.atan2(self.normal[1], self.normal[0])
        return Polygon(transform_points(rectangle(self.depth_m, self.width_m),
                                        self.centre[0], self.centre[1], yaw))

    def front(self) -> np.ndarray:
        return np.asarray(self.centre) + 0.5 * self.depth_m * np.asarray(self.normal)


def _row(axis: str, a0: float, a1: float, front: float, toward: int, depth: float,
         width: float, end_gap: float = 0.3) -> list[_Bay]:
    """Bays side by side along ``axis`` in [a0, a1], their fronts on ``front``."""
    count = int((a1 - a0 - 2 * end_gap) // width)
    first = 0.5 * (a0 + a1) - 0.5 * count * width
    c = front - toward * depth / 2.0
    out = []
    for k in range(max(count, 0)):
        a = first + (k + 0.5) * width
        if axis == "x":
            centre, normal = (a, c), (0.0, float(toward))
        else:
            centre, normal = (c, a), (float(toward), 0.0)
        out.append(_Bay(centre=(float(centre[0]), float(centre[1])), normal=normal,
                        width_m=width, depth_m=depth))
    return out


def _edge_width(scene: Scene, a: tuple[float, float], b: tuple[float, float]) -> float:
    """The widest road along a grid edge (sampled away from its ends)."""
    lines = {r.id: LineString(scene.centerlines[r.id]) for r in scene.roads}
    best = 0.0
    for t in np.linspace(0.25, 0.75, 5):
        p = Point(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
        rid = min(lines, key=lambda k: lines[k].distance(p))
        best = max(best, scene.road_by_id[rid].width_m)
    return best


def _bays_and_pillars(layout: LotLayout, scene: Scene) -> tuple[list[_Bay], list[tuple]]:
    """Bay rows inside every grid block and along the ring's outer sides; pillar spots."""
    xs, ys, d, w = layout.grid.xs, layout.grid.ys, layout.bay_depth_m, layout.bay_width_m
    n, m = len(xs), len(ys)
    wv = {(i, j): _edge_width(scene, (xs[i], ys[j]), (xs[i], ys[j + 1]))
          for i in range(n) for j in range(m - 1)}
    wh = {(i, j): _edge_width(scene, (xs[i], ys[j]), (xs[i + 1], ys[j]))
          for i in range(n - 1) for j in range(m)}
    orient = dict(layout.block_orientation)
    bays: list[_Bay] = []
    pillars: list[tuple[float, float]] = []
    p = layout.pillar_size_m
    for i in range(n - 1):
        for j in range(m - 1):
            x0, x1 = xs[i] + wv[i, j] / 2, xs[i + 1] - wv[i + 1, j] / 2
            y0, y1 = ys[j] + wh[i, j] / 2, ys[j + 1] - wh[i, j + 1] / 2
            axis = orient.get((i, j), "x")
            (a0, a1, c0, c1) = (x0, x1, y0, y1) if axis == "x" else (y0, y1, x0, x1)
            rows = []
            if c1 - c0 >= 2 * d + 0.6:
                rows = [_row(axis, a0, a1, c0, -1, d, w), _row(axis, a0, a1, c1, 1, d, w)]
                spot_c = 0.5 * (c0 + c1) if c1 - c0 - 2 * d >= p + 0.2 else None
            elif c1 - c0 >= d + 0.3:
                rows = [_row(axis, a0, a1, c0, -1, d, w)]
                spot_c = c0 + d + 0.1 + p / 2 if c1 - c0 >= d + p + 0.3 else None
            else:
                spot_c = None
            for row in rows:
                bays += row
            if rows and rows[0] and spot_c is not None and layout.pillar_every > 0:
                edges = [bay.centre[0 if axis == "x" else 1] - w / 2 for bay in rows[0]]
                edges.append(edges[-1] + w)
                for a in edges[:: layout.pillar_every]:
                    pillars.append((a, spot_c) if axis == "x" else (spot_c, a))
    sides = layout.outer_rows
    if sides[0]:
        for i in range(n - 1):
            bays += _row("x", xs[i], xs[i + 1], ys[0] - wh[i, 0] / 2, 1, d, w)
    if sides[2]:
        for i in range(n - 1):
            bays += _row("x", xs[i], xs[i + 1], ys[-1] + wh[i, m - 1] / 2, -1, d, w)
    if sides[3]:
        for j in range(m - 1):
            bays += _row("y", ys[j], ys[j + 1], xs[0] - wv[0, j] / 2, 1, d, w)
    if sides[1]:
        for j in range(m - 1):
            bays += _row("y", ys[j], ys[j + 1], xs[-1] + wv[n - 1, j] / 2, -1, d, w)
    # A bay's front lies on its aisle's edge; it must not reach into any aisle beyond that.
    bays = [b for b in bays if not b.polygon().buffer(-0.05).intersects(scene.drivable)]
    clear = scene.drivable.buffer(p / 2 + 0.3)
    pillars = [(x, y) for x, y in pillars if not clear.contains(Point(x, y))]
    return bays, pillars


def _obstacle(oid: str, kind: ObstacleKind, x: float, y: float, yaw: float, length: float,
              width: float, height: float | None = None, colour=None) -> Obstacle:
    return Obstacle(id=oid, kind=kind, pose=Pose2D(x=float(x), y=float(y), yaw=_wrap(yaw)),
                    length_m=float(length), width_m=float(width),
                    height_m=float(height if height is not None else DEFAULT_HEIGHT_M[kind]),
                    colour=tuple(float(c) for c in (colour or DEFAULT_COLOUR[kind])),
                    shape=DEFAULT_SHAPE[kind])


def _parked_car(oid: str, bay: _Bay, rng: np.random.Generator, colours) -> Obstacle:
    nx, ny = bay.normal
    yaw = math.atan2(ny, nx) + (math.pi if rng.random() < 0.5 else 0.0)
    yaw += float(rng.uniform(-0.02, 0.02))
    side, along = float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.08, 0.08))
    x = bay.centre[0] + along * nx - side * ny
    y = bay.centre[1] + along * ny + side * nx
    colour = colours[int(rng.integers(len(colours)))]
    return _obstacle(oid, ObstacleKind.PARKED_CAR, x, y, yaw, rng.uniform(4.2, 4.6),
                     rng.uniform(1.74, 1.84), rng.uniform(1.4, 1.65), colour)


def _intruding_car(oid: str, bay: _Bay, depth_m: float, colour) -> Obstacle:
    length, (nx, ny) = 4.5, bay.normal
    shift = bay.depth_m / 2.0 + depth_m - length / 2.0
    return _obstacle(oid, ObstacleKind.PARKED_CAR, bay.centre[0] + shift * nx,
                     bay.centre[1] + shift * ny, math.atan2(ny, nx), length, 1.8, 1.5, colour)


def _edge_obstacles(scene: Scene, spec: EdgeIntrusion, k: int) -> list[Obstacle]:
    road = scene.road_by_id[spec.road]
    pts = scene.centerlines[road.id]
    total = measure.arc_length(pts)[-1]
    out = []
    for c in range(spec.count):
        s_m = spec.at * total + (c - (spec.count - 1) / 2.0) * spec.spacing_m
        at, t = measure.point_and_tangent(pts, s_m)
        normal = spec.side * np.array([-t[1], t[0]])
        centre = at + normal * (road.width_m / 2.0 - spec.depth_m + spec.size_m / 2.0)
        out.append(_obstacle(f"intruding_{spec.kind.value}{k}_{c}", spec.kind, centre[0],
                             centre[1], math.atan2(t[1], t[0]), spec.along_m or spec.size_m,
                             spec.size_m))
    return out


def _gate_walls(scene: Scene) -> list[Obstacle]:
    """Walls that fill the room beside each gate up to its neighbours' edges."""
    out = []
    for road in scene.roads:
        if not road.id.endswith("gate"):
            continue
        outer = scene.road_by_id[road.id[:-4] + "a"].width_m
        pts = scene.centerlines[road.id]
        mid, t = measure.point_and_tangent(pts, measure.arc_length(pts)[-1] / 2.0)
        thick = max((outer - road.width_m) / 2.0 - 0.05, 0.3)
        for side in (1, -1):
            c = mid + side * np.array([-t[1], t[0]]) * (road.width_m / 2.0 + 0.05 + thick / 2.0)
            length = measure.arc_length(pts)[-1]
            out.append(_obstacle(f"gate_wall_{road.id}_{'lr'[side < 0]}", ObstacleKind.WALL,
                                 c[0], c[1], math.atan2(t[1], t[0]), length, thick))
    return out


def _perimeter(extent: tuple[float, float, float, float], pad: float = 0.6) -> list[Obstacle]:
    x0, y0, x1, y1 = extent[0] - pad, extent[1] - pad, extent[2] + pad, extent[3] + pad
    t = 0.3
    k = ObstacleKind.WALL
    return [
        _obstacle("wall_s", k, 0.5 * (x0 + x1), y0 - t / 2, 0.0, x1 - x0 + 2 * t, t),
        _obstacle("wall_n", k, 0.5 * (x0 + x1), y1 + t / 2, 0.0, x1 - x0 + 2 * t, t),
        _obstacle("wall_w", k, x0 - t / 2, 0.5 * (y0 + y1), math.pi / 2, y1 - y0, t),
        _obstacle("wall_e", k, x1 + t / 2, 0.5 * (y0 + y1), math.pi / 2, y1 - y0, t),
    ]


def _bay_lines(bays: list[_Bay], colour) -> tuple[Marking, ...]:
    seen, out = set(), []
    for bay in bays:
        c, nrm = np.asarray(bay.centre), np.asarray(bay.normal)
        lat = np.array([-nrm[1], nrm[0]])
        for s in (-1, 1):
            a = c + s * lat * bay.width_m / 2 + nrm * bay.depth_m / 2
            b = a - nrm * bay.depth_m
            key = tuple(sorted([(round(a[0], 2), round(a[1], 2)),
                                (round(b[0], 2), round(b[1], 2))]))
            if key not in seen:
                seen.add(key)
                out.append(Marking(kind=MarkingKind.BAY_LINE, width_m=0.1, colour=colour,
                                   points=((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))))
    return tuple(out)


def _place_intrusions(layout: LotLayout, scene: Scene, bays: list[_Bay], walls: list[Obstacle],
                      rng: np.random.Generator) -> tuple[list[Obstacle], set[int]]:
    """The intruding obstacles, and the bays they take (no parked car goes there).

    A car intrudes from a bay whose front lies on an aisle edge, 3 m or more from any
    intersection zone, into no wall; edge obstacles keep 4 m from the zones.
    """
    zones = shapely.union_all([z.shape for z in scene.intersections])
    hard = shapely.union_all([w.footprint for w in walls])
    out: list[Obstacle] = []
    taken: set[int] = set()
    for k, spec in enumerate(layout.car_intrusions):
        near = sorted(range(len(bays)), key=lambda b: math.dist(bays[b].centre, (spec.x, spec.y)))
        colour = layout.car_colours[int(rng.integers(len(layout.car_colours)))]
        car = None
        for b in near[:6]:
            front = Point(bays[b].front())
            if b in taken or front.distance(zones) < 3.0 or front.distance(scene.drivable) > 0.05:
                continue
            car = _intruding_car(f"intruding_car{k}", bays[b], spec.depth_m, colour)
            if car.footprint.intersects(hard):
                car = None
                continue
            taken.add(b)
            break
        if car is None:
            if layout.strict:
                raise SceneError(f"no bay for car intrusion {k} near ({spec.x}, {spec.y})",
                                 key=layout.name)
            continue
        out.append(car)
    for k, spec in enumerate(layout.edge_intrusions):
        if spec.road not in scene.road_by_id:
            raise SceneError(f"edge intrusion {k}: no road {spec.road!r}", key=layout.name)
        obs = _edge_obstacles(scene, spec, k)
        if any(o.footprint.distance(zones) < 4.0 or o.footprint.intersects(hard) for o in obs):
            if layout.strict:
                raise SceneError(f"edge intrusion {k} is too near a junction", key=layout.name)
            continue
        out += obs
    return out, taken


def build_lot(layout: LotLayout) -> Scene:
    """A parking-lot scene from its layout, checked with :func:`measure.scene_problems`."""
    rng = np.random.default_rng(layout.seed)
    nodes, roads = ring_grid_roads(layout.grid, layout.road_material)
    scene = Scene(name=layout.name, description=layout.description, nodes=tuple(nodes),
                  roads=tuple(roads), ground=Ground(offroad=layout.offroad),
                  area=AreaEdits(subtract=fill_trims(nodes, roads)))
    scene = replace(scene, intersections=junction_zones(scene))
    bays, pillar_spots = _bays_and_pillars(layout, scene)
    walls = _gate_walls(scene)
    pillars = [_obstacle(f"pillar{k}", ObstacleKind.PILLAR, x, y, 0.0, layout.pillar_size_m,
                         layout.pillar_size_m) for k, (x, y) in enumerate(pillar_spots)]
    intrusions, taken = _place_intrusions(layout, scene, bays, walls, rng)
    cars = [_parked_car(f"car{k}", bay, rng, layout.car_colours)
            for k, bay in enumerate(bays) if rng.random() < layout.occupancy and k not in taken]
    # Whatever an intrusion or a wall stands on is cleared of parked cars and pillars.
    hard = shapely.union_all([o.footprint.buffer(0.2) for o in [*intrusions, *walls]])
    keep = [o for o in [*pillars, *cars] if not o.footprint.intersects(hard)]
    obstacles = [*walls, *keep, *intrusions]
    if layout.perimeter_walls:
        extent = shapely.union_all([scene.drivable, *[b.polygon() for b in bays],
                                    *[o.footprint for o in obstacles]]).bounds
        obstacles += _perimeter(extent)
    markings = (*_bay_lines(bays, layout.bay_line_colour),
                *edge_markings(scene.drivable, 0.15, 0.12, layout.edge_colour))
    scene = replace(scene, obstacles=tuple(obstacles), markings=markings)
    return _checked(replace(scene, starts=pick_starts(scene, layout.n_starts)))


# ====================================================================== random layouts
def _pick(rng: np.random.Generator, options: tuple):
    return options[int(rng.integers(len(options)))]


def _spread(rng: np.random.Generator, lo: float, hi: float, k: int) -> list[float]:
    """``k`` increasing positions in (lo, hi), one in the middle part of each of k bins."""
    if k == 0:
        return []
    size = (hi - lo) / k
    return [float(lo + size * (i + rng.uniform(0.35, 0.65))) for i in range(k)]


def random_track_layout(
    rng: np.random.Generator, seed: int, *, width_m: float | None = None, n_starts: int = 8
) -> TrackLayout:
    """A random narrow track: 6-8 m wide, curvature at most 0.14 1/m, 1-3 cross roads."""
    w = float(width_m) if width_m is not None else round(float(rng.uniform(6.0, 8.0)), 1)
    r_min = 1.0 / TRACK_MAX_CURVATURE_PER_M
    radii = [float(rng.uniform(r_min, 18.0)) for _ in range(4)]
    radii[int(rng.integers(4))] = r_min  # the tightest corner is as tight as the paper's
    n_cols, n_rows = _pick(rng, ((1, 0), (0, 1), (1, 1), (2, 0), (0, 2), (2, 1), (1, 2)))
    block = 2.0 * w + 14.0  # the least distance between parallel roads
    width = max(float(rng.uniform(60.0, 120.0)), (n_cols + 1) * block + 2 * max(radii))
    height = max(float(rng.uniform(45.0, 90.0)), (n_rows + 1) * block + 2 * max(radii))
    margin_x = max(radii) + w / 2.0 + 2.0
    xs = [0.0, *_spread(rng, margin_x, width - margin_x, n_cols), width]
    ys = [0.0, *_spread(rng, margin_x, height - margin_x, n_rows), height]
    bumps = tuple(
        Bump(side=side, radius_m=float(rng.uniform(r_min, 20.0)),
             angle_rad=float(rng.uniform(0.3, 0.8)))
        for side in range(4) if rng.random() < 0.5
    )
    offroad = _pick(rng, (GroundMaterial.GRASS, GroundMaterial.GRAVEL, GroundMaterial.DIRT))
    road = _pick(rng, (GroundMaterial.ASPHALT, GroundMaterial.ASPHALT, GroundMaterial.CONCRETE))
    return TrackLayout(
        name=f"narrow_track_seed{seed}",
        description=f"A generated narrow track (seed {seed}), {w} m wide.",
        grid=RingGrid(xs=tuple(xs), ys=tuple(ys), corner_radii_m=tuple(radii),  # type: ignore[arg-type]
                      ring_widths_m=(w,), col_widths_m=(w,), row_widths_m=(w,), bumps=bumps,
                      drop_unfit_bumps=True),
        road_material=road, offroad=offroad,
        edge_colour=_pick(rng, (WHITE, YELLOW)),
        edge_dash_m=_pick(rng, (None, None, (3.0, 3.0))),
        n_starts=n_starts,
    )


def random_lot_layout(
    rng: np.random.Generator, seed: int, *, n_starts: int = 8, occupancy: float | None = None
) -> LotLayout:
    """A random parking lot: a 3-5 by 3-4 grid of aisles 6-10 m wide, corners of
    curvature at most 0.1 1/m, often a narrow gate (2.7-3.5 m), bays, cars, pillars and
    obstacles that stick into the aisles."""
    n, m = int(rng.integers(3, 6)), int(rng.integers(3, 5))
    radius = float(rng.uniform(1.0 / LOT_MAX_CURVATURE_PER_M, 14.0))
    depth, bay_w = 5.0, round(float(rng.uniform(2.4, 2.7)), 2)
    n_ring = 2 * (n - 2) + 2 * (m - 2)
    ring_w = [round(float(rng.uniform(6.0, 10.0)), 1) for _ in range(n_ring)]
    col_w = [round(float(rng.uniform(6.0, 8.0)), 1) for _ in range(n - 2)]
    row_w = [round(float(rng.uniform(6.0, 10.0)), 1) for _ in range(m - 2)]
    wmax = max(ring_w + col_w + row_w)
    ys = [0.0]
    for j in range(m - 1):
        strip = 2 * depth + float(rng.uniform(0.8, 3.0)) if rng.random() < 0.8 else (
            depth + float(rng.uniform(1.0, 3.0)))
        gap = max(strip + wmax, radius + wmax + 2.0 if j in (0, m - 2) else 0.0)
        ys.append(ys[-1] + gap)
    xs = [0.0]
    for i in range(n - 1):
        gap = float(rng.uniform(24.0, 40.0))
        if i in (0, n - 2):
            gap = max(gap, radius + wmax + 2.0)
        xs.append(xs[-1] + gap)
    gates = []
    if rng.random() < 0.7:
        line = "row" if rng.random() < 0.6 else "col"
        index = int(rng.integers(1, (m if line == "row" else n) - 1))
        segs = (n if line == "row" else m) - 1
        segment = int(rng.integers(segs))
        pos = xs if line == "row" else ys
        length = pos[segment + 1] - pos[segment]
        gate_len = min(float(rng.uniform(6.0, 10.0)), length - 2 * (wmax / 2 + 3.5))
        if gate_len >= 5.0:
            gates.append(Gate(line=line, index=index, segment=segment, length_m=gate_len,
                              width_m=round(float(rng.uniform(2.7, 3.5)), 2)))
    orientation = tuple(((i, j), "y") for i in range(n - 1) for j in range(m - 1)
                        if rng.random() < 0.3)
    extent = (xs[-1], ys[-1])
    cars = tuple(CarIntrusion(x=float(rng.uniform(0, extent[0])),
                              y=float(rng.uniform(0, extent[1])),
                              depth_m=float(rng.uniform(1.0, 1.5)))
                 for _ in range(int(rng.integers(2, 5))))
    ring_ids = [f"ring{k}" for k in range(n_ring)]
    edges = tuple(
        EdgeIntrusion(kind=kind, road=_pick(rng, tuple(ring_ids)), at=float(rng.uniform(0.2, 0.8)),
                      side=int(_pick(rng, (1, -1))), depth_m=float(rng.uniform(0.8, 2.2)),
                      size_m=size, along_m=along, count=count)
        for kind, size, along, count in [
            _pick(rng, ((ObstacleKind.PILLAR, 1.2, 0.9, 1), (ObstacleKind.CONE, 0.45, None, 3),
                        (ObstacleKind.CONE, 0.45, None, 2)))
            for _ in range(int(rng.integers(1, 3)))
        ]
    )
    road, offroad = _pick(rng, (
        (GroundMaterial.ASPHALT, GroundMaterial.CONCRETE),
        (GroundMaterial.CONCRETE, GroundMaterial.ASPHALT),
        (GroundMaterial.ASPHALT, GroundMaterial.GRAVEL),
        (GroundMaterial.CONCRETE, GroundMaterial.GRAVEL),
    ))
    palette = list(CAR_PALETTE)
    order = rng.permutation(len(palette))[: int(rng.integers(3, len(palette) + 1))]
    return LotLayout(
        name=f"parking_lot_seed{seed}",
        description=f"A generated parking lot (seed {seed}): {n} by {m} aisles.",
        grid=RingGrid(xs=tuple(xs), ys=tuple(ys), corner_radii_m=(radius,) * 4,
                      ring_widths_m=tuple(ring_w), col_widths_m=tuple(col_w),
                      row_widths_m=tuple(row_w), gates=tuple(gates)),
        bay_width_m=bay_w, bay_depth_m=depth, block_orientation=orientation,
        outer_rows=tuple(bool(rng.random() < 0.6) for _ in range(4)),  # type: ignore[arg-type]
        occupancy=float(occupancy if occupancy is not None else rng.uniform(0.4, 0.9)),
        pillar_every=int(_pick(rng, (0, 2, 3, 4))),
        car_intrusions=cars, edge_intrusions=edges,
        seed=int(rng.integers(2**31)),
        road_material=road, offroad=offroad,
        bay_line_colour=_pick(rng, (WHITE, YELLOW)),
        edge_colour=_pick(rng, (YELLOW, WHITE, (0.9, 0.3, 0.02))),
        car_colours=tuple(palette[k] for k in order),
        n_starts=n_starts, strict=False,
    )


KINDS: dict[str, tuple[Callable, Callable[..., Scene]]] = {
    "narrow_track": (random_track_layout, build_track),
    "parking_lot": (random_lot_layout, build_lot),
}


def generate_scene(kind: str, seed: int, **options) -> Scene:
    """A random scene of ``kind`` ("narrow_track" or "parking_lot") from ``seed``.

    All randomness comes from ``numpy.random.default_rng(seed)``: the same seed gives an
    identical scene. Options go to the layout function (``random_track_layout`` takes
    ``width_m`` and ``n_starts``; ``random_lot_layout`` takes ``n_starts`` and
    ``occupancy``). A layout that fails the validity checks is drawn again from the same
    generator, so this stays deterministic.
    """
    if kind not in KINDS:
        raise SceneError(f"unknown scene kind {kind!r}; the kinds are: {', '.join(KINDS)}")
    draw, build = KINDS[kind]
    rng = np.random.default_rng(seed)
    problem = None
    for _ in range(20):
        try:
            layout = draw(rng, seed, **options)
        except TypeError as exc:
            raise SceneError(f"bad option for {kind}: {exc}") from None
        try:
            return build(layout)
        except SceneError as exc:
            problem = exc
            log.debug("seed %d: layout rejected: %s", seed, exc)
    raise SceneError(f"no valid {kind} found for seed {seed}: {problem}")
