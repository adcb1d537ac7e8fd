"""The scene: a road graph, the drivable area, intersections, obstacles, moving agents,
starts, materials.

A :class:`Scene` is an immutable description of one driving environment. It is made
from a YAML scene file by :mod:`cildrive.sim.scene_io` (which validates it), by the
built-in scene builders in :mod:`cildrive.sim.builtin`, or by the procedural generator in
:mod:`cildrive.sim.generator`. Everything derived from it (the drivable polygon, sampled
centerlines, obstacle footprints) is computed here, once, and cached.

Units: metres and radians; right-handed world frame, x east, y north, z up. A yaw of 0
points along +x, and positive yaw turns counter-clockwise (to the left).
"""

from __future__ import annotations

import enum
import itertools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from cildrive.core.errors import SceneError

SCENE_FORMAT_VERSION = 1


class ObstacleKind(enum.StrEnum):
    """What a static obstacle is; decides its default shape and look."""

    PARKED_CAR = "parked_car"
    PILLAR = "pillar"
    WALL = "wall"
    CONE = "cone"
    CURB = "curb"


class ObstacleShape(enum.StrEnum):
    """The solid an obstacle is rendered and collided as."""

    BOX = "box"  # a rectangle of size (length, width) extruded to its height
    CYLINDER = "cylinder"  # an ellipse of diameters (length, width), extruded
    CONE = "cone"  # like a cylinder, narrowing to a point at its height


DEFAULT_SHAPE: dict[ObstacleKind, ObstacleShape] = {
    ObstacleKind.PARKED_CAR: ObstacleShape.BOX,
    ObstacleKind.PILLAR: ObstacleShape.BOX,
    ObstacleKind.WALL: ObstacleShape.BOX,
    ObstacleKind.CONE: ObstacleShape.CONE,
    ObstacleKind.CURB: ObstacleShape.BOX,
}

DEFAULT_HEIGHT_M: dict[ObstacleKind, float] = {
    ObstacleKind.PARKED_CAR: 1.5,
    ObstacleKind.PILLAR: 3.0,
    ObstacleKind.WALL: 2.5,
    ObstacleKind.CONE: 0.7,
    ObstacleKind.CURB: 0.15,
}

DEFAULT_COLOUR: dict[ObstacleKind, tuple[float, float, float]] = {
    ObstacleKind.PARKED_CAR: (0.55, 0.1, 0.1),
    ObstacleKind.PILLAR: (0.75, 0.75, 0.72),
    ObstacleKind.WALL: (0.6, 0.58, 0.55),
    ObstacleKind.CONE: (0.95, 0.4, 0.05),
    ObstacleKind.CURB: (0.7, 0.7, 0.68),
}


class GroundMaterial(enum.StrEnum):
    """Ground surfaces. The renderer gives each a base colour and a noise texture."""

    ASPHALT = "asphalt"
    CONCRETE = "concrete"
    GRASS = "grass"
    GRAVEL = "gravel"
    DIRT = "dirt"


class MarkingKind(enum.StrEnum):
    """Paint on the ground, drawn as polylines of a given width."""

    LANE_LINE = "lane_line"  # a line along a road (edge or centre)
    BAY_LINE = "bay_line"  # the lines between parking bays
    STOP_LINE = "stop_line"


@dataclass(frozen=True, kw_only=True)
class Pose2D:
    """A planar pose: position [m] and heading [rad]."""

    x: float
    y: float
    yaw: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw], dtype=np.float64)


@dataclass(frozen=True, kw_only=True)
class Node:
    """A point where roads start, end or meet."""

    id: str
    x: float  # [m]
    y: float  # [m]


@dataclass(frozen=True, kw_only=True)
class LineSegment:
    """A straight piece of a road, along the current heading."""

    length_m: float


@dataclass(frozen=True, kw_only=True)
class ArcSegment:
    """A circular piece of a road: turns the heading by ``angle_rad`` (positive = left)."""

    radius_m: float
    angle_rad: float

    @property
    def length_m(self) -> float:
        return abs(self.angle_rad) * self.radius_m

    @property
    def curvature_per_m(self) -> float:
        return math.copysign(1.0 / self.radius_m, self.angle_rad)


Segment = LineSegment | ArcSegment


