"""The Gymnasium environment: one vehicle, its front camera, a route through a scene.

Observation (a dict):
    ``image``   uint8 (H, W, 3), the front camera, row 0 at the top
    ``speed``   float32 (1,), the vehicle's speed [m/s]
    ``purpose`` int in 0..3, the driving purpose (:class:`cildrive.core.purposes.DrivingPurpose`);
                ``follow`` unless a purpose provider is set (``env.unwrapped.batch``)
Action (float32):
    ``[steer]`` or ``[steer, target_speed_mps]`` (``SimConfig.action_mode``); ``steer`` in
    -1 .. 1 is full lock either way at the steering wheel (-540 .. 540 degrees,
    :data:`cildrive.core.units.FULL_LOCK_WHEEL_DEG`), positive to the left.
An action of another shape (three numbers, a (2, 2) array) raises
:class:`gymnasium.error.InvalidAction`; nothing is reshaped. Values beyond the bounds are
clipped to them.
Reward: metres of route progress in the step, minus ``crash_penalty`` on a crash.
Terminated: a crash or the end of the route; truncated: the timeout. ``step`` before the
first ``reset`` or after the episode ended raises :class:`gymnasium.error.ResetNeeded`.
``info``: pose [x, y, yaw], speed, progress, route completion, lateral error, outcome,
crash details (what was hit, where), start id, purpose.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import InvalidAction, ResetNeeded

from cildrive.core.config import build, to_plain
from cildrive.core.purposes import DrivingPurpose
from cildrive.sim.batch import DriveBatch
from cildrive.sim.config import ActionMode, SimConfig
from cildrive.sim.scene import Scene
from cildrive.sim.scene_io import load_scene

SceneSource = str | os.PathLike[str] | Scene


def resolve_scene(scene: SceneSource) -> Scene:
    """A Scene object, a built-in scene name, or a scene file path -> a Scene to drive in
    (a file without start poses is refused, naming the file)."""
    if isinstance(scene, Scene):
        return scene
    return load_scene(scene, need_starts=True)


def make_config(config: SimConfig | dict[str, Any] | None = None, **overrides: Any) -> SimConfig:
    """A SimConfig from a config, a dict of its fields (nested dicts for camera and
    vehicle allowed: they change only the keys they name), and keyword overrides on top;
    built by the typed config loader, so a bad key or value is one ConfigError."""
    base = config if isinstance(config, SimConfig) else SimConfig()
    values = dict(config) if isinstance(config, dict) else {}
    values.update(overrides)
    raw = to_plain(base)
    for key, value in values.items():
        if isinstance(value, dict) and isinstance(raw.get(key), dict):
            raw[key] = {**raw[key], **value}
        else:
            raw[key] = value
    return build(SimConfig, raw, "sim.")


def observation_space(config: SimConfig) -> spaces.Dict:
    cam = config.camera
    return spaces.Dict(
        {
            "image": spaces.Box(0, 255, (cam.height, cam.width, 3), dtype=np.uint8),
            "speed": spaces.Box(0.0, config.vehicle.max_speed_mps, (1,), dtype=np.float32),
            "purpose": spaces.Discrete(len(DrivingPurpose)),
        }
    )


def action_space(config: SimConfig) -> spaces.Box:
    if config.action_mode is ActionMode.STEER:
        return spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
    return spaces.Box(
        np.array([-1.0, 0.0], dtype=np.float32),
        np.array([1.0, config.vehicle.max_speed_mps], dtype=np.float32),
        dtype=np.float32,
    )


def as_action(action: Any, space: spaces.Space[Any], config: SimConfig, *,
              batched: bool = False) -> np.ndarray:
    """``action`` as float64 of exactly ``space``'s shape (a list of numbers will do), or
    InvalidAction: a silent reshape would hide a policy that emits the wrong layout."""
    layout = ("[steer]" if config.action_mode is ActionMode.STEER
              else "[steer, target_speed_mps]") + (" per sub-env" if batched else "")
    expected = f"{space.shape}: {layout} (sim.action_mode={config.action_mode.value})"
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidAction(f"action is not numbers ({str(action)[:80]!r}), expected "
                            f"{expected}") from None
    if a.shape != space.shape:
        raise InvalidAction(f"action has shape {a.shape}, expected {expected}")
    return a


class CILDriveEnv(gym.Env[dict[str, Any], np.ndarray]):
    """One vehicle in a scene of the embedded simulator (see the module docstring)."""

    # gymnasium declares metadata an instance attribute, so it cannot be a ClassVar here
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        scene: SceneSource = "parking_lot",
        config: SimConfig | dict[str, Any] | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.scene = resolve_scene(scene)
        self.config = make_config(config, **overrides)
        self.batch = DriveBatch(self.scene, 1, self.config)
        self.observation_space = observation_space(self.config)
        self.action_space = action_space(self.config)
        self._needs_reset = True  # before the first reset and after an episode's end

    def _obs(self) -> dict[str, Any]:
        b = self.batch
        return {
            "image": b.render()[0].copy(),
            "speed": np.array([b.vehicles.speed_mps[0]], dtype=np.float32).clip(
                0.0, self.config.vehicle.max_speed_mps),
            "purpose": int(b.purpose[0]),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        self.batch.reset([0], [self.np_random], [options])
        self._needs_reset = False
        return self._obs(), self.batch.info(0)

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise ResetNeeded("step() needs reset() first: before the first episode and "
                              "after an episode terminated or was truncated")
        res = self.batch.step(as_action(action, self.action_space, self.config)[None])
        terminated, truncated = bool(res.terminated[0]), bool(res.truncated[0])
        self._needs_reset = terminated or truncated
        return (self._obs(), float(res.reward[0]), terminated, truncated, self.batch.info(0))

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.batch.images[0].copy()
        return None

    def close(self) -> None:
        self.batch.close()
