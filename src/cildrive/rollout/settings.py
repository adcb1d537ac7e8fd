"""The settings of ``cildrive evaluate`` and ``cildrive collect``, as typed configs.

Like training configs (:mod:`cildrive.training.config`), each is a frozen dataclass read
from YAML by the one loader (:func:`cildrive.core.config.load_typed`): ``--config FILE``
and ``--set KEY=VALUE`` on the command line, with one-line errors that name the file and
the key. A file may set any subset; every other key keeps the default shown by
``cildrive evaluate --print-config`` / ``cildrive collect --print-config``. Command-line
flags such as ``--runs`` or ``--route-length`` go over the file.

Sections: ``sim`` (:class:`cildrive.sim.config.SimConfig`, with its ``camera`` and
``vehicle``), ``expert`` (:class:`cildrive.expert.driver.ExpertConfig`), ``purpose``
(:class:`cildrive.navigation.purpose.PurposeConfig`), ``runtime``
(:class:`cildrive.policy.runtime.RuntimeConfig`, the learned policy's filter and speed
rule) and, for collection, ``noise`` (:class:`cildrive.expert.noise.NoiseConfig`, or
null for none).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

from cildrive.core.config import check, load_typed
from cildrive.expert.driver import ExpertConfig
from cildrive.expert.noise import NoiseConfig
from cildrive.navigation.purpose import PurposeConfig
from cildrive.policy.runtime import RuntimeConfig
from cildrive.rollout.harness import evaluation_sim_config
from cildrive.sim.config import SimConfig

T = TypeVar("T")

# Root seeds by purpose (docs/evaluation.md, "Leakage"): collections use seeds below
# 1_000_000, evaluations seeds from there on, so that no default evaluation repeats a
# recorded episode (run r of one seed is the same episode in collect and evaluate).
COLLECTION_SEEDS = range(0, 1_000_000)
EVALUATION_SEEDS = range(1_000_000, 2_000_000)
DEFAULT_EVALUATION_SEED = EVALUATION_SEEDS.start


@dataclass(frozen=True, kw_only=True)
class EvaluationConfig:
    """What ``cildrive evaluate`` runs, besides the driver and the scene."""

    runs: int = 100  # seeded episodes
    seed: int = DEFAULT_EVALUATION_SEED  # root seed of all runs (the evaluation range)
    batch_size: int = 16  # vehicles driven together (does not change results)
    render: bool | None = None  # None: only for drivers that look at the camera
    sim: SimConfig = field(default_factory=evaluation_sim_config)  # perturbed starts
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    purpose: PurposeConfig = field(default_factory=PurposeConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)

    def __post_init__(self) -> None:
        check(self.runs >= 1, "runs", f"must be >= 1, got {self.runs}")
        check(self.seed >= 0, "seed", f"must be >= 0, got {self.seed}")
        check(self.batch_size >= 1, "batch_size", f"must be >= 1, got {self.batch_size}")


@dataclass(frozen=True, kw_only=True)
class CollectionConfig:
    """How ``cildrive collect`` drives and records, besides scenes, episodes and seed."""

    batch_size: int = 8  # vehicles driven together (does not change the file)
    workers: int = 1  # parallel driving processes (does not change the file)
    sim: SimConfig = field(default_factory=evaluation_sim_config)  # camera, starts, route
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    purpose: PurposeConfig = field(default_factory=PurposeConfig)
    noise: NoiseConfig | None = None  # steering-noise injection; None: off (the paper)
    expert_share: float = 0.0  # DAgger: share of episodes the expert drives instead

    def __post_init__(self) -> None:
        check(self.batch_size >= 1, "batch_size", f"must be >= 1, got {self.batch_size}")
        check(self.workers >= 1, "workers", f"must be >= 1, got {self.workers}")
        check(0.0 <= self.expert_share <= 1.0, "expert_share",
              f"must be in [0, 1], got {self.expert_share}")


def load_settings(cls: type[T], source: str | os.PathLike[str] | Mapping[str, Any] | None,
                  overrides: Sequence[str] = ()) -> T:
    """An :class:`EvaluationConfig` or :class:`CollectionConfig` from a YAML file (or None
    for the defaults) and ``KEY=VALUE`` overrides; the file's keys go over the defaults."""
    return load_typed(cls, source, overrides, defaults=cls())
