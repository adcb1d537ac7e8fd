"""The road graph of a scene, and routes through it.

Every road is drivable both ways, so it gives two directed edges. A route starts where a
pose projects onto the road it is aligned with, runs to the road's end node and from
there takes one outgoing edge at each node (never straight back along the road it came
by, unless the node is a dead end, where the route stops) until it is long enough.
Choices at nodes are either given, or drawn from a seeded generator.

The route is the reference path that the environment measures progress and lateral
error against. The expert's planner builds on it: it adds the driving commands at the
intersection zones the route passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely

from cildrive.sim.scene import Intersection, Scene, atan2

ROUTE_PAST_ZONE_M = 10.0  # with min_intersections: how far the route runs past the last zone


@dataclass(frozen=True)
class Edge:
    """A road driven in one direction."""

    road: str
    forward: bool  # True: from road.start to road.end

    def reversed(self) -> Edge:
        return Edge(self.road, not self.forward)


@dataclass(frozen=True)
class NodeVisit:
    """A node the route passes, with the edges it arrives and leaves by."""

    node: str
    arc_m: float  # arc length along the route where the node is passed [m]
    incoming: Edge
    outgoing: Edge


@dataclass(frozen=True)
class Route:
    """A reference path: points at most 0.25 m apart, with the edges and nodes it follows."""

    points: np.ndarray  # (K, 2) [m]
    edges: tuple[Edge, ...]
    visits: tuple[NodeVisit, ...]

    @cached_property
    def arc_m(self) -> np.ndarray:
        """Arc length (K,) at each point [m]."""
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length_m(self) -> float:
        return float(self.arc_m[-1])

    @cached_property
    def headings_rad(self) -> np.ndarray:
        """Tangent heading (K,) at each point [rad]."""
        d = np.diff(self.points, axis=0)
        h = atan2(d[:, 1], d[:, 0])  # libm's: the same bits on every CPU
        return np.concatenate([h, h[-1:]])

    def project(self, xy: np.ndarray, lo_m: float = 0.0, hi_m: float = math.inf
                ) -> tuple[float, float]:
        """(arc length [m], signed lateral offset [m], left positive) of the nearest point.

        Only the part of the route between ``lo_m`` and ``hi_m`` is searched, so that a
        route that crosses itself is tracked along the right branch.
        """
        arc = self.arc_m
        i0 = max(int(np.searchsorted(arc, lo_m)) - 1, 0)
        i1 = min(int(np.searchsorted(arc, hi_m)) + 1, len(arc) - 1)
        j, t, d2, ab2 = nearest_segment(self.points[i0 : i1 + 1], xy)
        a, b = self.points[i0 + j], self.points[i0 + j + 1]
        cross = (b[0] - a[0]) * (xy[1] - a[1]) - (b[1] - a[1]) * (xy[0] - a[0])
        lateral = math.copysign(math.sqrt(d2), cross)
        return float(arc[i0 + j] + t * math.sqrt(ab2)), lateral


def nearest_segment(points: np.ndarray, xy: np.ndarray) -> tuple[int, float, float, float]:
    """The segment of the polyline ``points`` (K, 2) nearest to ``xy``: (its index j, from
    ``points[j]`` to ``points[j + 1]``; the foot's parameter t in [0, 1] along it; the
    squared distance [m^2]; the segment's squared length [m^2], at least 1e-12)."""
    a, b = points[:-1], points[1:]
    ab = b - a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / ab2, 0.0, 1.0)
    foot = a + t[:, None] * ab
    d2 = np.einsum("ij,ij->i", xy - foot, xy - foot)
    j = int(np.argmin(d2))
    return j, float(t[j]), float(d2[j]), float(ab2[j])


