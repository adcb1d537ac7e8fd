"""The runtime driver: the low-pass filter against its closed form, the speed rule, and a
driver that needs no privileged state."""

from __future__ import annotations

import ast
import math
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

import cildrive.policy.runtime as runtime_module
from cildrive.core.errors import ConfigError
from cildrive.expert.speed import KMH
from cildrive.policy.runtime import LowPassFilter, PolicyDriver, RuntimeConfig

HW = (6, 9)


class Constant:
    """A fake predictor: the same steering-wheel angle for every image."""

    camera_hw = HW
    info: ClassVar[dict] = {"fake": True}

    def __init__(self, wheel_deg: float):
        self.wheel_deg = wheel_deg
        self.calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def predict(self, images: np.ndarray, purposes: np.ndarray,
                speeds_mps: np.ndarray) -> np.ndarray:
        self.calls.append((images, purposes, speeds_mps))
        return np.full(images.shape[0], self.wheel_deg)


def obs(n: int, *, purpose: int = 0, speed: float = 2.0) -> dict[str, np.ndarray]:
    return {"image": np.zeros((n, *HW, 3), np.uint8), "purpose": np.full(n, purpose),
            "speed": np.full((n, 1), speed)}


def test_filter_step_response_is_the_closed_form() -> None:
    dt, fc = 0.1, 2.0
    f = LowPassFilter(fc, dt, slots=1)
    ys = [f(np.ones(1))[0] for _ in range(30)]
    k = np.arange(1, 31)
    assert ys == pytest.approx(1.0 - np.exp(-k * dt * 2 * math.pi * fc), rel=1e-12)
    assert f.gain == pytest.approx(1.0 - math.exp(-2 * math.pi * fc * dt))


def test_filter_is_exact_for_a_held_input_at_any_step() -> None:
    # One step of 0.1 s equals ten of 0.01 s: the discretisation is exact, not Euler.
    coarse, fine = LowPassFilter(1.0, 0.1, 1), LowPassFilter(1.0, 0.01, 1)
    y = coarse(np.array([3.0]))[0]
    for _ in range(10):
        z = fine(np.array([3.0]))[0]
    assert y == pytest.approx(z, rel=1e-12)


def test_filter_slots_are_independent_and_reset_alone() -> None:
    f = LowPassFilter(2.0, 0.1)
    for _ in range(5):
        out = f(np.array([1.0, -2.0, 0.0]))
    a = 1 - math.exp(-2 * math.pi * 0.2)
    assert out == pytest.approx([1 - (1 - a) ** 5, -2 * (1 - (1 - a) ** 5), 0.0])
    f.reset(1)
    assert f(np.array([1.0, 1.0, 1.0]))[1] == pytest.approx(a)
    f.reset(4)  # a slot not seen yet
    assert f.state.size == 5


@pytest.mark.parametrize("cutoff", [None, 0.0])
def test_no_filter_passes_the_prediction_through(cutoff: float | None) -> None:
    d = PolicyDriver(Constant(270.0), RuntimeConfig(filter_cutoff_hz=cutoff), control_dt_s=0.1)
    assert d.act(obs(2))[:, 0] == pytest.approx([0.5, 0.5])
    assert not d.config.filtered


def test_the_speed_rule_lowers_the_target_in_proportion_to_the_steering() -> None:
    cfg = RuntimeConfig(filter_cutoff_hz=None)
    v0, v1 = 15 * KMH, 1.5
    for wheel_deg, expected in ((0.0, v0), (270.0, v0 - 0.5 * (v0 - v1)),
                                (-540.0, v1), (-135.0, v0 - 0.25 * (v0 - v1))):
        d = PolicyDriver(Constant(wheel_deg), cfg, control_dt_s=0.1)
        steer, speed = d.act(obs(1))[0]
        assert steer == pytest.approx(wheel_deg / 540.0)
        assert speed == pytest.approx(expected)
    half = PolicyDriver(Constant(270.0), RuntimeConfig(filter_cutoff_hz=None,
                                                       steer_at_floor=0.5), control_dt_s=0.1)
    assert half.act(obs(1))[0, 1] == pytest.approx(v1)  # the floor is reached at half lock


def test_the_speed_follows_the_filtered_steering() -> None:
    d = PolicyDriver(Constant(540.0), RuntimeConfig(filter_cutoff_hz=2.0), control_dt_s=0.1)
    a = 1 - math.exp(-2 * math.pi * 2.0 * 0.1)
    steer, speed = d.act(obs(1))[0]
    assert steer == pytest.approx(a)
    assert speed == pytest.approx(15 * KMH - (15 * KMH - 1.5) * a)
    assert d.last_predicted_wheel_deg[0] == 540.0
    assert d.last_command_wheel_deg[0] == pytest.approx(540.0 * a)


def test_the_driver_runs_with_no_privileged_state_at_all() -> None:
    pred = Constant(-100.0)
    d = PolicyDriver(pred, control_dt_s=0.1)
    d.reset(0, None, None)
    d.reset(2, None, None)
    out = d.act(obs(3, purpose=2, speed=3.5), None)
    assert out.shape == (3, 2) and np.isfinite(out).all()
    images, purposes, speeds = pred.calls[-1]
    assert images.shape == (3, *HW, 3) and purposes.tolist() == [2, 2, 2]
    assert speeds.shape == (3,) and speeds.tolist() == [3.5, 3.5, 3.5]
    # Resetting a slot starts its filter from straight again, the others go on.
    d.act(obs(3), None)
    d.reset(1)
    out = d.act(obs(3), None)
    assert abs(out[1, 0]) < abs(out[0, 0]) and out[0, 0] == pytest.approx(out[2, 0])


def test_the_runtime_imports_nothing_from_the_simulator() -> None:
    tree = ast.parse(Path(runtime_module.__file__).read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not [m for m in names if m.startswith("cildrive.sim")]
    import cildrive.expert.speed as speed_module  # the one expert module it uses
    tree = ast.parse(Path(speed_module.__file__).read_text())
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                and (n.module or "").startswith("cildrive.sim")]


def test_bad_inputs_and_configs_are_clear_errors() -> None:
    with pytest.raises(ConfigError, match="filter_cutoff_hz"):
        RuntimeConfig(filter_cutoff_hz=-1.0)
    with pytest.raises(ConfigError, match="min_speed_mps"):
        RuntimeConfig(min_speed_mps=10.0)
    with pytest.raises(ConfigError, match="steer_at_floor"):
        RuntimeConfig(steer_at_floor=0.0)
    d = PolicyDriver(Constant(0.0), control_dt_s=0.1)
    wrong = {**obs(1), "image": np.zeros((1, 7, 9, 3), np.uint8)}
    with pytest.raises(ConfigError, match="expects 6x9"):
        d.act(wrong)

    class Broken(Constant):
        def predict(self, images, purposes, speeds_mps):  # type: ignore[no-untyped-def]
            return np.full(images.shape[0], np.nan)

    with pytest.raises(ConfigError, match="finite"):
        PolicyDriver(Broken(0.0), control_dt_s=0.1).act(obs(2))
