"""Steering noise: off by default, seeded, shaped as configured; in the harness it changes
what the car executes but not the recorded label."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cildrive.core.errors import ConfigError
from cildrive.core.units import FULL_LOCK_WHEEL_DEG
from cildrive.expert.driver import ExpertDriver
from cildrive.expert.noise import NoiseConfig, SteeringNoise
from cildrive.rollout.harness import run_episodes
from cildrive.sim.config import SimConfig

DT_S = 0.1
ALWAYS = NoiseConfig(episode_probability=1.0, event_probability_per_s=1.0)
SIM = SimConfig(render=False, route_length_m=40.0, start_lateral_noise_m=0.3)


def offsets(noise: SteeringNoise, steps: int, speed_mps: float = 0.0) -> np.ndarray:
    return np.array([noise.step(speed_mps) for _ in range(steps)])


def test_episode_probability_decides_which_episodes_are_noisy() -> None:
    cfg = NoiseConfig()
    on = [SteeringNoise(cfg, np.random.default_rng(s), DT_S).enabled for s in range(2000)]
    assert np.mean(on) == pytest.approx(0.2, abs=0.03)
    off = SteeringNoise(NoiseConfig(episode_probability=0.0), np.random.default_rng(0), DT_S)
    assert not off.enabled and not offsets(off, 500).any()


def one_event(seed: int) -> np.ndarray:
    """The offsets of the first event (it starts at once: probability 1 per second)."""
    noise = SteeringNoise(ALWAYS, np.random.default_rng(seed), DT_S)
    values = [noise.step(0.0)]
    assert noise.events == 1
    while noise.in_event:
        values.append(noise.step(0.0))
    return np.array(values)


@pytest.mark.parametrize("seed", range(10))
def test_events_are_triangles_of_the_configured_length_and_height(seed: int) -> None:
    ev = one_event(seed)
    n = ev.size
    assert ALWAYS.min_duration_s <= n * DT_S <= ALWAYS.max_duration_s + DT_S
    assert ev[0] == 0.0  # ramps up from nothing
    assert np.all(np.sign(ev[1:]) == np.sign(ev[1]))  # one sign per event
    peak = int(np.argmax(np.abs(ev)))
    assert abs(peak - 0.5 * n) <= 1.0  # rises to half time, then falls
    assert np.all(np.diff(np.abs(ev[: peak + 1])) > 0)
    assert np.all(np.diff(np.abs(ev[peak:])) < 0)
    top = np.abs(ev).max()
    assert ALWAYS.min_peak_fraction * ALWAYS.max_steer * 0.9 <= top <= ALWAYS.max_steer


def test_event_signs_and_peaks_vary() -> None:
    events = [one_event(seed) for seed in range(40)]
    signs = {float(np.sign(e[1])) for e in events}
    peaks = [np.abs(e).max() for e in events]
    assert signs == {-1.0, 1.0}
    assert max(peaks) - min(peaks) > 0.2


def test_event_start_probability_per_second() -> None:
    cfg = NoiseConfig(episode_probability=1.0, event_probability_per_s=0.25,
                      min_duration_s=0.1, max_duration_s=0.1)
    noise = SteeringNoise(cfg, np.random.default_rng(1), DT_S)
    steps = 40_000
    offsets(noise, steps)
    idle = steps - noise.events  # each event here lasts exactly one step
    per_step = noise.events / idle
    per_second = 1.0 - (1.0 - per_step) ** (1.0 / DT_S)
    assert per_second == pytest.approx(0.25, abs=0.02)


def test_noise_is_scaled_down_with_speed() -> None:
    slow = offsets(SteeringNoise(ALWAYS, np.random.default_rng(3), DT_S), 60, 0.0)
    fast = offsets(SteeringNoise(ALWAYS, np.random.default_rng(3), DT_S), 60,
                   ALWAYS.speed_halving_mps)
    assert np.abs(slow).max() > 0
    assert fast == pytest.approx(0.5 * slow)


def test_noise_is_seeded() -> None:
    a = offsets(SteeringNoise(ALWAYS, np.random.default_rng(5), DT_S), 300)
    b = offsets(SteeringNoise(ALWAYS, np.random.default_rng(5), DT_S), 300)
    c = offsets(SteeringNoise(ALWAYS, np.random.default_rng(6), DT_S), 300)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


@pytest.mark.parametrize(("kwargs", "key"), [
    ({"episode_probability": 1.5}, "noise.episode_probability"),
    ({"max_steer": -0.1}, "noise.max_steer"),
    ({"min_duration_s": 5.0}, "noise.min_duration_s"),
    ({"speed_halving_mps": 0.0}, "noise.speed_halving_mps"),
])
def test_config_errors_name_the_key(kwargs: dict, key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        NoiseConfig(**kwargs)


# ------------------------------------------------------------------------ in the harness
class Constant:
    """Always asks for the same steering."""

    def reset(self, slot, plan, rng):  # type: ignore[no-untyped-def]
        pass

    def act(self, obs, batch):  # type: ignore[no-untyped-def]
        return np.tile([0.05, 3.0], (batch.n, 1))


def steps_of(driver, noise: NoiseConfig | None, seed: int = 0, runs: int = 3):  # type: ignore[no-untyped-def]
    rows: list[tuple[int, dict]] = []
    res = run_episodes("narrow_track", driver, runs=runs, seed=seed, sim_config=SIM,
                       noise_config=noise, batch_size=2, progress=False,
                       on_step=lambda r, s: rows.append((r, s)))
    return res, rows


def test_off_by_default_the_car_executes_the_label() -> None:
    res, rows = steps_of(lambda sc, cfg: ExpertDriver(sc, cfg.vehicle), None)
    assert all(s["steer_applied_wheel_deg"] == s["steer_label_wheel_deg"] for _, s in rows)
    assert not any(r.noisy for r in res)


def test_noise_changes_the_applied_steering_but_not_the_label() -> None:
    _, rows = steps_of(Constant(), ALWAYS)
    label = np.array([s["steer_label_wheel_deg"] for _, s in rows])
    applied = np.array([s["steer_applied_wheel_deg"] for _, s in rows])
    assert label == pytest.approx(0.05 * FULL_LOCK_WHEEL_DEG)  # the driver's own steering, always
    assert np.abs(applied - label).max() > 20.0
    assert np.abs(applied - label).max() <= ALWAYS.max_steer * FULL_LOCK_WHEEL_DEG + 1e-9


@pytest.mark.slow
def test_with_noise_the_expert_labels_its_corrections() -> None:
    make = lambda sc, cfg: ExpertDriver(sc, cfg.vehicle)  # noqa: E731
    clean, _ = steps_of(make, None)
    noisy, rows = steps_of(make, ALWAYS)
    assert all(r.noisy for r in noisy)
    label = np.array([s["steer_label_wheel_deg"] for _, s in rows])
    applied = np.array([s["steer_applied_wheel_deg"] for _, s in rows])
    assert np.any(np.abs(applied - label) > 20.0)
    # The car drifts and the expert's label counters it: where the noise pushes one way
    # the label, compared with the clean run, leans the other way on average.
    diff = applied - label
    pushed = np.abs(diff) > 20.0
    corr = np.corrcoef(diff[pushed], label[pushed])[0, 1]
    assert corr < 0.0
    assert not np.array_equal(clean[0].trajectory, noisy[0].trajectory)
    _, rows2 = steps_of(make, ALWAYS)
    assert [s["steer_applied_wheel_deg"] for _, s in rows2] == list(applied)
    other, _ = steps_of(make, ALWAYS, seed=1)
    assert not np.array_equal(other[0].steer_applied_wheel_deg, noisy[0].steer_applied_wheel_deg)
    assert math.isfinite(float(np.sum(label)))
