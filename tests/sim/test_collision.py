"""Tests of footprint collisions against obstacles and the drivable edge."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from cildrive.sim.collision import CollisionWorld, CrashKind
from cildrive.sim.scene import (
    Node,
    Obstacle,
    ObstacleKind,
    ObstacleShape,
    Pose2D,
    Road,
    Scene,
)
from cildrive.sim.vehicle import VehicleBatch


def obstacle(
    oid: str,
    x: float,
    y: float,
    length: float,
    width: float,
    yaw: float = 0.0,
    kind: ObstacleKind = ObstacleKind.PILLAR,
    shape: ObstacleShape = ObstacleShape.BOX,
) -> Obstacle:
    return Obstacle(
        id=oid,
        kind=kind,
        pose=Pose2D(x=x, y=y, yaw=yaw),
        length_m=length,
        width_m=width,
        height_m=1.0,
        colour=(0.5, 0.5, 0.5),
        shape=shape,
    )


def make_scene(obstacles: tuple[Obstacle, ...] = ()) -> Scene:
    """A straight road: the drivable area is exactly [0, 40] x [-5, 5]."""
    return Scene(
        name="strip",
        nodes=(Node(id="a", x=0.0, y=0.0), Node(id="b", x=40.0, y=0.0)),
        roads=(Road(id="r", start="a", end="b", width_m=10.0, points=((0.0, 0.0), (40.0, 0.0))),),
        obstacles=obstacles,
    )


OBSTACLES = (
    obstacle("pillar", 10.0, 2.0, 2.0, 2.0),  # [9, 11] x [1, 3]
    obstacle("car", 30.0, -3.0, 4.0, 2.0, kind=ObstacleKind.PARKED_CAR),  # [28, 32] x [-4, -2]
    obstacle(
        "cone", 20.0, 4.5, 2.0, 2.0, kind=ObstacleKind.CONE, shape=ObstacleShape.CONE
    ),  # a 24-gon, pokes out of the road
)


@pytest.fixture(scope="module")
def world() -> CollisionWorld:
    return CollisionWorld(make_scene(OBSTACLES))


def box(xmin: float, xmax: float, ymin: float, ymax: float) -> np.ndarray:
    """A footprint (4, 2), CCW, like VehicleBatch.footprints gives."""
    return np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], dtype=np.float64)


def check_one(world: CollisionWorld, fp: np.ndarray):
    res = world.check(fp[None])
    return res, res.describe(0)


def test_drivable_area_is_what_the_tests_assume() -> None:
    assert make_scene().drivable.equals(shapely.box(0.0, -5.0, 40.0, 5.0))


def test_clear_road_is_no_crash(world: CollisionWorld) -> None:
    res, d = check_one(world, box(1.0, 5.0, -1.0, 1.0))
    assert not res.crashed[0] and res.kind[0] == CrashKind.NONE and res.obstacle_index[0] == -1
    assert np.all(np.isnan(res.point[0]))
    assert d == {"kind": "none", "obstacle_id": None, "obstacle_kind": None, "x": None, "y": None}


def test_touching_an_obstacle_along_an_edge_is_a_crash(world: CollisionWorld) -> None:
    res, d = check_one(world, box(5.0, 9.0, 1.0, 3.0))  # shares x = 9 with the pillar
    assert res.crashed[0] and res.kind[0] == CrashKind.OBSTACLE and res.obstacle_index[0] == 0
    np.testing.assert_allclose(res.point[0], [9.0, 2.0], atol=1e-9)
    assert d["kind"] == "obstacle" and d["obstacle_id"] == "pillar"
    assert d["obstacle_kind"] == "pillar"
    assert d["x"] == pytest.approx(9.0) and d["y"] == pytest.approx(2.0)


def test_touching_an_obstacle_in_one_corner_is_a_crash(world: CollisionWorld) -> None:
    res, _ = check_one(world, box(5.0, 9.0, 3.0, 4.0))  # shares only the point (9, 3)
    assert res.kind[0] == CrashKind.OBSTACLE and res.obstacle_index[0] == 0
    np.testing.assert_allclose(res.point[0], [9.0, 3.0], atol=1e-9)


@pytest.mark.parametrize("fp", [box(5.0, 8.99, 1.0, 3.0), box(9.0, 11.0, 3.01, 4.5)])
def test_near_miss_by_one_centimetre_is_no_crash(world: CollisionWorld, fp: np.ndarray) -> None:
    res, _ = check_one(world, fp)
    assert not res.crashed[0]


def test_overlapping_an_obstacle_reports_it_and_the_overlap(world: CollisionWorld) -> None:
    res, d = check_one(world, box(29.0, 33.0, -3.0, -1.0))  # overlap [29, 32] x [-3, -2]
    assert res.kind[0] == CrashKind.OBSTACLE and res.obstacle_index[0] == 1
    np.testing.assert_allclose(res.point[0], [30.5, -2.5], atol=1e-9)
    assert d["obstacle_id"] == "car" and d["obstacle_kind"] == "parked_car"


def test_leaving_the_drivable_edge_is_an_edge_crash(world: CollisionWorld) -> None:
    res, d = check_one(world, box(1.0, 5.0, 4.0, 6.0))  # outside part [1, 5] x [5, 6]
    assert res.kind[0] == CrashKind.EDGE and res.obstacle_index[0] == -1
    np.testing.assert_allclose(res.point[0], [3.0, 5.5], atol=1e-9)
    assert d["kind"] == "edge" and d["obstacle_id"] is None and d["x"] == pytest.approx(3.0)
    res, _ = check_one(world, box(-0.01, 4.0, -1.0, 1.0))  # 1 cm past the end of the road
    assert res.kind[0] == CrashKind.EDGE
    np.testing.assert_allclose(res.point[0], [-0.005, 0.0], atol=1e-9)


@pytest.mark.parametrize(
    "fp",
    [box(1.0, 5.0, 3.0, 5.0), box(0.0, 4.0, -5.0, -3.0), box(12.0, 16.0, -5.0, 5.0)],
    ids=["side", "corner", "full-width"],
)
def test_touching_the_edge_from_inside_is_no_crash(world: CollisionWorld, fp: np.ndarray) -> None:
    res, _ = check_one(world, fp)
    assert not res.crashed[0]


def test_obstacle_wins_over_edge(world: CollisionWorld) -> None:
    res, d = check_one(world, box(18.0, 22.0, 4.0, 6.0))  # off the road and into the cone
    assert res.kind[0] == CrashKind.OBSTACLE and res.obstacle_index[0] == 2
    assert d["obstacle_kind"] == "cone"
    assert abs(res.point[0, 0] - 20.0) < 1e-6 and 4.0 < res.point[0, 1] < 5.5


def test_largest_overlap_is_reported() -> None:
    world = CollisionWorld(
        make_scene((obstacle("a", 10.0, 0.0, 2.0, 2.0), obstacle("b", 14.0, 0.0, 2.0, 2.0)))
    )
    res = world.check(np.stack([box(10.5, 14.5, -1.0, 1.0), box(10.0, 13.0, -1.0, 1.0)]))
    np.testing.assert_array_equal(
        res.obstacle_index, [1, 0]
    )  # 3 m^2 of b beats 1 of a; 2 of a beats b's touch
    np.testing.assert_allclose(res.point, [[13.75, 0.0], [10.5, 0.0]], atol=1e-9)


def test_rotated_vehicle_footprint_against_obstacle(world: CollisionWorld) -> None:
    vb = VehicleBatch(2)
    # Nose (3.8 m ahead of the rear axle) 1 cm short of the pillar's face at x = 9, then 1 cm in.
    vb.reset(slice(None), np.array([[9.0 - 3.8 - 0.01, 2.0, 0.0], [9.0 - 3.8 + 0.01, 2.0, 0.0]]))
    res = world.check(vb.footprints())
    np.testing.assert_array_equal(res.kind, [CrashKind.NONE, CrashKind.OBSTACLE])
    vb.reset(0, np.array([8.0, -1.0, math.radians(60.0)]))  # diagonal, nose into the pillar
    res = world.check(vb.footprints())
    assert res.kind[0] == CrashKind.OBSTACLE
    assert shapely.intersects(shapely.Point(res.point[0]).buffer(1e-6), OBSTACLES[0].footprint)


def reference(world: CollisionWorld, fp: np.ndarray) -> tuple[int, int]:
    """Per-vehicle check, the obvious way: (kind, obstacle index or -1)."""
    poly = shapely.Polygon(fp)
    hits = [j for j, o in enumerate(world.obstacles) if poly.intersects(o.footprint)]
    if hits:
        areas = [poly.intersection(world.obstacles[j].footprint).area for j in hits]
        return CrashKind.OBSTACLE, hits[int(np.argmax(areas))]
    if not world.scene.drivable.covers(poly):
        return CrashKind.EDGE, -1
    return CrashKind.NONE, -1


def test_vectorised_result_equals_per_vehicle_checks(world: CollisionWorld) -> None:
    rng = np.random.default_rng(5)
    n = 64
    vb = VehicleBatch(n)
    poses = np.stack([rng.uniform(-2, 42, n), rng.uniform(-6, 6, n), rng.uniform(-4, 4, n)], 1)
    vb.reset(slice(None), poses)
    fps = vb.footprints()
    res = world.check(fps)
    kinds = set()
    for i in range(n):
        single = world.check(fps[i : i + 1])
        assert single.kind[0] == res.kind[i] and single.obstacle_index[0] == res.obstacle_index[i]
        np.testing.assert_array_equal(single.point[0], res.point[i])
        assert (res.kind[i], res.obstacle_index[i]) == reference(world, fps[i])
        kinds.add(int(res.kind[i]))
    assert kinds == {0, 1, 2}  # the sample exercises every outcome
    assert np.array_equal(res.crashed, res.kind != 0)


def test_inactive_vehicles_never_crash(world: CollisionWorld) -> None:
    fps = np.stack([box(1.0, 5.0, 4.0, 6.0), box(5.0, 9.0, 1.0, 3.0), box(1.0, 5.0, 4.0, 6.0)])
    res = world.check(fps, active=np.array([False, True, True]))
    np.testing.assert_array_equal(res.kind, [CrashKind.NONE, CrashKind.OBSTACLE, CrashKind.EDGE])
    assert np.isnan(res.point[0]).all() and res.obstacle_index[0] == -1


def test_scene_without_obstacles_and_bad_shapes() -> None:
    world = CollisionWorld(make_scene())
    res = world.check(np.stack([box(1.0, 5.0, -1.0, 1.0), box(1.0, 5.0, 4.0, 6.0)]))
    np.testing.assert_array_equal(res.kind, [CrashKind.NONE, CrashKind.EDGE])
    assert world.check(np.zeros((0, 4, 2))).crashed.shape == (0,)
    with pytest.raises(ValueError, match=r"\(N, 4, 2\)"):
        world.check(np.zeros((3, 5, 2)))
