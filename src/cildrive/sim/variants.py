"""Scene variants: an existing layout re-dressed in other materials, or with more obstacles.

The benchmark suite (:mod:`cildrive.rollout.suite`) builds its ``unseen-appearance`` and
``dense`` scenes from the built-in ones with these two functions; both are pure and
deterministic (the same scene and seed give the same scene, byte for byte as YAML).

* :func:`redress` changes the road and off-road materials (and the name);
* :func:`remix_materials` redresses a scene in a seeded random pair of distinct materials
  (any of the five on any other), the training side of ``unseen-appearance``;
* :func:`add_obstacles` adds cones, parked cars and pillars standing partly into the roads
  from their edges, placed by a seeded generator so that every one leaves a gap of at least
  ``min_gap_m`` [m] beside it, none stands in or near an intersection zone nor near a
  start pose, and none comes near another obstacle (so no two narrow the same stretch);
* :func:`add_agents` adds pedestrians and cars that cross roads at seeded places as the
  ego car comes near (``generated:KIND:SEED:agents``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import shapely
from shapely.geometry import Point

from cildrive.sim import measure
from cildrive.sim.scene import (
    DEFAULT_AGENT_COLOUR,
    DEFAULT_AGENT_HEIGHT_M,
    DEFAULT_AGENT_SIZE_M,
    DEFAULT_COLOUR,
    DEFAULT_HEIGHT_M,
    DEFAULT_SHAPE,
    Agent,
    AgentKind,
    GroundMaterial,
    Obstacle,
    ObstacleKind,
    Pose2D,
    Scene,
)

DENSE_KINDS = (ObstacleKind.CONE, ObstacleKind.PARKED_CAR, ObstacleKind.PILLAR)
MIN_GAP_M = 4.4  # [m] free road width left beside an added obstacle (a car is 1.9 m wide)
ZONE_MARGIN_M = 1.0  # [m] added obstacles stay this far from intersection zones
START_MARGIN_M = 8.0  # [m] ... from start poses
OBSTACLE_MARGIN_M = 6.0  # [m] ... from other obstacles standing in the road
MIN_ROAD_WIDTH_M = 5.5  # [m] narrower roads (the lot's gate) get none
SPACING_M = 22.0  # [m] mean distance between candidate places along a road
# (along the road, across it) [m] of one obstacle of each kind; cones come in a row of 3
_SIZE_M = {ObstacleKind.CONE: (0.45, 0.45), ObstacleKind.PARKED_CAR: (4.5, 1.8),
           ObstacleKind.PILLAR: (0.8, 0.8)}
_CAR_COLOURS = ((0.15, 0.25, 0.55), (0.8, 0.8, 0.78), (0.1, 0.1, 0.1), (0.6, 0.55, 0.2))


def redress(scene: Scene, *, road: GroundMaterial, offroad: GroundMaterial,
            name: str) -> Scene:
    """``scene`` with every road of material ``road``, the ground ``offroad``, named
    ``name``; geometry, obstacles and starts unchanged."""
    roads = tuple(dataclasses.replace(r, material=GroundMaterial(road)) for r in scene.roads)
    ground = dataclasses.replace(scene.ground, offroad=GroundMaterial(offroad))
    return dataclasses.replace(
        scene, name=name, roads=roads, ground=ground,
        description=f"{scene.name} re-dressed: {road} roads on {offroad}.")


MATERIAL_PAIRS = tuple((road, off) for road in GroundMaterial for off in GroundMaterial
                       if road is not off)  # (road, offroad): all 20 ordered pairs


def remix_materials(scene: Scene, seed: int, *, name: str | None = None) -> Scene:
    """``scene`` redressed in a pair of distinct materials drawn from ``seed`` (the same
    seed gives the same pair, one of :data:`MATERIAL_PAIRS`); ground patches keep theirs."""
    rng = np.random.default_rng([int(seed), 0x4D41])  # its own stream, apart from layouts
    road, off = MATERIAL_PAIRS[int(rng.integers(len(MATERIAL_PAIRS)))]
    return redress(scene, road=road, offroad=off,
                   name=name if name is not None else f"{scene.name}_{road}_on_{off}")


def _forbidden(scene: Scene) -> shapely.Geometry:
    """Where no obstacle may be added: near zones, starts and the road's obstacles."""
    pieces = [z.shape.buffer(ZONE_MARGIN_M) for z in scene.intersections]
    pieces += [Point(s.pose.x, s.pose.y).buffer(START_MARGIN_M) for s in scene.starts]
    inner = scene.drivable.buffer(-0.3)  # bay cars and walls touch the edge: not "in" it
    pieces += [o.footprint.buffer(OBSTACLE_MARGIN_M if o.footprint.intersects(inner) else 0.5)
               for o in scene.obstacles]
    return shapely.union_all(pieces)


