"""The global planner: a route through the scene, and a command at each intersection.

The route itself comes from the scene's road graph (:class:`cildrive.sim.roadgraph.
RoadGraph`): from a start pose, along the road the pose is aligned with, then through
each node by a given or seeded choice. The planner adds what the paper's driving purpose
needs: for every stretch of the route inside an intersection zone, the command
(straight, left or right) from the route's heading change between entering and leaving
the zone, and the exit direction (the route's heading where it leaves the zone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from cildrive.core.purposes import DrivingPurpose
from cildrive.sim.roadgraph import RoadGraph, Route
from cildrive.sim.scene import Intersection, Scene

STRAIGHT_LIMIT_RAD = math.radians(45.0)  # a heading change below this is "straight"


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """An angle (or array of angles) folded into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def command_for(heading_change_rad: float) -> DrivingPurpose:
    """Straight, left or right for a heading change through a zone (left positive)."""
    if abs(heading_change_rad) < STRAIGHT_LIMIT_RAD:
        return DrivingPurpose.STRAIGHT
    return DrivingPurpose.LEFT if heading_change_rad > 0 else DrivingPurpose.RIGHT


@dataclass(frozen=True)
class Crossing:
    """One pass of the route through an intersection zone."""

    intersection: Intersection
    command: DrivingPurpose
    entry_arc_m: float  # where the route enters the zone [m along the route]
    exit_arc_m: float  # where it leaves [m]
    entry_heading_rad: float
    exit_heading_rad: float  # the exit direction that ends the command

    @property
    def heading_change_rad(self) -> float:
        return float(wrap_angle(self.exit_heading_rad - self.entry_heading_rad))


@dataclass(frozen=True)
class Plan:
    """A route and the crossings along it, in route order."""

    route: Route
    crossings: tuple[Crossing, ...]


def crossings_on(route: Route, intersections: tuple[Intersection, ...]) -> tuple[Crossing, ...]:
    """Every pass of ``route`` through each zone, sorted by where it enters."""
    pts = route.points
    arc, heading = route.arc_m, route.headings_rad
    out = []
    for zone in intersections:
        inside = shapely.contains_xy(zone.shape, pts[:, 0], pts[:, 1])
        if not inside.any():
            continue
        edges = np.diff(np.concatenate([[False], inside, [False]]).astype(np.int8))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
        for i0, i1 in zip(starts.tolist(), ends.tolist(), strict=True):  # as ints
            if i1 >= len(pts) - 1 and i0 == i1:
                continue  # the route ends as it touches the zone
            h_in = float(heading[max(i0 - 1, 0)])
            h_out = float(heading[min(i1, len(pts) - 1)])
            dh = float(wrap_angle(h_out - h_in))
            out.append(Crossing(zone, command_for(dh), float(arc[i0]), float(arc[i1]), h_in, h_out))
    return tuple(sorted(out, key=lambda c: c.entry_arc_m))


class GlobalPlanner:
    """Plans routes with intersection commands over one scene."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.graph = RoadGraph(scene)

    def plan(self, route: Route) -> Plan:
        """The crossings of an existing route (for example the one an env reset drew)."""
        return Plan(route, crossings_on(route, self.scene.intersections))

    def plan_from(
        self, x: float, y: float, yaw: float, *, length_m: float,
        rng: np.random.Generator | None = None, choices: list[int] | None = None,
    ) -> Plan:
        """A new route from a pose (see :meth:`RoadGraph.route`) and its crossings."""
        route = self.graph.route(x, y, yaw, length_m=length_m, rng=rng, choices=choices)
        return self.plan(route)
