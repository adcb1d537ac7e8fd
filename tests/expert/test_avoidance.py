"""Obstacle passing: the expert swerves around an obstacle that intrudes into its lane
(and a blind expert hits it), picks the side with room, drives a narrow gate straight,
and holds the shift until its rear has passed."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from cildrive.core.outcomes import Outcome
from cildrive.expert.avoidance import AvoidanceConfig, ObstacleMap
from cildrive.expert.driver import ExpertConfig, ExpertDriver
from cildrive.navigation.planner import GlobalPlanner
from cildrive.sim.batch import DriveBatch
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import (
    AreaEdits,
    Node,
    Obstacle,
    ObstacleKind,
    ObstacleShape,
    Pose2D,
    Road,
    Scene,
    StartPose,
)
from cildrive.sim.vehicle import VehicleParams

ROAD_HALF_M = 4.0  # an 8 m road along +x from x = 0 to 80
OBSTACLE_X_M = 40.0
START_X_M = 3.0


def box(oid: str, x: float, y_lo: float, y_hi: float, length: float = 1.0) -> Obstacle:
    """A box obstacle over x +- length / 2 and y_lo .. y_hi."""
    return Obstacle(id=oid, kind=ObstacleKind.PILLAR, pose=Pose2D(x=x, y=0.5 * (y_lo + y_hi),
                    yaw=0.0), length_m=length, width_m=y_hi - y_lo, height_m=2.0,
                    colour=(0.5, 0.5, 0.5), shape=ObstacleShape.BOX)


def road(*obstacles: Obstacle, subtract: tuple = ()) -> Scene:
    return Scene(
        name="lane",
        nodes=(Node(id="a", x=0.0, y=0.0), Node(id="b", x=80.0, y=0.0)),
        roads=(Road(id="ab", start="a", end="b", width_m=2 * ROAD_HALF_M,
                    points=((0.0, 0.0), (80.0, 0.0))),),
        obstacles=obstacles,
        starts=(StartPose(id="s", pose=Pose2D(x=START_X_M, y=0.0, yaw=0.0)),),
        area=AreaEdits(subtract=subtract),
    )


# From the right edge to 1 m past the centre line: 3 m stay free on the left.
INTRUDER = box("block", OBSTACLE_X_M, -ROAD_HALF_M - 1.0, 1.0)


def drive(scene: Scene, config: ExpertConfig | None = None) -> tuple[DriveBatch, np.ndarray]:
    """One episode of the expert along the road; the batch and the poses (T, 3)."""
    batch = DriveBatch(scene, 1, SimConfig(render=False, route_length_m=70.0))
    batch.reset([0], [np.random.default_rng(0)])
    expert = ExpertDriver(scene, batch.config.vehicle, config)
    expert.reset(0, GlobalPlanner(scene).plan(batch.routes[0]))
    poses = []
    while batch.outcome[0] == Outcome.RUNNING:
        poses.append(batch.vehicles.poses()[0].copy())
        batch.step(expert.act(None, batch))
    poses.append(batch.vehicles.poses()[0].copy())
    return batch, np.array(poses)


def clearance(scene: Scene, poses: np.ndarray) -> float:
    """Least distance of the car's footprint to any obstacle along ``poses``."""
    loc = VehicleParams().local_corners()
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    corners = np.stack([poses[:, :1] + c * loc[:, 0] - s * loc[:, 1],
                        poses[:, 1:2] + s * loc[:, 0] + c * loc[:, 1]], axis=2)
    obstacles = shapely.union_all([o.footprint for o in scene.obstacles])
    return float(shapely.distance(shapely.polygons(corners), obstacles).min())


def zones_of(scene: Scene, config: AvoidanceConfig | None = None):  # type: ignore[no-untyped-def]
    batch = DriveBatch(scene, 1, SimConfig(render=False, route_length_m=70.0))
    batch.reset([0], [np.random.default_rng(0)])
    return ObstacleMap(scene).profile(batch.routes[0], VehicleParams(),
                                      config or AvoidanceConfig()).zones


# --------------------------------------------------------------------------- tests
def test_expert_passes_an_intruding_obstacle_and_returns_to_the_path() -> None:
    scene = road(INTRUDER)
    batch, poses = drive(scene)
    assert batch.outcome[0] == Outcome.SUCCESS, batch.crash[0]
    assert clearance(scene, poses) >= 0.3  # the margin is 0.5 m; tracking eats a little
    beside = np.abs(poses[:, 0] - OBSTACLE_X_M) < 1.0
    assert poses[beside, 1].min() > 1.0 + 0.95  # it went round on the left, with room
    assert abs(poses[-1, 1]) < 0.15  # and came back to the path


def test_expert_without_avoidance_hits_the_obstacle() -> None:
    batch, _ = drive(road(INTRUDER), ExpertConfig(avoidance=None))
    assert batch.outcome[0] == Outcome.CRASH
    assert batch.crash[0]["obstacle_id"] == "block"
    assert batch.crash[0]["x"] == pytest.approx(OBSTACLE_X_M - 0.5, abs=0.5)


