"""A natively batched Gymnasium vector env: N vehicles stepped as arrays, N cameras
rendered together in one OpenGL context and one framebuffer (not N processes).

Observations, actions, rewards and flags are stacked along the first axis, as for any
Gymnasium vector env. Autoreset follows Gymnasium's default ``next-step`` mode: the step
after a sub-env ends resets it and returns its first observation (reward 0, not done).
With ``autoreset_mode="disabled"``, ended sub-envs stay frozen until
``reset(options={"reset_mask": mask})``. Actions must have the shape of ``action_space``,
(N, A), else :class:`gymnasium.error.InvalidAction`; ``step`` before the first ``reset``
raises :class:`gymnasium.error.ResetNeeded`.

``infos`` holds arrays over the sub-envs (``pose`` (N, 3), ``speed_mps``,
``progress_m``, ``route_completion``, ``lateral_error_m``, ``time_s``, ``outcome``,
``crashed``, ``start``, ``purpose``) and ``crash``: an object array of crash dicts, set
where ``_crash`` is true.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cildrive.core.outcomes import Outcome
from cildrive.sim.batch import DriveBatch
from cildrive.sim.config import SimConfig
from cildrive.sim.env import (
    SceneSource,
    action_space,
    as_action,
    make_config,
    observation_space,
    resolve_scene,
)


class CILDriveVectorEnv(VectorEnv):
    """``num_envs`` vehicles in one scene, batched natively."""

    # gymnasium declares metadata an instance attribute, so it cannot be a ClassVar here
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 8,
        scene: SceneSource = "parking_lot",
        config: SimConfig | dict[str, Any] | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        self.num_envs = int(num_envs)
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED):
            raise ValueError(f"autoreset_mode must be next-step or disabled, got {mode}")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.scene = resolve_scene(scene)
        self.config = make_config(config, **overrides)
        self.batch = DriveBatch(self.scene, self.num_envs, self.config)
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = action_space(self.config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs = [np.random.default_rng() for _ in range(self.num_envs)]
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._started = False  # reset() was called

    # ---------------------------------------------------------------------------------
    def _obs(self) -> dict[str, np.ndarray]:
        b = self.batch
        return {
            "image": b.render().copy(),
            "speed": b.vehicles.speed_mps.astype(np.float32)[:, None].clip(
                0.0, self.config.vehicle.max_speed_mps),
            "purpose": b.purpose.copy(),
        }

    def _infos(self) -> dict[str, Any]:
        rows = [self.batch.info(i) for i in range(self.num_envs)]
        out: dict[str, Any] = {}
        for key in rows[0]:
            if key == "crash":
                continue
            out[key] = np.array([r[key] for r in rows])
            out[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        crash = np.empty(self.num_envs, dtype=object)
        crash[:] = [r["crash"] for r in rows]
        out["crash"] = crash
        out["_crash"] = np.array([r["crash"] is not None for r in rows])
        return out

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset all sub-envs, or those in ``options["reset_mask"]``.

        ``seed``: an int seeds sub-env i with ``seed + i``; a list gives each its own.
        Per-env options go in ``options["envs"]``, a list of dicts (see DriveBatch.reset).
        """
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        per_env = options.pop("envs", None) or [None] * self.num_envs
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else seed
            if len(seeds) != self.num_envs:
                raise ValueError(f"got {len(seeds)} seeds for {self.num_envs} envs")
            for i, s in enumerate(seeds):
                if mask[i] and s is not None:
                    self._rngs[i] = np.random.default_rng(s)
        idx = [int(i) for i in np.flatnonzero(mask)]
        self.batch.reset(idx, [self._rngs[i] for i in idx],
                         [{**options, **(per_env[i] or {})} for i in idx])
        self._needs_reset[idx] = False
        self._started = True
        return self._obs(), self._infos()

    def step(self, actions: np.ndarray) -> tuple[
        dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]
    ]:
        if not self._started:
            raise ResetNeeded("step() needs reset() first")
        actions = as_action(actions, self.action_space, self.config, batched=True)
        resetting = self._needs_reset.copy()
        if resetting.any():
            idx = [int(i) for i in np.flatnonzero(resetting)]
            self.batch.reset(idx, [self._rngs[i] for i in idx])
        res = self.batch.step(actions, active=~resetting)
        reward = np.where(resetting, 0.0, res.reward)
        terminated = res.terminated & ~resetting
        truncated = res.truncated & ~resetting
        if self.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP:
            self._needs_reset = terminated | truncated
        return self._obs(), reward, terminated, truncated, self._infos()

    def running(self) -> np.ndarray:
        """Which sub-envs are in an episode that has not ended."""
        return self.batch.outcome == Outcome.RUNNING

    # gymnasium types a vector env's frames as a tuple; this one returns them stacked in
    # one (N, H, W, 3) array, as it always has (changing that would break callers)
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode == "rgb_array":
            return self.batch.images.copy()
        return None

    def close_extras(self, **kwargs: Any) -> None:
        self.batch.close()
