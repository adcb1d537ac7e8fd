"""Collisions: vehicle footprints against the scene's obstacles and the drivable edge.

:class:`CollisionWorld` is built once per scene and checks the footprints of N vehicles at
once (the (N, 4, 2) corners from :meth:`cildrive.sim.vehicle.VehicleBatch.footprints`). The
common case, nobody hits anything, costs a few vectorised shapely calls on prepared
geometry; details (what was hit and where) are computed only for vehicles that crashed.

Semantics, per vehicle:

- **Obstacle.** The footprint *intersects* an obstacle's footprint: overlapping it, or
  touching it, even in a single shared boundary point, is a crash. A gap of any positive
  width is not.
- **Edge.** The footprint is not *covered* by the drivable area: any part of it outside the
  area (by any positive amount) is a crash. Lying exactly on the edge from inside is not.
- **Agent.** The footprint *intersects* a moving agent's footprint where that agent is now
  (the agents' corners are passed to :meth:`CollisionWorld.check`, see
  :mod:`cildrive.sim.agents`).
- An obstacle wins over an agent, and both over the edge. If several obstacles (or agents)
  are hit, the one with the largest overlap area is reported (the lowest index among
  equals, e.g. when only touching).
- ``point`` is where: the centroid of the overlap with the reported obstacle (for a touch,
  the centroid of the shared points or segment), or the centroid of the part of the
  footprint outside the drivable area.

Vehicles do not collide with each other here: the vehicles of a batched env drive in
separate copies of the scene.

All coordinates are in metres, in the world frame.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely

from cildrive.sim.scene import Agent, Obstacle, Scene


class CrashKind(enum.IntEnum):
    """What a vehicle hit."""

    NONE = 0
    OBSTACLE = 1
    EDGE = 2  # left the drivable area
    AGENT = 3  # a moving agent (pedestrian, car)

    @property
    def label(self) -> str:
        return self.name.lower()


@dataclass
class CollisionResult:
    """The outcome of one :meth:`CollisionWorld.check`, as arrays over the N vehicles."""

    crashed: np.ndarray  # (N,) bool
    kind: np.ndarray  # (N,) int8, values of CrashKind
    obstacle_index: np.ndarray  # (N,) int64, index into scene.obstacles (or agents), -1
    point: np.ndarray  # (N, 2) float64 [m], NaN where nothing was hit
    obstacles: tuple[Obstacle, ...] = field(default=(), repr=False)
    agents: tuple[Agent, ...] = field(default=(), repr=False)

    def describe(self, i: int) -> dict[str, Any]:
        """Vehicle ``i``'s crash as plain Python values, for an env's ``info`` dict.

        Keys: ``kind`` ("none", "obstacle", "edge" or "agent"), ``obstacle_id`` and
        ``obstacle_kind`` (``None`` unless an obstacle was hit), ``x`` and ``y`` [m]
        (``None`` if no crash); for an agent also ``agent_id`` and ``agent_kind``.
        """
        kind = CrashKind(int(self.kind[i]))
        out: dict[str, Any] = {"kind": kind.label, "obstacle_id": None, "obstacle_kind": None}
        if kind is CrashKind.OBSTACLE:
            obstacle = self.obstacles[int(self.obstacle_index[i])]
            out["obstacle_id"] = obstacle.id
            out["obstacle_kind"] = str(obstacle.kind)
        elif kind is CrashKind.AGENT:
            agent = self.agents[int(self.obstacle_index[i])]
            out["agent_id"], out["agent_kind"] = agent.id, str(agent.kind)
        crashed = kind is not CrashKind.NONE
        out["x"] = float(self.point[i, 0]) if crashed else None
        out["y"] = float(self.point[i, 1]) if crashed else None
        return out


class CollisionWorld:
    """A scene's collision geometry, prepared for fast repeated queries."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.obstacles = tuple(scene.obstacles)
        # Copies, so that preparing them leaves the scene's own geometry as it was.
        self.drivable = shapely.from_wkb(shapely.to_wkb(scene.drivable))
        shapely.prepare(self.drivable)
        self.obstacle_geoms = np.array(
            [shapely.from_wkb(shapely.to_wkb(o.footprint)) for o in self.obstacles], dtype=object
        )
        shapely.prepare(self.obstacle_geoms)
        self.tree = shapely.STRtree(self.obstacle_geoms)
        self.agents = tuple(scene.agents)

    def check(self, footprints: np.ndarray, active: np.ndarray | None = None,
              agents: np.ndarray | None = None) -> CollisionResult:
        """Check footprints (N, 4, 2) [m]; vehicles outside ``active`` (N,) never crash.
        ``agents`` (N, A, 4, 2): where the scene's agents are for each vehicle."""
        corners = np.asarray(footprints, dtype=np.float64)
        if corners.ndim != 3 or corners.shape[1:] != (4, 2):
            raise ValueError(
                f"CollisionWorld.check: footprints must be (N, 4, 2), got {corners.shape}"
            )
        n = corners.shape[0]
        kind = np.zeros(n, dtype=np.int8)
        obstacle_index = np.full(n, -1, dtype=np.int64)
        point = np.full((n, 2), np.nan, dtype=np.float64)
        idx = np.arange(n) if active is None else np.flatnonzero(np.asarray(active, dtype=bool))
        if idx.size:
            polys = _polygons(corners[idx])
            # Obstacles first: they win, and an edge crash needs no details then.
            self._obstacles(polys, idx, kind, obstacle_index, point)
            if agents is not None and self.agents:
                self._agents(polys, corners[idx], np.asarray(agents, np.float64)[idx], idx,
                             kind, obstacle_index, point)
            self._edges(polys, idx, kind, point)
        return CollisionResult(
            crashed=kind != CrashKind.NONE,
            kind=kind,
            obstacle_index=obstacle_index,
            point=point,
            obstacles=self.obstacles,
            agents=self.agents,
        )

    def _agents(self, polys: np.ndarray, vehicles: np.ndarray, corners: np.ndarray,
                idx: np.ndarray, kind: np.ndarray, index: np.ndarray, point: np.ndarray
                ) -> None:
        if corners.ndim != 4 or corners.shape[2:] != (4, 2):
            raise ValueError(f"CollisionWorld.check: agents must be (N, A, 4, 2), got "
                             f"{corners.shape}")
        # cheap first: bounding circles, then exact polygons for the pairs that may touch
        centre_v, centre_a = vehicles.mean(axis=1), corners.mean(axis=2)
        reach_v = np.linalg.norm(vehicles - centre_v[:, None], axis=-1).max(axis=1)
        reach_a = np.linalg.norm(corners - centre_a[:, :, None], axis=-1).max(axis=2)
        gap = np.linalg.norm(centre_a - centre_v[:, None], axis=-1)
        near = gap <= reach_a + reach_v[:, None] + 1e-6
        free = kind[idx] == CrashKind.NONE
        veh, ag = np.nonzero(near & free[:, None])
        if veh.size == 0:
            return
        agent_polys = _polygons(corners[veh, ag])
        hit = shapely.intersects(polys[veh], agent_polys)
        if not hit.any():
            return
        _record(polys, idx, veh[hit], ag[hit], agent_polys[hit], CrashKind.AGENT, kind, index,
                point)

    def _edges(
        self, polys: np.ndarray, idx: np.ndarray, kind: np.ndarray, point: np.ndarray
    ) -> None:
        # covers(prepared, many): the prepared geometry must be the first argument.
        out = ~shapely.covers(self.drivable, polys) & (kind[idx] == CrashKind.NONE)
        if not out.any():
            return
        hit = polys[out]
        outside = shapely.difference(hit, self.drivable)
        where = shapely.centroid(outside)
        # Rounding can make the outside part empty for a footprint that barely pokes out.
        empty = shapely.is_empty(where)
        where[empty] = shapely.centroid(hit[empty])
        kind[idx[out]] = CrashKind.EDGE
        point[idx[out]] = shapely.get_coordinates(where)

    def _obstacles(
        self,
        polys: np.ndarray,
        idx: np.ndarray,
        kind: np.ndarray,
        obstacle_index: np.ndarray,
        point: np.ndarray,
    ) -> None:
        if not self.obstacles:
            return
        veh, obs = self.tree.query(polys, predicate="intersects")
        if veh.size == 0:
            return
        _record(polys, idx, veh, obs, self.obstacle_geoms[obs], CrashKind.OBSTACLE, kind,
                obstacle_index, point)