def test_the_shift_is_held_until_the_rear_has_passed() -> None:
    scene = road(INTRUDER)
    (zone,) = zones_of(scene)
    p, cfg = VehicleParams(), AvoidanceConfig()
    near_s = OBSTACLE_X_M - 0.5 - START_X_M  # obstacle faces, in route arc length
    far_s = OBSTACLE_X_M + 0.5 - START_X_M
    front = p.length_m - p.rear_overhang_m
    assert zone.start_m <= near_s - front - cfg.clear_ahead_m + cfg.station_step_m
    assert zone.end_m >= far_s + p.rear_overhang_m + cfg.clear_behind_m - cfg.station_step_m
    assert zone.obstacles == ("block",)
    assert zone.offset_m == pytest.approx(1.0 + 0.95 + cfg.margin_m, abs=1e-6)
    from cildrive.expert.avoidance import AvoidanceProfile

    prof = AvoidanceProfile((zone,), lead_m=cfg.lead_m, ramp_per_m=cfg.ramp_per_m,
                            min_ramp_m=cfg.min_ramp_m)
    ramp, lead, c = prof.ramp_m(zone), cfg.lead_m, zone.offset_m
    assert ramp == pytest.approx(cfg.ramp_per_m * c)
    assert prof.shift(zone.start_m - lead - ramp - 6.0, zone.start_m - lead - ramp - 1.0) == 0
    assert prof.shift(zone.start_m - 9.0, zone.start_m - lead - 0.5 * ramp) == (
        pytest.approx(0.5 * c))  # ramping in
    assert prof.shift(zone.start_m - 6.0, zone.start_m - lead) == pytest.approx(c)
    assert prof.shift(zone.end_m - 0.1, zone.end_m + 4.0) == pytest.approx(c)  # beside it
    assert prof.shift(zone.end_m + 0.5 * ramp, zone.end_m + 9.0) == pytest.approx(0.5 * c)
    assert prof.shift(zone.end_m + ramp + 0.1, zone.end_m + ramp + 4.0) == 0.0
    # Closed loop: when the rear bumper passes the obstacle the car is still shifted.
    _, poses = drive(scene)
    rear_x = poses[:, 0] - p.rear_overhang_m * np.cos(poses[:, 2])
    k = int(np.argmax(rear_x > OBSTACLE_X_M + 0.5))
    assert poses[k, 1] > 1.0 + 0.95 + 0.3


def test_the_mirror_obstacle_is_passed_on_the_right() -> None:
    scene = road(box("block", OBSTACLE_X_M, -1.0, ROAD_HALF_M + 1.0))
    (zone,) = zones_of(scene)
    assert zone.offset_m < -1.9
    batch, poses = drive(scene)
    assert batch.outcome[0] == Outcome.SUCCESS
    assert poses[np.abs(poses[:, 0] - OBSTACLE_X_M) < 1.0, 1].max() < -1.9


def test_the_side_with_room_is_chosen() -> None:
    # Just left of centre: passing right needs the smaller shift...
    middle = box("middle", OBSTACLE_X_M, -0.5, 1.0)
    (zone,) = zones_of(road(middle))
    assert zone.offset_m < 0.0
    # ... unless a second obstacle fills the right side,
    right = box("right", OBSTACLE_X_M, -ROAD_HALF_M - 1.0, -2.5)
    (zone,) = zones_of(road(middle, right))
    assert zone.offset_m > 0.0
    # ... or the drivable area ends there (no shift into the edge).
    cut = ((30.0, -5.0), (50.0, -5.0), (50.0, -1.2), (30.0, -1.2))
    scene = road(middle, subtract=(cut,))
    (zone,) = zones_of(scene)
    assert zone.offset_m > 0.0
    batch, _ = drive(scene)
    assert batch.outcome[0] == Outcome.SUCCESS, batch.crash[0]


def test_a_narrow_gate_is_driven_straight_on_the_centre_line() -> None:
    gap = 2.7  # the built-in parking lot's gate; the car is 1.9 m wide
    walls = (box("wall_l", OBSTACLE_X_M, 0.5 * gap, ROAD_HALF_M + 1.0, length=10.0),
             box("wall_r", OBSTACLE_X_M, -ROAD_HALF_M - 1.0, -0.5 * gap, length=10.0))
    scene = road(*walls)
    (zone,) = zones_of(scene)
    assert zone.offset_m == 0.0 and zone.margin_scale < 1.0  # tight: margins scaled down
    batch, poses = drive(scene)
    assert batch.outcome[0] == Outcome.SUCCESS, batch.crash[0]
    inside = np.abs(poses[:, 0] - OBSTACLE_X_M) < 5.0
    assert np.abs(poses[inside, 1]).max() < 0.1
    assert np.abs(poses[inside, 2]).max() < 0.03


def test_an_obstacle_beside_the_lane_needs_no_zone() -> None:
    # 2 m from the centre line: the car (0.95 m) plus the margin (0.5 m) pass untouched.
    assert zones_of(road(box("aside", OBSTACLE_X_M, 2.0, ROAD_HALF_M + 1.0))) == ()
    assert zones_of(road(box("aside", OBSTACLE_X_M, 1.2, ROAD_HALF_M + 1.0))) != ()
