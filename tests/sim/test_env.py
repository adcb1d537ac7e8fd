"""The Gymnasium env and the batched vector env."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import cildrive  # noqa: F401  (registers the envs)
from cildrive.core.errors import ConfigError
from cildrive.sim.controllers import tracking_actions
from cildrive.sim.env import CILDriveEnv
from cildrive.sim.generator import generate_scene
from cildrive.sim.scene_io import dump_scene
from cildrive.sim.testing import corridor
from cildrive.sim.vector_env import CILDriveVectorEnv

SMALL = {"camera": {"width": 96, "height": 32}}


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["cildrive/NarrowTrack-v0", "cildrive/ParkingLot-v0"])
def test_check_env_builtin(env_id: str) -> None:
    env = gym.make(env_id, config=SMALL)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.slow
def test_check_env_generated_scene_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = dump_scene(generate_scene("parking_lot", 3), tmp_path / "lot.yaml")
    env = gym.make("cildrive/Scene-v0", scene=str(path), config=SMALL)
    check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=1)
    assert info["route_length_m"] > 0
    env.close()


def test_observation_at_paper_resolution() -> None:
    env = gym.make("cildrive/ParkingLot-v0")
    obs, info = env.reset(seed=0)
    assert obs["image"].shape == (120, 360, 3)
    assert obs["image"].dtype == np.uint8
    assert obs["image"].std() > 5.0  # a real picture, not a blank
    assert obs["speed"].shape == (1,) and obs["speed"].dtype == np.float32
    assert obs["purpose"] == 0
    assert set(info) >= {"pose", "crash", "progress_m", "route_completion", "outcome"}
    env.close()


def rollout(env: CILDriveEnv, seed: int, steps: int) -> tuple[list[np.ndarray], np.ndarray]:
    obs, _ = env.reset(seed=seed)
    frames, poses = [obs["image"]], []
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(np.array([0.05, 3.0], dtype=np.float32))
        frames.append(obs["image"])
        poses.append(info["pose"])
        if term or trunc:
            break
    return frames, np.array(poses)


@pytest.mark.slow
def test_same_seed_same_frames_and_states() -> None:
    a = CILDriveEnv("parking_lot", config=SMALL)
    b = CILDriveEnv("parking_lot", config=SMALL)
    fa, pa = rollout(a, 11, 15)
    fb, pb = rollout(b, 11, 15)
    assert len(fa) == len(fb)
    assert all(np.array_equal(x, y) for x, y in zip(fa, fb, strict=True))
    assert np.array_equal(pa, pb)
    fc, _ = rollout(a, 12, 15)  # another seed: another start or route
    a.close(), b.close()
    assert not all(np.array_equal(x, y) for x, y in zip(fa, fc, strict=False))


def test_crash_into_wall_is_reported_with_what_and_where() -> None:
    env = CILDriveEnv(corridor(wall_at_m=20.0), config={**SMALL, "render": False})
    env.reset(seed=0)
    for _ in range(200):
        _, reward, term, trunc, info = env.step(np.array([0.0, 5.0], dtype=np.float32))
        if term or trunc:
            break
    assert term and not trunc
    assert info["outcome"] == "crash"
    crash = info["crash"]
    assert crash["kind"] == "obstacle" and crash["obstacle_id"] == "wall"
    # The front bumper (3.8 m ahead of the rear axle) meets the wall's face at x = 19.75.
    assert crash["x"] == pytest.approx(19.75, abs=0.3)
    assert info["pose"][0] + 4.7 - 0.9 == pytest.approx(19.75, abs=0.15)
    assert reward < 0


def test_route_end_and_timeout() -> None:
    env = CILDriveEnv(corridor(), config={**SMALL, "render": False, "route_length_m": 30.0})
    env.reset(seed=0)
    for _ in range(300):
        *_, term, trunc, info = env.step(np.array([0.0, 5.0], dtype=np.float32))
        if term or trunc:
            break
    assert term and info["outcome"] == "success"
    assert info["route_completion"] == pytest.approx(1.0, abs=0.05)
    env = CILDriveEnv(corridor(), config={**SMALL, "render": False, "timeout_s": 2.0})
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        *_, term, trunc, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
        if term or trunc:
            break
    assert trunc and not term and info["outcome"] == "timeout" and steps == 20


def test_off_the_edge_is_a_crash() -> None:
    env = CILDriveEnv(corridor(), config={**SMALL, "render": False})
    env.reset(seed=0)
    for _ in range(100):
        *_, term, _, info = env.step(np.array([0.6, 4.0], dtype=np.float32))
        if term:
            break
    assert info["crash"]["kind"] == "edge"
    assert info["crash"]["y"] > 2.5  # it left to the left (positive steering)


@pytest.mark.slow
def test_vector_env_matches_single_envs() -> None:
    n = 3
    venv = CILDriveVectorEnv(num_envs=n, scene="narrow_track", config=SMALL)
    singles = [CILDriveEnv("narrow_track", config=SMALL) for _ in range(n)]
    vobs, _ = venv.reset(seed=100)
    sobs = [e.reset(seed=100 + i)[0] for i, e in enumerate(singles)]
    for i in range(n):
        assert np.array_equal(vobs["image"][i], sobs[i]["image"])
    for _ in range(10):
        actions = tracking_actions(venv)
        vobs, vrew, *_ = venv.step(actions)
        for i, e in enumerate(singles):
            o, r, *_ = e.step(actions[i].astype(np.float32))
            assert np.array_equal(vobs["image"][i], o["image"])
            assert vrew[i] == pytest.approx(r)
    assert venv.observation_space.contains(vobs)
    venv.close()
    for e in singles:
        e.close()


def test_vector_env_autoresets_next_step() -> None:
    venv = CILDriveVectorEnv(num_envs=2, scene=corridor(wall_at_m=15.0),
                             config={**SMALL, "render": False})
    venv.reset(seed=0)
    done_at = None
    for t in range(200):
        _, _, term, _, infos = venv.step(np.array([[0.0, 5.0], [0.0, 0.0]]))
        if term[0]:
            done_at = t
            assert infos["_crash"][0] and not infos["_crash"][1]
            break
    assert done_at is not None
    _, rew, term, _, infos = venv.step(np.array([[0.0, 5.0], [0.0, 0.0]]))
    assert rew[0] == 0.0 and not term[0]  # the reset step
    assert infos["outcome"][0] == "running" and infos["progress_m"][0] < 1.0
    venv.close()


def test_make_vec_uses_native_batching() -> None:
    venv = gym.make_vec("cildrive/NarrowTrack-v0", num_envs=2,
                        vectorization_mode="vector_entry_point", config=SMALL)
    assert isinstance(venv.unwrapped, CILDriveVectorEnv)
    obs, _ = venv.reset(seed=0)
    assert obs["image"].shape == (2, 32, 96, 3)
    venv.close()


def test_bad_config_keys_are_clear() -> None:
    with pytest.raises(ConfigError, match="unknown key"):
        CILDriveEnv("parking_lot", config={"cameraa": {}})
    with pytest.raises(ConfigError, match="whole multiple"):
        CILDriveEnv("parking_lot", config={"control_dt_s": 0.05, "physics_dt_s": 0.03})
    with pytest.raises(ConfigError, match="action_mode"):
        CILDriveEnv("parking_lot", config={"action_mode": "throttle"})


def test_steer_only_action_mode_holds_cruise_speed() -> None:
    env = CILDriveEnv(corridor(length_m=200.0), config={**SMALL, "render": False,
                                                      "action_mode": "steer"})
    assert env.action_space.shape == (1,)
    env.reset(seed=0)
    for _ in range(80):
        *_, info = env.step(np.array([0.0], dtype=np.float32))
    assert info["speed_mps"] == pytest.approx(15.0 / 3.6, abs=0.1)
    assert math.isfinite(info["lateral_error_m"])


# ------------------------------------------------------------------------- strictness
@pytest.mark.parametrize("action", [
    [0.1, 3.0, 0.0],                  # three numbers where two are expected
    np.zeros((2, 2), dtype=np.float32),
    np.array([[0.1, 3.0]]),           # a batch of one is not one action
    0.1,
    "left",
])
def test_an_action_of_the_wrong_shape_raises(action: object) -> None:
    env = CILDriveEnv(corridor(), config={**SMALL, "render": False})
    env.reset(seed=0)
    with pytest.raises(gym.error.InvalidAction, match=r"expected \(2,\)"):
        env.step(action)  # type: ignore[arg-type]
    *_, info = env.step([0.1, 3.0])  # a list of two floats is fine, and nothing was driven
    assert info["time_s"] == pytest.approx(env.config.control_dt_s)
    env.close()


def test_steer_only_takes_one_number_and_refuses_two() -> None:
    env = CILDriveEnv(corridor(), config={**SMALL, "render": False, "action_mode": "steer"})
    env.reset(seed=0)
    env.step(np.array([0.0], dtype=np.float32))
    env.step([0.0])
    with pytest.raises(gym.error.InvalidAction, match=r"shape \(2,\), expected \(1,\)"):
        env.step(np.array([0.0, 5.0], dtype=np.float32))
    env.close()


def test_vector_env_refuses_actions_of_the_wrong_shape() -> None:
    venv = CILDriveVectorEnv(num_envs=2, scene=corridor(), config={**SMALL, "render": False})
    venv.reset(seed=0)
    for bad in (np.zeros(4), np.zeros((2, 3)), np.zeros((1, 2)), np.zeros((4, 1))):
        with pytest.raises(gym.error.InvalidAction, match=r"expected \(2, 2\)"):
            venv.step(bad)
    venv.step([[0.0, 5.0], [0.0, 0.0]])
    venv.close()


@pytest.mark.parametrize("ending", ["crash", "timeout"])
def test_step_after_the_episode_ended_needs_reset(ending: str) -> None:
    cfg = {**SMALL, "render": False, **({"timeout_s": 1.0} if ending == "timeout" else {})}
    env = CILDriveEnv(corridor(wall_at_m=10.0), config=cfg)
    with pytest.raises(gym.error.ResetNeeded):
        env.step([0.0, 5.0])  # before the first reset
    env.reset(seed=0)
    for _ in range(200):
        *_, term, trunc, info = env.step([0.0, 5.0])
        if term or trunc:
            break
    assert info["outcome"] == ending
    with pytest.raises(gym.error.ResetNeeded):
        env.step([0.0, 5.0])
    env.reset(seed=0)
    *_, term, trunc, info = env.step([0.0, 5.0])
    assert info["outcome"] == "running" and not (term or trunc)
    env.close()


def test_vector_env_step_before_reset_needs_reset() -> None:
    venv = CILDriveVectorEnv(num_envs=2, scene=corridor(), config={**SMALL, "render": False})
    with pytest.raises(gym.error.ResetNeeded):
        venv.step(np.zeros((2, 2)))
    venv.close()


def test_vector_env_without_autoreset_keeps_ended_slots_frozen() -> None:
    """The harness's way: a slot that ended is stepped (frozen) until reset_mask resets it."""
    venv = CILDriveVectorEnv(num_envs=2, scene=corridor(wall_at_m=10.0),
                             config={**SMALL, "render": False},
                             autoreset_mode=AutoresetMode.DISABLED)
    venv.reset(seed=0)
    actions = np.array([[0.0, 5.0], [0.0, 0.0]])
    for _ in range(200):
        _, _, term, _, infos = venv.step(actions)
        if term[0]:
            break
    assert term[0]
    pose = infos["pose"][0].copy()
    _, rew, term, _, infos = venv.step(actions)
    assert rew[0] == 0.0 and not term[0] and np.array_equal(infos["pose"][0], pose)
    assert infos["outcome"][0] == "crash"
    venv.reset(options={"reset_mask": np.array([True, False])})
    assert venv.running().all()
    venv.close()
