"""Pure pursuit against its closed form, on a straight line and on a circle; the speed
rule; rounded corners; the expert's config validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cildrive.core.errors import ConfigError
from cildrive.expert.driver import ExpertConfig, ExpertDriver
from cildrive.expert.pure_pursuit import (
    lookahead_distance,
    lookahead_point,
    pure_pursuit_delta,
    round_corners,
    wheel_from_delta,
)
from cildrive.expert.speed import SpeedRule
from cildrive.navigation.planner import Plan
from cildrive.sim.roadgraph import Route
from cildrive.sim.scene import Node, Pose2D, Road, Scene, StartPose
from cildrive.sim.vehicle import VehicleBatch, VehicleParams

L = VehicleParams().wheelbase_m
PHYSICS_DT_S, SUBSTEPS = 0.02, 5


def polyline_route(points: np.ndarray) -> Route:
    return Route(points=np.asarray(points, dtype=np.float64), edges=(), visits=())


def straight(length_m: float = 200.0) -> Route:
    x = np.arange(0.0, length_m + 1e-9, 0.25)
    return polyline_route(np.stack([x, np.zeros_like(x)], axis=1))


def circle(radius_m: float, laps: float = 4.0) -> Route:
    """Counter-clockwise around the origin, starting at (R, 0) heading +y."""
    n = int(laps * 2.0 * math.pi * radius_m / 0.25)
    t = np.linspace(0.0, laps * 2.0 * math.pi, n + 1)
    return polyline_route(np.stack([radius_m * np.cos(t), radius_m * np.sin(t)], axis=1))


def empty_scene() -> Scene:
    return Scene(name="void", nodes=(Node(id="a", x=0.0, y=0.0), Node(id="b", x=10.0, y=0.0)),
                 roads=(Road(id="ab", start="a", end="b", width_m=6.0,
                             points=((0.0, 0.0), (10.0, 0.0))),),
                 starts=(StartPose(id="s", pose=Pose2D(x=1.0, y=0.0, yaw=0.0)),))


def drive(route: Route, pose: tuple[float, float, float], seconds: float,
          config: ExpertConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop: the expert on ``route`` and the vehicle model, no scene around them.
    Returns poses (T, 3) and normalised steering commands (T,)."""
    expert = ExpertDriver(empty_scene(), config=config or ExpertConfig(avoidance=None))
    expert.reset(0, Plan(route, ()))
    path = expert.path(0)
    car = VehicleBatch(1)
    car.reset(0, np.array([pose]))
    s = 0.0
    poses, steers = [], []
    for _ in range(round(seconds / (PHYSICS_DT_S * SUBSTEPS))):
        p = car.poses()[0]
        s, _ = path.project(p[:2], s - 3.0, s + 8.0)
        steer, speed = expert.command(0, p, float(car.speed_mps[0]), s)
        poses.append(p)
        steers.append(steer)
        for _ in range(SUBSTEPS):
            car.step(steer * car.params.max_steer_wheel_rad, speed, PHYSICS_DT_S)
    return np.array(poses), np.array(steers)


# ------------------------------------------------------------------------ closed form
def test_delta_matches_the_closed_form_for_a_known_geometry() -> None:
    # Target 3 m ahead, 4 m to the left: Ld = 5, sin(alpha) = 0.8.
    delta = pure_pursuit_delta(np.array([0.0, 0.0, 0.0]), np.array([3.0, 4.0]), L)
    assert delta == pytest.approx(math.atan(2.0 * L * 0.8 / 5.0), abs=1e-12)
    # The same geometry rotated and moved: the law depends on relative geometry only.
    yaw = 1.1
    c, s = math.cos(yaw), math.sin(yaw)
    target = np.array([10.0 + 3.0 * c - 4.0 * s, -2.0 + 3.0 * s + 4.0 * c])
    assert pure_pursuit_delta(np.array([10.0, -2.0, yaw]), target, L) == pytest.approx(
        float(delta), abs=1e-12)
    # A target on the right steers right, by the same amount.
    assert pure_pursuit_delta(np.array([0.0, 0.0, 0.0]), np.array([3.0, -4.0]), L) == (
        pytest.approx(-float(delta), abs=1e-12))


def test_lookahead_point_on_a_straight_line_is_the_circle_cut() -> None:
    route = straight()
    # 1 m right of the line, heading along it, Ld = 5: the point is (sqrt(24), 0).
    point, s = lookahead_point(route, np.array([0.0, -1.0]), 0.0, 5.0)
    assert point == pytest.approx([math.sqrt(24.0), 0.0], abs=1e-9)
    assert s == pytest.approx(math.sqrt(24.0), abs=1e-9)
    alpha = math.atan2(1.0, math.sqrt(24.0))
    delta = pure_pursuit_delta(np.array([0.0, -1.0, 0.0]), point, L)
    assert delta == pytest.approx(math.atan(2.0 * L * math.sin(alpha) / 5.0), abs=1e-12)