def _place(scene: Scene, rng: np.random.Generator, road_id: str, s_m: float, k: int,
           min_gap_m: float) -> list[Obstacle]:
    """The obstacles of one draw at ``s_m`` along ``road_id`` (not yet checked)."""
    road = scene.road_by_id[road_id]
    pts = scene.centerlines[road_id]
    kind = DENSE_KINDS[int(rng.integers(len(DENSE_KINDS)))]
    side = 1 if rng.random() < 0.5 else -1
    along, across = _SIZE_M[kind]
    depth = float(rng.uniform(1.0, max(1.0, min(2.4, road.width_m - min_gap_m))))
    colour = (_CAR_COLOURS[int(rng.integers(len(_CAR_COLOURS)))]
              if kind is ObstacleKind.PARKED_CAR else DEFAULT_COLOUR[kind])
    count = 3 if kind is ObstacleKind.CONE else 1
    out = []
    for c in range(count):
        at, t = measure.point_and_tangent(pts, s_m + (c - (count - 1) / 2.0) * 1.2)
        normal = side * np.array([-t[1], t[0]])
        centre = at + normal * (road.width_m / 2.0 - depth + across / 2.0)
        out.append(Obstacle(
            id=f"dense_{kind.value}{k}_{c}", kind=kind,
            pose=Pose2D(x=round(float(centre[0]), 3), y=round(float(centre[1]), 3),
                        yaw=round(math.atan2(t[1], t[0]), 4)),
            length_m=along, width_m=across, height_m=DEFAULT_HEIGHT_M[kind],
            colour=colour, shape=DEFAULT_SHAPE[kind]))
    return out


