"""The expert passes a slow, stopped or oncoming agent where there is room, and follows or
waits where there is none."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from cildrive.core.errors import ConfigError
from cildrive.expert.driver import ExpertConfig, ExpertDriver
from cildrive.expert.passing import PassConfig
from cildrive.rollout.harness import EpisodeResult, evaluation_sim_config, run_episodes
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Agent, AgentKind, Scene
from cildrive.sim.testing import corridor


def _car(path: tuple[tuple[float, float], ...], speed_mps: float,
         start_after_s: float = 0.0) -> Agent:
    return Agent(id="car", kind=AgentKind.CAR, path=path, speeds_mps=(speed_mps,),
                 length_m=4.4, width_m=1.8, height_m=1.5, colour=(0.7, 0.1, 0.1),
                 start_after_s=start_after_s)


def _drive(width_m: float, car: Agent, expert: ExpertConfig | None = None,
           timeout_s: float = 40.0) -> tuple[EpisodeResult, list[dict[str, Any]]]:
    scene = dataclasses.replace(corridor(length_m=90.0, width_m=width_m), agents=(car,))
    cfg = dataclasses.replace(evaluation_sim_config(render=False), route_length_m=60.0,
                              timeout_s=timeout_s)
    steps: list[dict[str, Any]] = []
    [result] = run_episodes(scene, lambda sc, c: ExpertDriver(sc, c.vehicle, expert),
                            runs=1, seed=0, sim_config=cfg, progress=False,
                            on_step=lambda r, st: steps.append(st))
    return result, steps


SLOW_AHEAD = _car(((20.0, 0.0), (89.0, 0.0)), 1.5)


def test_a_slow_car_ahead_is_passed_where_the_road_has_room() -> None:
    result, steps = _drive(10.0, SLOW_AHEAD)
    assert result.outcome == "success", result.crash
    assert min(s["agent_gap_m"] for s in steps) > 0.4  # the avoidance margin, less a bit
    assert max(abs(s["pose"][1]) for s in steps) > 2.0  # it went round the car
    # past it at cruise: behind it, the car would not reach the goal before ~33 s
    assert result.duration_s < 22.0


def test_a_slow_car_ahead_is_followed_where_the_road_has_no_room() -> None:
    result, steps = _drive(6.0, SLOW_AHEAD)  # 6 m: no way past with the full margins
    assert result.outcome == "success", result.crash
    assert result.duration_s > 30.0
    assert max(abs(s["pose"][1]) for s in steps) < 0.3  # it stayed behind, on its path
    assert min(s["agent_gap_m"] for s in steps) > 0.5


def test_without_passing_the_expert_follows_even_where_there_is_room() -> None:
    result, _ = _drive(10.0, SLOW_AHEAD, ExpertConfig(passing=None))
    assert result.outcome == "success", result.crash
    assert result.duration_s > 30.0


def test_a_stopped_car_is_passed_where_there_is_room_and_waited_for_where_not() -> None:
    parked = _car(((30.0, 0.0), (31.0, 0.0)), 1.0, start_after_s=1000.0)  # never starts
    passed, steps = _drive(10.0, parked)
    assert passed.outcome == "success", passed.crash
    assert min(s["agent_gap_m"] for s in steps) > 0.4
    waited, steps = _drive(6.0, parked, timeout_s=25.0)
    assert waited.outcome == "timeout"  # it waited behind, and did not push past
    assert min(s["agent_gap_m"] for s in steps) > 1.0


def test_an_oncoming_car_is_made_way_for_where_a_car_that_only_waits_is_hit() -> None:
    # 8 m road; the other car keeps to its own right (the ego car's left), 1.4 m off centre
    oncoming = _car(((88.0, 1.4), (5.0, 1.4)), 2.0)
    made_way, steps = _drive(8.0, oncoming)
    assert made_way.outcome == "success", made_way.crash
    assert min(s["agent_gap_m"] for s in steps) > 0.3
    assert min(s["pose"][1] for s in steps) < -0.5  # it kept to its own right
    waited, _ = _drive(8.0, oncoming, ExpertConfig(passing=None))
    assert waited.outcome == "crash" and (waited.crash or {}).get("kind") == "agent"


def test_a_crossing_pedestrian_is_never_a_pass() -> None:
    walker = Agent(id="ped", kind=AgentKind.PEDESTRIAN, path=((30.0, -6.0), (30.0, 6.0)),
                   speeds_mps=(1.3,), length_m=0.45, width_m=0.6, height_m=1.75,
                   colour=(0.1, 0.2, 0.6), start_within_m=16.0)
    scene = dataclasses.replace(corridor(length_m=90.0, width_m=10.0), agents=(walker,))
    cfg = dataclasses.replace(evaluation_sim_config(render=False), route_length_m=60.0)
    seen: list[tuple[str, ...]] = []
    speeds: list[float] = []

    drivers: list[ExpertDriver] = []

    def make(sc: Scene, c: SimConfig) -> ExpertDriver:
        drivers.append(ExpertDriver(sc, c.vehicle))
        return drivers[-1]

    def watch(r: int, st: dict[str, Any]) -> None:
        speeds.append(st["speed_mps"])
        passing = drivers[-1].passing
        assert passing is not None
        seen.append(passing.last_candidates.get(0, ()))

    [result] = run_episodes(scene, make, runs=1, seed=0, sim_config=cfg, progress=False,
                            on_step=watch)
    assert result.outcome == "success", result.crash
    assert min(speeds[40:]) < 0.1  # it stopped for the walker
    assert not any("ped" in c for c in seen[40:] if c)  # and never planned to pass it


@pytest.mark.parametrize(("key", "value"), [("min_margin_scale", 1.5), ("horizon_s", 0.0),
                                            ("slow_below_mps", -1.0)])
def test_bad_pass_settings_name_their_key(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=rf"expert\.passing\.{key}"):
        PassConfig(**{key: value})


def test_pass_settings_come_from_plain_values() -> None:
    cfg = ExpertConfig.from_dict({"passing": {"slow_below_mps": 1.0}})
    assert cfg.passing == PassConfig(slow_below_mps=1.0)
    assert ExpertConfig.from_dict({"passing": None}).passing is None