def test_lookahead_past_the_end_continues_straight() -> None:
    route = straight(10.0)
    point, s = lookahead_point(route, np.array([8.0, 0.0]), 8.0, 5.0)
    assert point == pytest.approx([13.0, 0.0], abs=1e-9)
    assert s == pytest.approx(13.0)


def test_wheel_angle_uses_the_steering_ratio_and_full_lock() -> None:
    p = VehicleParams()
    assert wheel_from_delta(0.1, p.steering_ratio, p.max_steer_wheel_rad) == pytest.approx(1.5)
    assert wheel_from_delta(1.0, p.steering_ratio, p.max_steer_wheel_rad) == pytest.approx(
        p.max_steer_wheel_rad)


def test_lookahead_grows_with_speed_up_to_its_maximum() -> None:
    ld = lookahead_distance(np.array([0.0, 2.0, 100.0]), base_m=2.5, gain_s=0.4, max_m=8.0)
    assert ld == pytest.approx([2.5, 3.3, 8.0])


# ---------------------------------------------------------------------- closed loop
def test_offset_start_on_a_straight_line_converges() -> None:
    poses, steers = drive(straight(), (0.0, -1.5, 0.0), seconds=25.0)
    assert steers[0] > 0.0  # first steer towards the line (left)
    late = poses[-50:]
    assert np.abs(late[:, 1]).max() < 0.02
    assert np.abs(late[:, 2]).max() < 0.01
    assert poses[:, 1].max() < 0.25  # a little overshoot at most (damping ~0.7)


@pytest.mark.parametrize("radius_m", [8.0, 15.0])
def test_steady_state_on_a_circle_is_the_circles_curvature(radius_m: float) -> None:
    poses, steers = drive(circle(radius_m), (radius_m, 0.0, math.pi / 2), seconds=40.0)
    p = VehicleParams()
    expected = math.atan(L / radius_m) * p.steering_ratio / p.max_steer_wheel_rad
    late = steers[-40:]
    assert late.mean() == pytest.approx(expected, rel=0.02)
    assert late.std() < 0.01 * expected
    radius = np.hypot(poses[-40:, 0], poses[-40:, 1])
    assert np.abs(radius - radius_m).max() < 0.05


# ------------------------------------------------------------------------ the path
def test_round_corners_replaces_a_right_angle_with_a_tangent_curve() -> None:
    a = np.stack([np.arange(0.0, 20.0, 0.25), np.zeros(80)], axis=1)
    b = np.stack([np.full(81, 20.0), np.arange(0.0, 20.25, 0.25)], axis=1)
    pts = np.concatenate([a, b])
    from cildrive.sim.roadgraph import Edge, NodeVisit

    visit = NodeVisit("c", 20.0, Edge("a", True), Edge("b", True))
    route = Route(points=pts, edges=(), visits=(visit,))
    path = round_corners(route, 5.0)
    # A quarter circle of radius 5 instead of two legs of 5 m: shorter by 10 - 5 pi / 2.
    assert path.length_m == pytest.approx(route.length_m - (10.0 - 2.5 * math.pi), abs=0.05)
    turn = np.abs(np.diff(np.unwrap(path.headings_rad[:-1])))
    assert turn.max() < 0.1  # no kink left
    corner = np.array([20.0, 0.0])
    gap = np.min(np.linalg.norm(path.points - corner, axis=1))
    assert gap == pytest.approx(5.0 * (math.sqrt(2.0) - 1.0), abs=0.05)
    assert round_corners(route, 0.0) is route


# ------------------------------------------------------------------- speed and config
def test_speed_falls_linearly_with_steering_to_the_floor() -> None:
    rule = SpeedRule(cruise_speed_mps=4.0, min_speed_mps=1.0, steer_at_floor=0.5)
    assert rule.target(np.array([0.0, 0.25, -0.25, 0.5, 1.0])) == pytest.approx(
        [4.0, 2.5, 2.5, 1.0, 1.0])
    assert SpeedRule().target(0.0) == pytest.approx(15.0 / 3.6)


@pytest.mark.parametrize(("kwargs", "key"), [
    ({"lookahead_base_m": 0.0}, "expert.lookahead_base_m"),
    ({"lookahead_gain_s": -1.0}, "expert.lookahead_gain_s"),
    ({"lookahead_max_m": 1.0}, "expert.lookahead_max_m"),
    ({"corner_radius_m": float("nan")}, "expert.corner_radius_m"),
])
def test_expert_config_errors_name_the_key(kwargs: dict, key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        ExpertConfig(**kwargs)


def test_speed_rule_and_dict_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"expert\.speed\.min_speed_mps"):
        SpeedRule(min_speed_mps=10.0)
    with pytest.raises(ConfigError, match=r"expert\.avoidance\.margin_m"):
        ExpertConfig.from_dict({"avoidance": {"margin_m": -1.0}})
    with pytest.raises(ConfigError, match="unknown key"):
        ExpertConfig.from_dict({"lookahead": 3.0})
    cfg = ExpertConfig.from_dict({"avoidance": None, "speed": {"min_speed_mps": 2.0}})
    assert cfg.avoidance is None and cfg.speed.min_speed_mps == 2.0