@dataclass(frozen=True, kw_only=True)
class Road:
    """A road between two nodes: a centerline and a width; drivable both ways.

    The centerline is either an explicit polyline (``points``, which start at the
    ``start`` node and end at the ``end`` node) or a chain of line and arc segments
    (``segments``) that starts at the ``start`` node with heading ``heading_rad``.
    """

    id: str
    start: str  # node id
    end: str  # node id
    width_m: float
    points: tuple[tuple[float, float], ...] = ()
    segments: tuple[Segment, ...] = ()
    heading_rad: float | None = None
    material: GroundMaterial = GroundMaterial.ASPHALT

    def sample(self, start_xy: tuple[float, float], step_m: float = 0.25) -> np.ndarray:
        """Centerline points (K, 2), at most ``step_m`` apart, from the start node."""
        if self.points:
            return densify(np.asarray(self.points, dtype=np.float64), step_m)
        return sample_segments(start_xy, self.heading_rad or 0.0, self.segments, step_m)


@dataclass(frozen=True, kw_only=True)
class Intersection:
    """A zone where routes branch (the paper's blue dashed box), around a node."""

    id: str
    node: str
    polygon: tuple[tuple[float, float], ...]

    @cached_property
    def shape(self) -> Polygon:
        return Polygon(self.polygon)


@dataclass(frozen=True, kw_only=True)
class Obstacle:
    """A static obstacle: pose of its centre, footprint size, height and colour."""

    id: str
    kind: ObstacleKind
    pose: Pose2D
    length_m: float  # along its yaw
    width_m: float
    height_m: float
    colour: tuple[float, float, float]  # linear RGB in [0, 1]
    shape: ObstacleShape

    @cached_property
    def footprint(self) -> Polygon:
        """The obstacle's footprint on the ground, as a polygon."""
        if self.shape is ObstacleShape.BOX:
            local = rectangle(self.length_m, self.width_m)
        else:
            t = np.linspace(0.0, 2.0 * math.pi, 24, endpoint=False)
            cos, sin = cos_sin(t)
            local = np.stack([0.5 * self.length_m * cos, 0.5 * self.width_m * sin], axis=1)
        return Polygon(transform_points(local, self.pose.x, self.pose.y, self.pose.yaw))


class AgentKind(enum.StrEnum):
    """What a moving agent is; decides its default size, height, colour, speed and look."""

    PEDESTRIAN = "pedestrian"
    CAR = "car"


class AgentRepeat(enum.StrEnum):
    """What an agent does at the end of its path."""

    ONCE = "once"  # stops there, and stays
    LOOP = "loop"  # goes on from the last point straight back to the first, and round again
    BACK_AND_FORTH = "back_and_forth"  # walks the path back, then forth again, and so on


DEFAULT_AGENT_SIZE_M: dict[AgentKind, tuple[float, float]] = {  # (length, width)
    AgentKind.PEDESTRIAN: (0.45, 0.6),
    AgentKind.CAR: (4.4, 1.8),
}
DEFAULT_AGENT_HEIGHT_M: dict[AgentKind, float] = {AgentKind.PEDESTRIAN: 1.75, AgentKind.CAR: 1.5}
DEFAULT_AGENT_COLOUR: dict[AgentKind, tuple[float, float, float]] = {
    AgentKind.PEDESTRIAN: (0.12, 0.25, 0.6),  # the jacket
    AgentKind.CAR: (0.1, 0.3, 0.55),
}
DEFAULT_AGENT_SPEED_MPS: dict[AgentKind, float] = {AgentKind.PEDESTRIAN: 1.3,
                                                   AgentKind.CAR: 2.0}


@dataclass(frozen=True, kw_only=True)
class Agent:
    """A moving obstacle: it follows ``path`` at the speeds given, from its start trigger.

    Until the trigger it stands at the first point, facing along the path. It starts once
    the episode has run ``start_after_s`` seconds and, if ``start_within_m`` is set, the
    ego car's rear axle is that close to it (both must hold). ``speeds_mps`` has one speed
    per path point (linear in distance along the path between them) or a single speed.
    ``reverse`` turns the agent to face against its travel (a car backing out of a bay).
    Motion is a function of the time since the trigger only: deterministic.
    """

    id: str
    kind: AgentKind
    path: tuple[tuple[float, float], ...]
    speeds_mps: tuple[float, ...]
    start_after_s: float = 0.0
    start_within_m: float | None = None
    repeat: AgentRepeat = AgentRepeat.ONCE
    reverse: bool = False
    length_m: float  # along its facing
    width_m: float
    height_m: float
    colour: tuple[float, float, float]  # linear RGB in [0, 1]


