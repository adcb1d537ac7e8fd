"""The closed-loop harness: outcomes of scripted drivers, what on_step sees, seeding and
independence of the batch size."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from cildrive.core.purposes import DrivingPurpose
from cildrive.expert.driver import ExpertDriver
from cildrive.rollout.harness import Driver, EpisodeResult, run_episodes
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import (
    Scene,
)
from cildrive.sim.testing import corridor

SIM = SimConfig(render=False, route_length_m=40.0, timeout_s=12.0)
STEP_KEYS = {"image", "purpose", "speed_mps", "pose", "steer_label_wheel_deg",
             "steer_applied_wheel_deg", "target_speed_mps", "target_speed_label_mps",
             "crashed", "route_deviation", "frame", "time_s", "agent_gap_m", "agents_xy"}


class Scripted:
    """Drives every slot with one behaviour: ``go`` straight, ``stop`` (stands still),
    ``veer`` (full lock left, into the edge); ``mixed`` draws one per episode."""

    def __init__(self, behaviour: str):
        self.behaviour = behaviour
        self.now: dict[int, str] = {}
        self.chosen: list[str] = []

    def reset(self, slot: int, plan, rng: np.random.Generator) -> None:  # type: ignore[no-untyped-def]
        b = self.behaviour
        if b == "mixed":
            b = ("go", "stop", "veer")[int(rng.integers(3))]
        self.now[slot] = b
        self.chosen.append(b)

    def act(self, obs, batch) -> np.ndarray:  # type: ignore[no-untyped-def]
        out = np.zeros((batch.n, 2))
        for i, b in self.now.items():
            out[i] = {"go": (0.0, 5.0), "stop": (0.0, 0.0), "veer": (1.0, 3.0)}[b]
        return out


def run(scene: Scene, driver: Driver, runs: int = 1, batch_size: int = 4, seed: int = 0,
        **kw) -> tuple[list[EpisodeResult], list[tuple[int, dict]]]:  # type: ignore[no-untyped-def]
    rows: list[tuple[int, dict]] = []
    res = run_episodes(scene, driver, runs=runs, seed=seed, sim_config=kw.pop("sim", SIM),
                       batch_size=batch_size, progress=False,
                       on_step=lambda r, s: rows.append((r, s)), **kw)
    return res, rows


# ---------------------------------------------------------------------- outcomes
def test_a_driver_that_finishes() -> None:
    (res,), rows = run(corridor(), Scripted("go"))
    assert res.outcome == "success" and res.crash is None
    assert res.route_completion == 1.0
    assert res.route_length_m == pytest.approx(40.0, abs=0.3)
    assert res.distance_m == pytest.approx(39.0, abs=0.6)  # ends within 1 m of the end
    assert res.mean_abs_lateral_error_m == pytest.approx(0.0, abs=1e-9)
    assert res.min_clearance_m is None  # no obstacles in this scene
    # The road's near end is the closest edge: the rear bumper starts 1.1 m from it.
    assert res.min_edge_clearance_m == pytest.approx(1.1, abs=0.05)
    assert res.steps == len(rows) == res.trajectory.shape[0] == res.purposes.shape[0]
    assert res.duration_s == pytest.approx(0.1 * res.steps)


def test_a_driver_that_crashes_at_a_known_place() -> None:
    (res,), rows = run(corridor(wall_at_m=30.0), Scripted("go"))
    assert res.outcome == "crash"
    assert res.crash["kind"] == "obstacle" and res.crash["obstacle_id"] == "wall"
    assert res.crash["obstacle_kind"] == "wall"
    assert 29.75 <= res.crash["x"] <= 30.25 and abs(res.crash["y"]) < 1.0
    assert res.min_clearance_m == 0.0
    front = res.final_pose[0] + 3.8  # front bumper, 3.8 m ahead of the rear axle
    assert front == pytest.approx(29.75, abs=0.15)
    crashed = [s["crashed"] for _, s in rows]
    assert crashed[-1] and not any(crashed[:-1])  # only the step that ended in the crash
    assert res.route_completion == pytest.approx((res.final_pose[0] - 2.0) / 40.0, abs=0.01)


def test_a_driver_that_times_out() -> None:
    (res,), _ = run(corridor(), Scripted("stop"))
    assert res.outcome == "timeout"
    assert res.duration_s == pytest.approx(12.0)
    assert res.steps == 120 and res.distance_m == 0.0 and res.route_completion == 0.0


def test_a_driver_that_leaves_the_road() -> None:
    (res,), _ = run(corridor(), Scripted("veer"))
    assert res.outcome == "crash" and res.crash["kind"] == "edge"
    assert res.crash["y"] > 2.5  # to the left: positive steering


def test_outcomes_are_counted_right_across_slots() -> None:
    driver = Scripted("mixed")
    res, rows = run(corridor(), driver, runs=11, batch_size=3, seed=4)
    expected = {"go": "success", "stop": "timeout", "veer": "crash"}
    assert Counter(r.outcome for r in res) == Counter(expected[b] for b in driver.chosen)
    assert len(set(Counter(driver.chosen))) == 3  # all three behaviours were drawn
    # Each run's driver generator comes from SeedSequence(seed).spawn(runs)[r]:
    children = np.random.SeedSequence(4).spawn(11)
    for r in res:
        rng = np.random.default_rng(children[r.run_id].spawn(4)[2])
        assert r.outcome == expected[("go", "stop", "veer")[int(rng.integers(3))]]
    assert [r.run_id for r in res] == list(range(11))
    assert sum(r.steps for r in res) == len(rows)


# ---------------------------------------------------------------------- on_step
def test_on_step_sees_what_the_driver_saw_and_what_the_car_did() -> None:
    ended: list[tuple[int, str]] = []
    res, rows = run(corridor(), Scripted("go"), runs=2, batch_size=2,
                    on_episode_end=lambda r, e: ended.append((r, e.outcome)))
    assert sorted(ended) == [(0, "success"), (1, "success")]
    for run_id in (0, 1):
        mine = [s for r, s in rows if r == run_id]
        assert [s["frame"] for s in mine] == list(range(len(mine)))
        assert [s["time_s"] for s in mine] == pytest.approx([0.1 * k for k in range(len(mine))])
        assert np.array_equal(np.array([s["pose"] for s in mine]), res[run_id].trajectory)
    s = rows[0][1]
    assert set(s) == STEP_KEYS
    assert s["image"].dtype == np.uint8 and s["image"].shape == (120, 360, 3)
    assert s["pose"].shape == (3,) and s["speed_mps"] == 0.0
    assert s["steer_label_wheel_deg"] == s["steer_applied_wheel_deg"] == 0.0
    assert s["target_speed_mps"] == 5.0 and s["purpose"] == DrivingPurpose.FOLLOW


# ---------------------------------------------------------------------- determinism
def expert(scene, cfg):  # type: ignore[no-untyped-def]
    return ExpertDriver(scene, cfg.vehicle)


@pytest.mark.slow
def test_same_seed_same_results_whatever_the_batch_size() -> None:
    sim = SimConfig(render=False, route_length_m=45.0, start_lateral_noise_m=0.3,
                    start_yaw_noise_rad=0.05)
    base, _ = run("narrow_track", expert, runs=5, batch_size=5, seed=7, sim=sim)  # type: ignore[arg-type]
    for bs in (1, 2):
        other, _ = run("narrow_track", expert, runs=5, batch_size=bs, seed=7, sim=sim)  # type: ignore[arg-type]
        for a, b in zip(base, other, strict=True):
            assert a.summary() == b.summary()
            assert np.array_equal(a.trajectory, b.trajectory)
            assert np.array_equal(a.steer_label_wheel_deg, b.steer_label_wheel_deg)
            assert np.array_equal(a.purposes, b.purposes)
    other_seed, _ = run("narrow_track", expert, runs=5, batch_size=5, seed=8, sim=sim)  # type: ignore[arg-type]
    assert not np.array_equal(base[0].trajectory[0], other_seed[0].trajectory[0])
    assert {r.start for r in base} != {"start0"}  # starts are drawn, not fixed
    # Through the narrow track's junctions the purpose is not always 'follow'.
    assert any((r.purposes != DrivingPurpose.FOLLOW).any() for r in base)


def test_bad_arguments_and_nothing_to_do() -> None:
    assert run_episodes(corridor(), Scripted("go"), runs=0, seed=0) == []
    with pytest.raises(ValueError):
        run_episodes(corridor(), Scripted("go"), runs=1, seed=0, batch_size=0)


@pytest.mark.slow
def test_a_subset_of_runs_equals_the_same_runs_of_a_full_evaluation() -> None:
    from cildrive.rollout.harness import evaluation_sim_config

    cfg = evaluation_sim_config(render=False, route_length_m=30.0)

    def make(scene, sim):  # type: ignore[no-untyped-def]
        return ExpertDriver(scene, sim.vehicle)

    full = run_episodes("narrow_track", make, runs=5, seed=4, sim_config=cfg, batch_size=2,
                        progress=False)
    part = run_episodes("narrow_track", make, runs=5, seed=4, sim_config=cfg, batch_size=3,
                        progress=False, run_ids=[3, 1])
    assert [r.run_id for r in part] == [1, 3]
    for r in part:
        assert np.array_equal(r.trajectory, full[r.run_id].trajectory)


def test_the_harness_drives_a_steer_only_env() -> None:
    """In steer-only mode the env takes [steer] alone; the harness hands it that layout."""
    from cildrive.expert.driver import ExpertDriver
    from cildrive.rollout.harness import evaluation_sim_config
    from cildrive.sim.config import ActionMode

    cfg = evaluation_sim_config(action_mode=ActionMode.STEER, render=False,
                                route_length_m=30.0)
    results = run_episodes("narrow_track", lambda s, c: ExpertDriver(s, c.vehicle), runs=2,
                           seed=4, sim_config=cfg, batch_size=2, progress=False)
    assert [r.outcome for r in results] == ["success", "success"]
