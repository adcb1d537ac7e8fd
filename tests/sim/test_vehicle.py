"""Tests of the kinematic bicycle model against closed forms, limits and determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cildrive.core.errors import ConfigError
from cildrive.core.units import FULL_LOCK_WHEEL_DEG, FULL_LOCK_WHEEL_RAD
from cildrive.sim.vehicle import PHYSICS_DT_S, VehicleBatch, VehicleParams

DT = PHYSICS_DT_S


def drive(vb: VehicleBatch, steer: float, target: float, steps: int, dt: float = DT) -> np.ndarray:
    """Step with constant commands; the (steps, N, 3) poses after each step."""
    out = []
    for _ in range(steps):
        vb.step(steer, target, dt)
        out.append(vb.poses())
    return np.array(out)


def test_straight_line_is_x_equals_v_t() -> None:
    vb = VehicleBatch(1)
    yaw0 = 0.3
    vb.reset(0, np.array([[2.0, -1.0, yaw0]]), speed_mps=5.0)
    poses = drive(vb, 0.0, 5.0, 250)
    t = DT * np.arange(1, 251)
    np.testing.assert_allclose(poses[:, 0, 0], 2.0 + 5.0 * t * math.cos(yaw0), atol=1e-9)
    np.testing.assert_allclose(poses[:, 0, 1], -1.0 + 5.0 * t * math.sin(yaw0), atol=1e-9)
    np.testing.assert_allclose(poses[:, 0, 2], yaw0, atol=1e-12)
    assert vb.speed_mps[0] == pytest.approx(5.0, abs=1e-12)


@pytest.mark.parametrize("steer_wheel_deg", [270.0, -FULL_LOCK_WHEEL_DEG, 45.0])
def test_constant_steering_drives_the_closed_form_circle(steer_wheel_deg: float) -> None:
    p = VehicleParams()
    s = math.radians(steer_wheel_deg)
    radius = p.wheelbase_m / math.tan(s / p.steering_ratio)  # signed: < 0 turns right
    x0, y0, yaw0, v = 3.0, 4.0, 1.0, 4.0
    vb = VehicleBatch(1, p)
    vb.reset(0, np.array([x0, y0, yaw0]), speed_mps=v, steer_wheel_rad=s)
    poses = drive(vb, s, v, 500)
    cx, cy = x0 - radius * math.sin(yaw0), y0 + radius * math.cos(yaw0)
    dist = np.hypot(poses[:, 0, 0] - cx, poses[:, 0, 1] - cy)
    np.testing.assert_allclose(dist, abs(radius), rtol=1e-10)
    t = DT * np.arange(1, 501)
    yaw = yaw0 + v * t / radius
    np.testing.assert_allclose(np.cos(poses[:, 0, 2]), np.cos(yaw), atol=1e-9)
    np.testing.assert_allclose(np.sin(poses[:, 0, 2]), np.sin(yaw), atol=1e-9)


def test_circle_radius_after_the_lag_settles() -> None:
    p = VehicleParams()
    s = math.radians(360.0)
    vb = VehicleBatch(1, p)
    vb.reset(0, np.zeros(3), speed_mps=3.0)  # wheel straight: it must first turn in
    drive(vb, s, 3.0, 150)  # 3 s: slew (0.5 s) plus 25 lag time constants
    assert vb.steer_wheel_rad[0] == pytest.approx(s, abs=1e-9)
    x, y, yaw = vb.poses()[0]
    radius = p.wheelbase_m / math.tan(s / p.steering_ratio)
    cx, cy = x - radius * math.sin(yaw), y + radius * math.cos(yaw)
    poses = drive(vb, s, 3.0, 300)
    np.testing.assert_allclose(
        np.hypot(poses[:, 0, 0] - cx, poses[:, 0, 1] - cy), radius, rtol=1e-8
    )


def test_steering_ratio_maps_full_lock_to_36_degrees_and_clips() -> None:
    p = VehicleParams()
    assert p.max_steer_wheel_rad == FULL_LOCK_WHEEL_RAD  # the one constant
    assert p.max_road_wheel_rad == pytest.approx(math.radians(36.0))
    assert p.min_turn_radius_m == pytest.approx(2.9 / math.tan(math.radians(36.0)))
    vb = VehicleBatch(2, p)
    vb.reset(slice(None), np.zeros((2, 3)))
    for _ in range(200):
        vb.step(np.array([math.radians(1000.0), -FULL_LOCK_WHEEL_RAD]), 0.0, DT)
    np.testing.assert_allclose(vb.steer_wheel_rad, [FULL_LOCK_WHEEL_RAD, -FULL_LOCK_WHEEL_RAD])
    np.testing.assert_allclose(vb.steer_road_rad, [math.radians(36), -math.radians(36)])


def test_rate_limit_without_lag_slews_at_exactly_the_rate() -> None:
    p = VehicleParams(steer_lag_s=0.0)
    vb = VehicleBatch(1, p)
    vb.reset(0, np.zeros(3))
    angles = [vb.steer_wheel_rad[0]]
    for _ in range(60):
        vb.step(p.max_steer_wheel_rad, 0.0, DT)
        angles.append(vb.steer_wheel_rad[0])
    k = np.arange(61)
    expected = np.minimum(k * p.max_steer_wheel_rate_radps * DT, p.max_steer_wheel_rad)
    np.testing.assert_allclose(angles, expected, atol=1e-12)


def test_rate_limit_bounds_every_step_with_lag() -> None:
    p = VehicleParams()
    rng = np.random.default_rng(0)
    vb = VehicleBatch(8, p)
    vb.reset(slice(None), np.zeros((8, 3)))
    for _ in range(200):
        before = vb.steer_wheel_rad.copy()
        vb.step(rng.uniform(-12.0, 12.0, 8), 3.0, DT)
        change = np.abs(vb.steer_wheel_rad - before)
        assert np.all(change <= p.max_steer_wheel_rate_radps * DT * (1 + 1e-12))
        assert np.all(np.abs(vb.steer_wheel_rad) <= p.max_steer_wheel_rad)
    assert change.max() == pytest.approx(p.max_steer_wheel_rate_radps * DT)  # it does slew


def test_lag_is_first_order_on_small_steps() -> None:
    p = VehicleParams(steer_lag_s=0.1, max_steer_wheel_rate_radps=1e6)
    cmd = math.radians(10.0)
    vb = VehicleBatch(1, p)
    vb.reset(0, np.zeros(3))
    got = []
    for _ in range(30):
        vb.step(cmd, 0.0, DT)
        got.append(vb.steer_wheel_rad[0])
    t = DT * np.arange(1, 31)
    np.testing.assert_allclose(got, cmd * (1.0 - np.exp(-t / 0.1)), rtol=1e-12)


def test_acceleration_and_braking_limits() -> None:
    p = VehicleParams()
    vb = VehicleBatch(1, p)
    vb.reset(0, np.zeros(3))
    poses = drive(vb, 0.0, p.max_speed_mps, 50)  # 1 s, saturated the whole time
    assert vb.speed_mps[0] == pytest.approx(p.max_accel_mps2 * 1.0, abs=1e-12)
    assert poses[-1, 0, 0] == pytest.approx(0.5 * p.max_accel_mps2 * 1.0**2, abs=1e-12)
    assert vb.accel_mps2[0] == pytest.approx(p.max_accel_mps2)
    vb.reset(0, np.zeros(3), speed_mps=9.0)
    poses = drive(vb, 0.0, 0.0, 25)  # 0.5 s, saturated
    assert vb.speed_mps[0] == pytest.approx(9.0 - p.max_brake_mps2 * 0.5, abs=1e-12)
    assert poses[-1, 0, 0] == pytest.approx(9.0 * 0.5 - 0.5 * p.max_brake_mps2 * 0.5**2, abs=1e-12)


def test_pi_controller_reaches_the_target_without_windup_overshoot() -> None:
    p = VehicleParams()
    vb = VehicleBatch(1, p)
    vb.reset(0, np.zeros(3))
    speeds = []
    for _ in range(1000):  # 20 s; the first ~3 s are saturated at max_accel
        vb.step(0.0, 8.0, DT)
        speeds.append(vb.speed_mps[0])
    speeds = np.array(speeds)
    assert np.all(np.abs(speeds[250:] - 8.0) < 0.05)  # within 5 cm/s after 5 s
    assert speeds[-1] == pytest.approx(8.0, abs=0.02)
    assert speeds.max() < 8.0 + 0.05  # an integral wound up while saturated would overshoot


def test_no_reversing_and_top_speed() -> None:
    p = VehicleParams()
    vb = VehicleBatch(1, p)
    vb.reset(0, np.zeros(3), speed_mps=2.0)
    xs = drive(vb, 0.0, -5.0, 200)[:, 0, 0]  # negative targets mean stop
    assert np.all(np.diff(xs) >= 0.0)
    assert vb.speed_mps[0] == 0.0
    stop_x = xs[-1]
    drive(vb, 0.0, 0.0, 100)
    assert vb.speed_mps[0] == 0.0 and vb.x[0] == stop_x and vb.speed_integral_m[0] == 0.0
    speeds = []
    for _ in range(600):
        vb.step(0.0, 100.0, DT)
        speeds.append(vb.speed_mps[0])
    assert max(speeds) == pytest.approx(p.max_speed_mps)


def test_batch_of_n_equals_n_singles() -> None:
    rng = np.random.default_rng(1)
    n, steps = 5, 150
    poses0 = rng.uniform(-10, 10, (n, 3))
    steer = rng.uniform(-10.0, 10.0, (steps, n))
    target = rng.uniform(0.0, 10.0, (steps, n))
    batch = VehicleBatch(n)
    batch.reset(slice(None), poses0, speed_mps=1.0)
    singles = [VehicleBatch(1) for _ in range(n)]
    for i, single in enumerate(singles):
        single.reset(0, poses0[i], speed_mps=1.0)
    for k in range(steps):
        batch.step(steer[k], target[k], DT)
        for i, single in enumerate(singles):
            single.step(steer[k, i : i + 1], target[k, i : i + 1], DT)
    for name, arr in batch.state_dict().items():
        single_arr = np.concatenate([s.state_dict()[name] for s in singles])
        np.testing.assert_allclose(arr, single_arr, rtol=1e-12, atol=1e-12, err_msg=name)


def test_active_mask_freezes_inactive_vehicles() -> None:
    vb = VehicleBatch(3)
    vb.reset(slice(None), np.zeros((3, 3)), speed_mps=2.0)
    x_view = vb.x  # views held by an env must stay live
    before = vb.state_dict()
    vb.step(1.0, 5.0, DT, active=np.array([True, False, True]))
    after = vb.state_dict()
    for name in after:
        assert after[name][1] == before[name][1], name
    assert after["x"][0] > 0 and after["steer_wheel_rad"][2] != 0
    assert x_view[0] == after["x"][0]


def test_determinism_and_state_round_trip() -> None:
    def run(vb: VehicleBatch, seed: int) -> None:
        rng = np.random.default_rng(seed)
        for _ in range(100):
            vb.step(rng.uniform(-9, 9, vb.n), rng.uniform(0, 10, vb.n), DT)

    a, b = VehicleBatch(4), VehicleBatch(4)
    for vb in (a, b):
        vb.reset(slice(None), np.zeros((4, 3)))
        run(vb, 3)
    for name, arr in a.state_dict().items():
        assert arr.tobytes() == b.state_dict()[name].tobytes(), name
    snap = a.state_dict()
    run(a, 4)
    b.load_state_dict(snap)
    run(b, 4)
    for name, arr in a.state_dict().items():
        assert arr.tobytes() == b.state_dict()[name].tobytes(), name


def test_footprints_are_the_body_rectangle_ccw() -> None:
    p = VehicleParams()
    vb = VehicleBatch(2, p)
    vb.reset(slice(None), np.array([[1.0, 2.0, 0.0], [0.0, 0.0, math.pi / 2]]))
    fp = vb.footprints()
    assert fp.shape == (2, 4, 2)
    np.testing.assert_allclose(
        fp[0], [[0.1, 1.05], [4.8, 1.05], [4.8, 2.95], [0.1, 2.95]], atol=1e-12
    )
    np.testing.assert_allclose(fp[1].min(axis=0), [-0.95, -0.9], atol=1e-12)
    np.testing.assert_allclose(fp[1].max(axis=0), [0.95, 3.8], atol=1e-12)
    x, y = fp[..., 0], fp[..., 1]
    signed_area = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
    np.testing.assert_allclose(signed_area, p.length_m * p.width_m)
    np.testing.assert_allclose(vb.centers(), fp.mean(axis=1), atol=1e-12)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("length_m", 0.0),
        ("width_m", -1.0),
        ("steering_ratio", float("nan")),
        ("steer_lag_s", -0.1),
        ("max_brake_mps2", True),
        ("speed_kp", "fast"),
        ("wheelbase_m", 4.5),  # wheelbase + overhang longer than the car
        ("max_steer_wheel_rad", math.radians(1300)),  # 87 deg at the road wheels
    ],
)
def test_params_validation_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        VehicleParams(**{field: value})


def test_bad_inputs_raise() -> None:
    vb = VehicleBatch(2)
    with pytest.raises(ValueError, match="speed_mps"):
        vb.reset(0, np.zeros(3), speed_mps=-1.0)
    with pytest.raises(ValueError, match="poses"):
        vb.reset(slice(None), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        vb.step(np.array([0.0, np.nan]), 1.0, DT)
    vb.step(np.array([0.0, np.nan]), 1.0, DT, active=np.array([True, False]))  # ignored
    with pytest.raises(ValueError, match="dt_s"):
        vb.step(0.0, 1.0, 0.0)