def _record(polys: np.ndarray, idx: np.ndarray, veh: np.ndarray, which: np.ndarray,
            others: np.ndarray, crash: CrashKind, kind: np.ndarray, index: np.ndarray,
            point: np.ndarray) -> None:
    """Record the hits of pairs (vehicle ``veh[k]``, obstacle or agent ``which[k]``, whose
    geometry is ``others[k]``): per vehicle the largest overlap, then the lowest index; the
    point is that overlap's centroid (the footprint's for a mere touch)."""
    overlap = shapely.intersection(polys[veh], others)
    order = np.lexsort((which, -shapely.area(overlap), veh))
    veh, which, overlap = veh[order], which[order], overlap[order]
    first = np.ones(veh.size, dtype=bool)
    first[1:] = veh[1:] != veh[:-1]
    veh, which, overlap = veh[first], which[first], overlap[first]
    where = shapely.centroid(overlap)
    empty = shapely.is_empty(where)
    where[empty] = shapely.centroid(polys[veh[empty]])
    rows = idx[veh]
    kind[rows] = crash
    index[rows] = which
    point[rows] = shapely.get_coordinates(where)


def _polygons(corners: np.ndarray) -> np.ndarray:
    """Quadrilaterals from corners (K, 4, 2); about twice as fast as ``shapely.polygons``."""
    k = corners.shape[0]
    closed = np.concatenate([corners, corners[:, :1]], axis=1).reshape(-1, 2)
    offsets = (np.arange(0, 5 * k + 1, 5), np.arange(k + 1))
    return shapely.from_ragged_array(shapely.GeometryType.POLYGON, closed, offsets)
