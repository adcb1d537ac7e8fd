"""Parking lots on a ring grid: bays, parked cars, pillars, gate walls and intrusions.

:func:`build_lot` turns a :class:`LotLayout` (aisles on a
:class:`~cildrive.sim.layout.RingGrid`) into a parking-lot scene with bays beside the
aisles, parked cars, pillars, walls beside narrow gates, perimeter walls and obstacles
that stick into the aisles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from cildrive.core.errors import SceneError
from cildrive.sim import measure
from cildrive.sim.layout import (
    PLACEMENT_ZONE_MARGIN_M,
    WHITE,
    YELLOW,
    RingGrid,
    _checked,
    _wrap,
    edge_markings,
    fill_trims,
    junction_zones,
    pick_starts,
    ring_grid_roads,
)
from cildrive.sim.scene import (
    DEFAULT_COLOUR,
    DEFAULT_HEIGHT_M,
    DEFAULT_SHAPE,
    AreaEdits,
    Ground,
    GroundMaterial,
    Marking,
    MarkingKind,
    Obstacle,
    ObstacleKind,
    Pose2D,
    Scene,
    rectangle,
    transform_points,
)

RGB = tuple[float, float, float]  # linear RGB
CAR_PALETTE = (
    (0.55, 0.1, 0.1), (0.05, 0.12, 0.4), (0.7, 0.7, 0.7), (0.04, 0.04, 0.05),
    (0.85, 0.85, 0.82), (0.1, 0.3, 0.12), (0.6, 0.45, 0.05), (0.3, 0.32, 0.35),
)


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
              width: float, height: float | None = None, colour: RGB | None = None) -> Obstacle:
    r, g, b = colour or DEFAULT_COLOUR[kind]
    return Obstacle(id=oid, kind=kind, pose=Pose2D(x=float(x), y=float(y), yaw=_wrap(yaw)),
                    length_m=float(length), width_m=float(width),
                    height_m=float(height if height is not None else DEFAULT_HEIGHT_M[kind]),
                    colour=(float(r), float(g), float(b)),
                    shape=DEFAULT_SHAPE[kind])


def _parked_car(oid: str, bay: _Bay, rng: np.random.Generator,
                colours: Sequence[RGB]) -> Obstacle:
    nx, ny = bay.normal
    yaw = math.atan2(ny, nx) + (math.pi if rng.random() < 0.5 else 0.0)
    yaw += float(rng.uniform(-0.02, 0.02))
    side, along = float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.08, 0.08))
    x = bay.centre[0] + along * nx - side * ny
    y = bay.centre[1] + along * ny + side * nx
    colour = colours[int(rng.integers(len(colours)))]
    return _obstacle(oid, ObstacleKind.PARKED_CAR, x, y, yaw, rng.uniform(4.2, 4.6),
                     rng.uniform(1.74, 1.84), rng.uniform(1.4, 1.65), colour)


def _intruding_car(oid: str, bay: _Bay, depth_m: float, colour: RGB) -> Obstacle:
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


def _bay_lines(bays: list[_Bay], colour: RGB) -> tuple[Marking, ...]:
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
    for k, edge in enumerate(layout.edge_intrusions):
        if edge.road not in scene.road_by_id:
            raise SceneError(f"edge intrusion {k}: no road {edge.road!r}", key=layout.name)
        obs = _edge_obstacles(scene, edge, k)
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
    # Obstacles keep their gaps from the roads' own crossing (the narrow zones); the
    # scene's zones get their full margin before the starts are picked.
    scene = replace(scene, intersections=junction_zones(scene, PLACEMENT_ZONE_MARGIN_M))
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
    scene = replace(scene, intersections=junction_zones(scene))
    return _checked(replace(scene, starts=pick_starts(scene, layout.n_starts)))