class RoadGraph:
    """Directed edges of a scene's roads, and route building over them."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.out_edges: dict[str, list[Edge]] = {n.id: [] for n in scene.nodes}
        for road in scene.roads:
            self.out_edges[road.start].append(Edge(road.id, True))
            self.out_edges[road.end].append(Edge(road.id, False))

    def points(self, edge: Edge) -> np.ndarray:
        pts = self.scene.centerlines[edge.road]
        return pts if edge.forward else pts[::-1]

    def head(self, edge: Edge) -> str:
        """The node an edge arrives at."""
        road = self.scene.road_by_id[edge.road]
        return road.end if edge.forward else road.start

    def successors(self, edge: Edge) -> list[Edge]:
        """Edges leaving the node ``edge`` arrives at, without turning back along it."""
        node = self.head(edge)
        return [e for e in self.out_edges[node] if e != edge.reversed()]

    def locate(self, x: float, y: float, yaw: float) -> tuple[Edge, int]:
        """The edge a pose is on and aligned with, and the index of its nearest point."""
        best: tuple[float, Edge, int] | None = None
        for road in self.scene.roads:
            pts = self.scene.centerlines[road.id]
            d2 = (pts[:, 0] - x) ** 2 + (pts[:, 1] - y) ** 2
            i = int(np.argmin(d2))
            j = min(i + 1, len(pts) - 1)
            i0 = j - 1
            tangent = math.atan2(pts[j, 1] - pts[i0, 1], pts[j, 0] - pts[i0, 0])
            forward = math.cos(yaw - tangent) >= 0.0
            score = float(d2[i])
            if best is None or score < best[0] - 1e-9:
                edge = Edge(road.id, forward)
                best = (score, edge, i if forward else len(pts) - 1 - i)
        assert best is not None
        return best[1], best[2]

    def route(
        self,
        x: float,
        y: float,
        yaw: float,
        *,
        length_m: float,
        rng: np.random.Generator | None = None,
        choices: list[int] | None = None,
        min_intersections: int = 0,
    ) -> Route:
        """A route of at least ``length_m`` from a pose (shorter only at a dead end).

        At each node with several ways on, ``choices`` (consumed in order) picks the index
        among :meth:`successors`; when it runs out, ``rng`` draws one (the first when no
        generator is given).

        With ``min_intersections`` N > 0 the route goes on past ``length_m`` until it has
        passed N nodes that have an intersection zone, and then until it is
        :data:`ROUTE_PAST_ZONE_M` beyond where it leaves the N-th zone (or meets a dead
        end; and it stops extending after as many metres again as all roads both ways, for
        a scene where no zone can be reached). The choices and draws are the same as for a
        route of that length.
        """
        edge, i = self.locate(x, y, yaw)
        pieces = [self.points(edge)[i:]]
        edges, visits = [edge], []
        arc = float(np.sum(np.linalg.norm(np.diff(pieces[0], axis=0), axis=1)))
        pending = list(choices or [])
        target_m = length_m if min_intersections <= 0 else math.inf
        give_up_m = length_m + 2.0 * self.total_length_m
        zones_passed = 0
        while arc < target_m:
            nxt = self.successors(edge)
            if not nxt or arc >= give_up_m:
                break
            if len(nxt) == 1:
                k = 0
            elif pending:
                k = pending.pop(0) % len(nxt)
            else:
                k = int(rng.integers(len(nxt))) if rng is not None else 0
            node = self.head(edge)
            visits.append(NodeVisit(node, arc, edge, nxt[k]))
            edge = nxt[k]
            pts = self.points(edge)
            if node in self.zone_by_node and zones_passed < min_intersections:
                zones_passed += 1
                if zones_passed == min_intersections:
                    exit_m = arc + self._inside_m(self.zone_by_node[node], pts)
                    target_m = max(length_m, exit_m + ROUTE_PAST_ZONE_M)
            pieces.append(pts[1:])
            edges.append(edge)
            arc += float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        points = np.concatenate(pieces, axis=0)
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        if cum[-1] > target_m:  # trim the overshoot of the last edge
            keep = int(np.searchsorted(cum, target_m)) + 1
            points = points[:keep]
            visits = [v for v in visits if v.arc_m < target_m]
        if len(points) < 2:
            points = np.concatenate([points, points + 1e-3], axis=0)
        return Route(points=points, edges=tuple(edges), visits=tuple(visits))

    @cached_property
    def zone_by_node(self) -> dict[str, Intersection]:
        """The intersection zone of each node that has one."""
        return {z.node: z for z in self.scene.intersections}

    @cached_property
    def total_length_m(self) -> float:
        """The length of all roads [m], each counted once."""
        return float(sum(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))
                         for p in self.scene.centerlines.values()))

    @staticmethod
    def _inside_m(zone: Intersection, pts: np.ndarray) -> float:
        """How far along ``pts`` (leaving the zone's node) the path is still in the zone [m]."""
        inside = shapely.contains_xy(zone.shape, pts[:, 0], pts[:, 1])
        out = int(np.argmin(inside)) if not inside.all() else len(pts) - 1
        return float(np.sum(np.linalg.norm(np.diff(pts[: out + 1], axis=0), axis=1)))
