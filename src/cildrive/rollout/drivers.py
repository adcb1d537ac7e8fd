"""The one driver factory: every driver the harness runs is built here, by name.

:data:`DRIVERS` maps a name to a factory ``(scene, sim_config, **options) -> Driver`` and
whether the driver looks at the camera. ``evaluate``, ``drive`` and DAgger collection all
call :func:`make_driver`, so a driver gets the same arguments (the vehicle's full lock,
the control period, the runtime config) whichever command runs it.

* ``expert``: :class:`cildrive.expert.driver.ExpertDriver` (privileged state, no camera);
* ``policy``: a learned policy from a predictor, run by
  :class:`cildrive.policy.runtime.PolicyDriver` (camera, purpose, speed only);
* ``dagger``: :class:`LearnerDriven`, the policy steers while the expert labels.

To add a driver, write a factory and register it in :data:`DRIVERS`
(``docs/architecture.md``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cildrive.core.errors import CheckpointError, CildriveError
from cildrive.expert.driver import ExpertConfig, ExpertDriver
from cildrive.navigation.planner import Plan
from cildrive.policy.checkpoint import resolve_checkpoint
from cildrive.policy.predictor import Predictor, load_predictor
from cildrive.policy.runtime import PolicyDriver, RuntimeConfig
from cildrive.rollout.harness import Driver
from cildrive.sim.camera import CameraConfig
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Scene


class LearnerDriven:
    """DAgger's driver: the expert labels every frame, the learned policy steers the car.

    Recording the expert's answer in the states the policy itself reaches (drifted, late
    into a turn, close to an edge) teaches the recoveries that expert-driven data lacks.
    The policy reads the observation only. In a share ``expert_share`` of the episodes
    (drawn from the run's own generator) the expert drives instead.
    """

    def __init__(self, expert: ExpertDriver, learner: PolicyDriver, expert_share: float = 0.0):
        self.expert, self.learner, self.expert_share = expert, learner, float(expert_share)
        self.expert_drives = np.zeros(0, dtype=bool)

    @property
    def config(self) -> RuntimeConfig:
        """The learner's runtime config (what reports record as the driver's config)."""
        return self.learner.config

    def reset(self, slot: int, plan: Plan, rng: np.random.Generator) -> None:
        self.expert.reset(slot, plan, rng)
        self.learner.reset(slot)
        if slot >= self.expert_drives.size:
            self.expert_drives = np.resize(self.expert_drives, slot + 1)
        # a child generator: the expert's own draws from ``rng`` stay as without DAgger
        self.expert_drives[slot] = bool(rng.spawn(1)[0].random() < self.expert_share)

    def act(self, obs: dict[str, np.ndarray], batch: Any) -> np.ndarray:
        return self.expert.act(obs, batch)  # the labels

    def execute(self, obs: dict[str, np.ndarray], labels: np.ndarray) -> np.ndarray:
        driven = np.asarray(self.learner.act(obs), dtype=np.float64)[:, :2]
        mine = self.expert_drives[:len(labels)]
        if mine.size < len(labels):
            mine = np.concatenate([mine, np.zeros(len(labels) - mine.size, dtype=bool)])
        return np.where(mine[:, None], labels, driven)


def _expert(scene: Scene, sim_config: SimConfig, *, expert_config: ExpertConfig | None = None,
            **_: Any) -> ExpertDriver:
    return ExpertDriver(scene, sim_config.vehicle, expert_config or ExpertConfig())


def _policy(scene: Scene, sim_config: SimConfig, *, predictor: Predictor,
            runtime_config: RuntimeConfig | None = None, **_: Any) -> PolicyDriver:
    return PolicyDriver(predictor, runtime_config, control_dt_s=sim_config.control_dt_s,
                        max_steer_wheel_deg=math.degrees(sim_config.vehicle.max_steer_wheel_rad))


def _dagger(scene: Scene, sim_config: SimConfig, *, predictor: Predictor,
            runtime_config: RuntimeConfig | None = None,
            expert_config: ExpertConfig | None = None, expert_share: float = 0.0,
            **_: Any) -> LearnerDriven:
    return LearnerDriven(_expert(scene, sim_config, expert_config=expert_config),
                         _policy(scene, sim_config, predictor=predictor,
                                 runtime_config=runtime_config), expert_share)


@dataclass(frozen=True)
class DriverEntry:
    """A registered driver: its factory, and whether it looks at the camera."""

    factory: Callable[..., Driver]
    renders: bool
    needs_policy: bool


DRIVERS: dict[str, DriverEntry] = {
    "expert": DriverEntry(_expert, renders=False, needs_policy=False),
    "policy": DriverEntry(_policy, renders=True, needs_policy=True),
    "dagger": DriverEntry(_dagger, renders=True, needs_policy=True),
}


def make_driver(name: str, scene: Scene, sim_config: SimConfig, **options: Any) -> Driver:
    """A new driver ``name`` for ``scene``; ``options`` go to its factory (``predictor``,
    ``runtime_config``, ``expert_config``, ``expert_share``)."""
    if name not in DRIVERS:
        raise CildriveError(f"--driver: unknown driver {name!r}; one of {sorted(DRIVERS)}")
    return DRIVERS[name].factory(scene, sim_config, **options)


def resolve_driver(driver: str | None, policy_given: bool) -> str:
    """The name in :data:`DRIVERS` for ``--driver`` and whether a policy was given."""
    if policy_given:
        if driver not in (None, "policy"):
            raise CildriveError(f"--driver {driver} and --checkpoint exclude each other: "
                                f"a checkpoint is driven by the learned policy")
        return "policy"
    name = "expert" if driver is None else driver
    if name not in DRIVERS:
        raise CildriveError(f"--driver: unknown driver {name!r}; one of {sorted(DRIVERS)}")
    if DRIVERS[name].needs_policy:
        raise CildriveError(f"the {name} driver needs --checkpoint")
    return name


def load_policy(checkpoint: str | os.PathLike[str], *, device: str = "cpu",
                decode: str | None = None) -> Predictor:
    """The predictor of a checkpoint file; :class:`CheckpointError` if there is none.

    ``decode`` ("argmax" or "expectation") overrides the checkpoint's ``model.decode``.
    """
    path = resolve_checkpoint(checkpoint)
    if not path.is_file():
        reason = "is a folder, not a checkpoint file" if path.is_dir() else "no such file"
        raise CheckpointError(reason, file=str(path))
    return load_predictor(path, device=device, decode=decode)


def policy_camera(predictor: Predictor, camera: CameraConfig | None = None) -> CameraConfig:
    """``camera`` (default: the default one) at the size the predictor was trained on."""
    h, w = (int(v) for v in predictor.camera_hw)
    return dataclasses.replace(camera or CameraConfig(), width=w, height=h)