def add_obstacles(scene: Scene, seed: int, *, name: str, per_100m: float = 2.0,
                  min_gap_m: float = MIN_GAP_M) -> Scene:
    """``scene`` with about ``per_100m`` more obstacles per 100 m of road, named ``name``.

    Each stands 1 to 2.4 m into its road from one edge, leaving at least ``min_gap_m``
    [m] of the road's width free; candidates in or within ``ZONE_MARGIN_M`` of an
    intersection zone, within ``START_MARGIN_M`` of a start pose, within
    ``OBSTACLE_MARGIN_M`` of another obstacle reaching into the road (0.5 m of any
    other), or that leave less than ``min_gap_m`` of drivable width past them (measured),
    are dropped. All randomness
    from ``numpy.random.default_rng(seed)``.
    """
    rng = np.random.default_rng(seed)
    forbidden = _forbidden(scene)
    placed: list[Obstacle] = []
    k = 0
    for road in sorted(scene.roads, key=lambda r: r.id):
        if road.width_m < MIN_ROAD_WIDTH_M:
            continue
        length = float(measure.arc_length(scene.centerlines[road.id])[-1])
        n = int(rng.poisson(length * per_100m / 100.0))
        for s_m in sorted(float(v) for v in rng.uniform(3.0, max(3.0, length - 3.0), n)):
            group = _place(scene, rng, road.id, s_m, k, min_gap_m)
            foot = shapely.union_all([o.footprint for o in group])
            if foot.intersects(forbidden):
                continue
            trial = dataclasses.replace(scene, obstacles=(*scene.obstacles, *placed, *group))
            if measure.free_width_past(trial, group[len(group) // 2].id) < min_gap_m - 0.05:
                continue
            placed += group
            forbidden = shapely.union_all([forbidden, foot.buffer(OBSTACLE_MARGIN_M)])
            k += 1
    return dataclasses.replace(
        scene, name=name, obstacles=(*scene.obstacles, *placed),
        description=f"{scene.name} with {k} more obstacles standing into the roads "
                    f"(seed {seed}).")


AGENT_SPACING_M = 30.0  # [m] at least between two added agents' crossings
AGENT_KINDS = (AgentKind.PEDESTRIAN, AgentKind.CAR)


def add_agents(scene: Scene, seed: int, *, pedestrians: int = 2, cars: int = 1,
               name: str | None = None) -> Scene:
    """``scene`` with up to ``pedestrians`` people and ``cars`` cars crossing its roads.

    Each crosses one road at right angles, from beside it to beyond its other side (its
    body clear of the road by 1.2 m for pedestrians, 0.5 m for cars, at both ends), once,
    starting as the ego car comes within 12 to 18 m; pedestrians walk 1.0 to 1.5 m/s, cars
    drive 1.5 to 2.5 m/s. Places
    are drawn along roads at least 5.5 m wide, and dropped where the crossing's sweep
    would meet an obstacle, come within ``ZONE_MARGIN_M`` of an intersection zone or
    ``START_MARGIN_M`` of a start, or within ``AGENT_SPACING_M`` of another added agent
    (so fewer may be placed in a small scene). All randomness from
    ``numpy.random.default_rng(seed)``.
    """
    rng = np.random.default_rng(seed)
    pieces = [z.shape.buffer(ZONE_MARGIN_M) for z in scene.intersections]
    pieces += [Point(s.pose.x, s.pose.y).buffer(START_MARGIN_M) for s in scene.starts]
    pieces += [o.footprint.buffer(0.3) for o in scene.obstacles]
    forbidden = shapely.union_all(pieces) if pieces else shapely.Polygon()
    places = []
    for road in sorted(scene.roads, key=lambda r: r.id):
        if road.width_m < MIN_ROAD_WIDTH_M:
            continue
        length = float(measure.arc_length(scene.centerlines[road.id])[-1])
        places += [(road.id, s) for s in np.arange(6.0, length - 6.0, 3.0)]
    order = rng.permutation(len(places)) if places else np.zeros(0, np.int64)
    wanted = [AgentKind.PEDESTRIAN] * pedestrians + [AgentKind.CAR] * cars
    added: list[Agent] = []
    taken: list[Point] = []
    for k in order.tolist():
        if len(added) == len(wanted):
            break
        kind = wanted[len(added)]
        road_id, s_m = places[k]
        road = scene.road_by_id[road_id]
        at, t = measure.point_and_tangent(scene.centerlines[road_id], float(s_m))
        normal = np.array([-t[1], t[0]]) * (1.0 if rng.random() < 0.5 else -1.0)
        length_m, width_m = DEFAULT_AGENT_SIZE_M[kind]
        half = road.width_m / 2.0 + 0.5 * length_m + (1.2 if kind is AgentKind.PEDESTRIAN
                                                      else 0.5)
        a, b = at - half * normal, at + half * normal
        # what its body covers on the way: the path, lengthened by half the body each end
        reach = half + 0.5 * length_m + 0.3
        sweep = shapely.LineString([at - reach * normal, at + reach * normal]).buffer(
            0.5 * width_m + 0.3, cap_style="flat")
        centre = Point(*at)
        if sweep.intersects(forbidden) or any(centre.distance(p) < AGENT_SPACING_M
                                              for p in taken):
            continue
        low, high = (1.0, 1.5) if kind is AgentKind.PEDESTRIAN else (1.5, 2.5)
        added.append(Agent(
            id=f"{kind.value}_{len(added)}", kind=kind,
            path=((round(float(a[0]), 3), round(float(a[1]), 3)),
                  (round(float(b[0]), 3), round(float(b[1]), 3))),
            speeds_mps=(round(float(rng.uniform(low, high)), 2),),
            start_within_m=round(float(rng.uniform(12.0, 18.0)), 1),
            length_m=length_m, width_m=width_m, height_m=DEFAULT_AGENT_HEIGHT_M[kind],
            colour=DEFAULT_AGENT_COLOUR[kind]))
        taken.append(centre)
    return dataclasses.replace(
        scene, name=name or f"{scene.name}_agents", agents=(*scene.agents, *added),
        description=f"{scene.description} With {len(added)} agents crossing its roads "
                    f"(seed {seed}).".strip())
