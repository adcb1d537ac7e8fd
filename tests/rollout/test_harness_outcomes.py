"""Scripted drivers through the harness, and their outcomes counted by the metrics: a crash
where the geometry says, a timeout, a finish; and the learned driver with no privileged
state at all."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS
from typing import Any, ClassVar

import numpy as np
import pytest

from cildrive.core.purposes import DrivingPurpose as P
from cildrive.policy.runtime import PolicyDriver, RuntimeConfig
from cildrive.rollout.evaluate import metrics, steering_smoothness
from cildrive.rollout.harness import EpisodeResult, crossing_record, run_episodes
from cildrive.sim.camera import CameraConfig
from cildrive.sim.config import SimConfig
from cildrive.sim.testing import corridor
from cildrive.sim.vehicle import VehicleParams

# An instant steering actuator: at full lock from the first step, the rear axle runs on
# one circle, whatever the speed does.
INSTANT = VehicleParams(steer_lag_s=0.0, max_steer_wheel_rate_radps=1e4)
SIM = SimConfig(render=False, route_length_m=40.0, timeout_s=12.0, vehicle=INSTANT)


class Constant:
    """Every slot gets the same action [steer_norm, target_speed_mps]."""

    def __init__(self, steer: float, speed_mps: float):
        self.action = (steer, speed_mps)

    def reset(self, slot: int, plan: Any, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray], batch: Any) -> np.ndarray:
        return np.tile(self.action, (len(obs["purpose"]), 1))


class Zigzag(Constant):
    """Steering alternating between +-``amplitude`` every step."""

    def __init__(self, amplitude: float):
        super().__init__(0.0, 3.0)
        self.sign = 1.0
        self.amplitude = amplitude

    def act(self, obs: dict[str, np.ndarray], batch: Any) -> np.ndarray:
        self.sign = -self.sign
        return np.tile((self.sign * self.amplitude, 3.0), (len(obs["purpose"]), 1))


def drive(driver: Any, scene: Any = None, runs: int = 1, sim: SimConfig = SIM,
          **kw: Any) -> list[EpisodeResult]:
    return run_episodes(corridor() if scene is None else scene, driver, runs=runs, seed=0,
                        sim_config=sim, batch_size=2, progress=False, **kw)


def full_lock_contact() -> tuple[float, float]:
    """Where the front-left corner of a car circling left at full lock from (2, 0),
    heading +x, reaches the corridor's left edge y = 3 (closed form)."""
    p = INSTANT
    radius = p.wheelbase_m / math.tan(p.max_road_wheel_rad)  # rear axle [m]
    fx, fy = p.length_m - p.rear_overhang_m, p.width_m / 2  # the corner in the body frame

    def y_of(theta: float) -> float:  # the corner's y after turning by theta about (2, R)
        return radius + fx * math.sin(theta) + (fy - radius) * math.cos(theta)

    lo, hi = 0.0, math.pi / 2
    for _ in range(60):  # y_of rises on [0, pi/2] here: bisection
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if y_of(mid) < 3.0 else (lo, mid)
    theta = lo
    return 2.0 + fx * math.cos(theta) - (fy - radius) * math.sin(theta), 3.0


def test_full_lock_crashes_into_the_left_edge_where_the_circle_meets_it() -> None:
    (res,) = drive(Constant(1.0, 2.0))
    assert res.outcome == "crash"
    assert res.crash["kind"] == "edge" and res.crash["obstacle_id"] is None
    x, y = full_lock_contact()
    # Collisions are checked every physics step (at most 4 cm of travel at 2 m/s).
    assert res.crash["x"] == pytest.approx(x, abs=0.05)
    assert res.crash["y"] == pytest.approx(y, abs=0.02)
    # The rear axle stayed on its circle of radius L / tan(36 deg) about (2, R).
    radius = INSTANT.wheelbase_m / math.tan(INSTANT.max_road_wheel_rad)
    d = np.hypot(res.trajectory[:, 0] - 2.0, res.trajectory[:, 1] - radius)
    assert d == pytest.approx(radius, abs=1e-3)
    assert res.steer_applied_wheel_deg == pytest.approx(540.0)


def test_a_wall_across_the_corridor_is_hit_at_its_face() -> None:
    (res,) = drive(Constant(0.0, 3.0), scene=corridor(wall_at_m=20.0))
    assert res.outcome == "crash" and res.crash["kind"] == "obstacle"
    assert (res.crash["obstacle_id"], res.crash["obstacle_kind"]) == ("wall", "wall")
    assert res.crash["x"] == pytest.approx(19.75, abs=0.07)  # the wall's near face
    front_m = INSTANT.length_m - INSTANT.rear_overhang_m
    assert res.final_pose[0] + front_m == pytest.approx(19.75, abs=0.07)