@dataclass(frozen=True, kw_only=True)
class StartPose:
    """A named place a vehicle can start from."""

    id: str
    pose: Pose2D


@dataclass(frozen=True, kw_only=True)
class Marking:
    """Paint on the ground along a polyline."""

    kind: MarkingKind
    points: tuple[tuple[float, float], ...]
    width_m: float = 0.12
    colour: tuple[float, float, float] = (0.92, 0.92, 0.88)
    dash_m: tuple[float, float] | None = None  # (on, off) lengths, or solid


@dataclass(frozen=True, kw_only=True)
class Ground:
    """Ground materials: the off-road surface and optional patches."""

    offroad: GroundMaterial = GroundMaterial.GRASS
    patches: tuple[tuple[GroundMaterial, tuple[tuple[float, float], ...]], ...] = ()


@dataclass(frozen=True, kw_only=True)
class AreaEdits:
    """Explicit polygons added to or cut from the union of the roads."""

    add: tuple[tuple[tuple[float, float], ...], ...] = ()
    subtract: tuple[tuple[tuple[float, float], ...], ...] = ()


@dataclass(frozen=True, kw_only=True)
class Scene:
    """One driving environment. Build through the loader, the builders or the generator."""

    name: str
    description: str = ""
    nodes: tuple[Node, ...]
    roads: tuple[Road, ...]
    intersections: tuple[Intersection, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    starts: tuple[StartPose, ...] = ()
    markings: tuple[Marking, ...] = ()
    ground: Ground = field(default_factory=Ground)
    area: AreaEdits = field(default_factory=AreaEdits)
    agents: tuple[Agent, ...] = ()  # moving obstacles (:mod:`cildrive.sim.agents`)

    # ------------------------------------------------------------------ derived geometry
    @cached_property
    def node_by_id(self) -> dict[str, Node]:
        return {n.id: n for n in self.nodes}

    @cached_property
    def road_by_id(self) -> dict[str, Road]:
        return {r.id: r for r in self.roads}

    @cached_property
    def centerlines(self) -> dict[str, np.ndarray]:
        """Each road's centerline (K, 2), sampled at most 0.25 m apart, start to end."""
        out = {}
        for road in self.roads:
            n = self.node_by_id[road.start]
            out[road.id] = road.sample((n.x, n.y))
        return out

    @cached_property
    def node_degree(self) -> dict[str, int]:
        deg = {n.id: 0 for n in self.nodes}
        for r in self.roads:
            deg[r.start] += 1
            deg[r.end] += 1
        return deg

    @cached_property
    def drivable(self) -> BaseGeometry:
        """The drivable area: the union of the roads, then the explicit edits."""
        pieces: list[BaseGeometry] = []
        for road in self.roads:
            line = LineString(self.centerlines[road.id])
            pieces.append(line.buffer(road.width_m / 2.0, cap_style="flat", join_style="round"))
        # Fill junctions: a disc at every node where two or more roads meet.
        for node in self.nodes:
            if self.node_degree[node.id] >= 2:
                w = max(r.width_m for r in self.roads if node.id in (r.start, r.end))
                pieces.append(Point(node.x, node.y).buffer(w / 2.0, quad_segs=16))
        area = shapely.union_all(pieces)
        if self.area.add:
            area = shapely.union_all([area, *[Polygon(p) for p in self.area.add]])
        if self.area.subtract:
            area = area.difference(shapely.union_all([Polygon(p) for p in self.area.subtract]))
        return shapely.make_valid(area.buffer(0))

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) [m] of the drivable area, all obstacles and the agents'
        paths."""
        geoms = [self.drivable, *[o.footprint for o in self.obstacles],
                 *[shapely.MultiPoint(a.path) for a in self.agents]]
        return tuple(float(v) for v in shapely.union_all(geoms).bounds)  # type: ignore[return-value]

    def start(self, start_id: str | None = None) -> StartPose:
        """A start pose by id (the first when ``None``); SceneError if there is none."""
        if not self.starts:
            raise SceneError(f"scene {self.name!r} has no start poses; driving in it needs at "
                             "least one (see 'starts' in docs/scenes.md)", key="starts")
        if start_id is None:
            return self.starts[0]
        for s in self.starts:
            if s.id == start_id:
                return s
        ids = ", ".join(s.id for s in self.starts[:10]) + (", ..." if len(self.starts) > 10
                                                            else "")
        raise SceneError(f"scene {self.name!r} has no start pose {start_id!r} (it has {ids})")


# ---------------------------------------------------------------------- geometry helpers
def rectangle(length_m: float, width_m: float) -> np.ndarray:
    """Corners (4, 2) of a rectangle centred at the origin, long side along x, CCW."""
    hl, hw = 0.5 * length_m, 0.5 * width_m
    return np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]], dtype=np.float64)[::-1]


# Scene geometry is built the same to the last bit on every CPU, so that a scene's digest
# (and a frozen benchmark suite's) does not depend on the machine: numpy's sin, cos and
# arctan2 take SIMD paths (SVML on AVX-512) that differ from libm in the last bit, and a
# BLAS product's kernel (and its fused multiply-adds) depends on the CPU. Scene building
# therefore uses libm's scalar functions and plain element-wise products.
def cos_sin(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cos t, sin t) from libm, element by element: the same bits on every CPU."""
    flat = np.asarray(t, dtype=np.float64).ravel().tolist()
    shape = np.shape(t)
    return (np.array([math.cos(v) for v in flat]).reshape(shape),
            np.array([math.sin(v) for v in flat]).reshape(shape))


def atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """arctan2 from libm, element by element: the same bits on every CPU."""
    ys, xs = np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64)
    return np.array([math.atan2(a, b) for a, b in zip(ys.ravel().tolist(),
                                                     xs.ravel().tolist(), strict=True)]
                    ).reshape(ys.shape)


def transform_points(local: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """Rotate points (K, 2) by ``yaw`` and translate them by (x, y) (element-wise
    products, no BLAS: the same bits on every CPU)."""
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.asarray(local, dtype=np.float64)
    return np.stack([p[:, 0] * c - p[:, 1] * s + x, p[:, 0] * s + p[:, 1] * c + y], axis=1)


def densify(points: np.ndarray, step_m: float) -> np.ndarray:
    """Insert points so that consecutive points are at most ``step_m`` apart."""
    out = [points[:1]]
    for a, b in itertools.pairwise(points):
        n = max(1, math.ceil(math.hypot(*(float(v) for v in b - a)) / step_m))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.concatenate(out, axis=0)


def sample_segments(
    start_xy: tuple[float, float], heading_rad: float, segments: tuple[Segment, ...], step_m: float
) -> np.ndarray:
    """Points (K, 2) along a chain of line and arc segments, at most ``step_m`` apart."""
    x, y = float(start_xy[0]), float(start_xy[1])
    h = float(heading_rad)
    pts = [(x, y)]
    for seg in segments:
        n = max(1, math.ceil(seg.length_m / step_m))
        if isinstance(seg, LineSegment):
            for i in range(1, n + 1):
                d = seg.length_m * i / n
                pts.append((x + d * math.cos(h), y + d * math.sin(h)))
            x, y = pts[-1]
        else:
            k = seg.curvature_per_m
            for i in range(1, n + 1):
                dh = seg.angle_rad * i / n
                pts.append((x + (math.sin(h + dh) - math.sin(h)) / k,
                            y - (math.cos(h + dh) - math.cos(h)) / k))
            x, y = pts[-1]
            h += seg.angle_rad
    return np.asarray(pts, dtype=np.float64)


def segments_end(
    start_xy: tuple[float, float], heading_rad: float, segments: tuple[Segment, ...]
) -> tuple[float, float, float]:
    """The (x, y, heading) reached at the end of a chain of segments."""
    pts = sample_segments(start_xy, heading_rad, segments, step_m=1e9)
    h = heading_rad + sum(s.angle_rad for s in segments if isinstance(s, ArcSegment))
    return float(pts[-1, 0]), float(pts[-1, 1]), h