def test_outcomes_are_counted_right_by_the_metrics() -> None:
    finished = drive(Constant(0.0, 4.0), runs=2)
    timed_out = drive(Constant(0.0, 0.0), runs=1)
    crashed = drive(Constant(1.0, 2.0), runs=3) + drive(Constant(0.0, 3.0), runs=1,
                                                          scene=corridor(wall_at_m=20.0))
    assert [r.outcome for r in finished] == ["success"] * 2
    assert timed_out[0].outcome == "timeout" and timed_out[0].duration_s == pytest.approx(12.0)
    assert timed_out[0].distance_m == 0.0 and timed_out[0].route_completion == 0.0
    everything = finished + timed_out + crashed
    m = metrics(everything)
    assert (m["runs"], m["successes"], m["timeouts"], m["crashes"]) == (7, 2, 1, 4)
    assert m["success_rate"] == pytest.approx(2 / 7) and m["crash_rate"] == pytest.approx(4 / 7)
    assert m["crashes_by_kind"] == {"edge": 3, "obstacle": 1}
    assert m["crashes_by_obstacle_kind"] == {"wall": 1}
    assert m["route_completion"] == pytest.approx(np.mean([r.route_completion
                                                           for r in everything]))
    assert m["distance_km"] == pytest.approx(sum(r.distance_m for r in everything) / 1000)
    assert m["km_per_crash"] == pytest.approx(m["distance_km"] / 4)
    assert m["min_clearance_m"] == 0.0  # the wall was touched
    assert m["steering_smoothness"] == 0.0  # constant steering: no steering rate at all


def test_steering_smoothness_is_the_mean_rate_of_the_commanded_wheel_angle() -> None:
    (res,) = drive(Zigzag(0.1), sim=SimConfig(render=False, route_length_m=20.0,
                                              timeout_s=3.0))
    # +-54 deg every 0.1 s: 108 deg of travel per step, 1080 deg/s.
    assert np.abs(np.diff(res.steer_applied_wheel_deg)) == pytest.approx(108.0)
    assert steering_smoothness([res]) == pytest.approx(1080.0)
    assert metrics([res])["steering_smoothness"] == pytest.approx(1080.0)


# ------------------------------------------------------------------ the learned driver
class FakePredictor:
    """Steers by the camera's brightness: a constant angle if the image is not black."""

    camera_hw = (16, 48)
    info: ClassVar[dict] = {"fake": True}

    def __init__(self, wheel_deg: float):
        self.wheel_deg = wheel_deg
        self.brightness: list[float] = []

    def predict(self, images: np.ndarray, purposes: np.ndarray,
                speeds_mps: np.ndarray) -> np.ndarray:
        self.brightness.append(float(images.mean()))
        return np.where(images.reshape(len(images), -1).mean(axis=1) > 0, self.wheel_deg, 0.0)


class Unprivileged:
    """The policy driver, handed none of the harness's privileged state."""

    def __init__(self, inner: PolicyDriver):
        self.inner = inner

    def reset(self, slot: int, plan: Any, rng: np.random.Generator) -> None:
        self.inner.reset(slot, None, None)

    def act(self, obs: dict[str, np.ndarray], batch: Any) -> np.ndarray:
        return self.inner.act(obs, None)


CAMERA_SIM = SimConfig(render=True, camera=CameraConfig(width=48, height=16),
                       route_length_m=25.0, timeout_s=20.0, vehicle=INSTANT)


def test_the_learned_driver_drives_with_no_privileged_state() -> None:
    straight = FakePredictor(0.0)
    res = drive(Unprivileged(PolicyDriver(straight, control_dt_s=0.1)), runs=2, sim=CAMERA_SIM)
    assert [r.outcome for r in res] == ["success", "success"]
    assert min(straight.brightness) > 0  # it saw a rendered camera
    # Straight on at the speed rule's 15 km/h (the PI controller holds it).
    assert res[0].speed_mps.max() == pytest.approx(15 / 3.6, abs=0.05)

    left = FakePredictor(540.0)
    policy = PolicyDriver(left, RuntimeConfig(filter_cutoff_hz=None), control_dt_s=0.1)
    (crash,) = drive(Unprivileged(policy), sim=CAMERA_SIM)
    assert crash.outcome == "crash" and crash.crash["kind"] == "edge"
    # Unfiltered full lock from the first step: the scripted full-lock crash exactly,
    # at the floor speed of the rule.
    assert crash.crash["x"] == pytest.approx(full_lock_contact()[0], abs=0.05)
    assert crash.speed_mps.max() <= 1.5 + 1e-9


def test_crossings_stop_at_a_wrong_exit_and_are_open_inside_the_last_zone() -> None:
    def crossing(zone: str, command: P, exit_arc_m: float) -> NS:
        return NS(intersection=NS(id=zone), command=command, entry_heading_rad=0.0,
                  exit_arc_m=exit_arc_m)

    plan = NS(crossings=(crossing("a", P.LEFT, 20.0), crossing("b", P.STRAIGHT, 50.0),
                         crossing("c", P.RIGHT, 80.0)))
    ok = {"intersection": "a", "correct": True, "exit_heading_rad": math.pi / 2}
    wrong = {"intersection": "b", "correct": False, "exit_heading_rad": -math.pi / 2}
    got = crossing_record(plan, [ok, wrong], None, 45.0)  # type: ignore[arg-type]
    assert got == [
        {"intersection": "a", "commanded": "left", "taken": "left", "correct": True},
        {"intersection": "b", "commanded": "straight", "taken": "right", "correct": False}]
    # ended inside b: b open; never entered b but progressed beyond it: passed
    assert crossing_record(plan, [ok], "b", 45.0)[1] == {  # type: ignore[arg-type]
        "intersection": "b", "commanded": "straight", "taken": None, "correct": None}
    passed = crossing_record(plan, [ok], None, 60.0)  # type: ignore[arg-type]
    assert [c["intersection"] for c in passed] == ["a", "b"]
    assert crossing_record(plan, [], None, 5.0) == []  # type: ignore[arg-type]
