"""Training configs: YAML files loaded into frozen dataclasses, with ``--set`` overrides.

A config has four sections (``model``, ``optim``, ``data``, ``train``), each one of the
dataclasses below (the ``model`` section is :class:`cildrive.policy.config.ModelConfig`).
``paper`` and ``cpu`` ship as package data in ``cildrive/configs/``; ``docs/training.md``
lists every key. :func:`load_config` takes a shipped name or a path, applies overrides
such as ``optim.lr=3e-4`` (the value is read as YAML), and validates: an unknown key, a
wrong type or a value out of range raises :class:`~cildrive.core.errors.ConfigError`
naming the file and the key.
"""

from __future__ import annotations

import enum
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from cildrive.core.checks import in_range, non_negative, positive
from cildrive.core.config import SHIPPED_CONFIG_DIR, load_typed, to_plain
from cildrive.core.config import check as _check
from cildrive.core.config import shipped_configs as _shipped
from cildrive.policy.config import (  # re-exported: a training config's model section
    Branching,
    Decode,
    ModelConfig,
    Precision,
)

__all__ = ["SHIPPED_CONFIG_DIR", "Balance", "Branching", "DataConfig", "Decode", "ModelConfig",
           "OptimConfig", "Precision", "TrainConfig", "TrainLoopConfig", "load_config",
           "shipped_configs", "to_plain"]


class Balance(enum.StrEnum):
    """How training samples are drawn."""

    NONE = "none"  # every frame once per epoch, shuffled
    PURPOSE = "purpose"  # frames weighted so each purpose is drawn equally often
    SQRT = "sqrt"  # purposes drawn in proportion to the square root of their frame counts


@dataclass(frozen=True, kw_only=True)
class OptimConfig:
    lr: float = 1e-5  # Adam's learning rate
    weight_decay: float = 0.0
    batch_size: int = 128  # the global batch (split over DDP processes)
    epochs: int = 30
    schedule: str = "constant"  # "constant" or "cosine" (to 0 over all epochs)
    warmup_steps: int = 0  # linear warm-up of the learning rate
    grad_clip: float | None = None  # max gradient norm, or None
    label_smoothing: float = 0.0
    speed_loss_weight: float = 0.0  # weight of the speed head's L1 loss (speed_head only)
    target_speed_loss_weight: float = 1.0  # of the target-speed L1 loss [per 5 m/s]
    target_speed_yield_weight: float = 10.0  # of a frame where the expert yields, in it

    def __post_init__(self) -> None:
        positive(self.lr, "optim.lr")
        non_negative(self.weight_decay, "optim.weight_decay")
        _check(self.batch_size >= 1, "optim.batch_size", f"must be >= 1, got "
               f"{self.batch_size}")
        _check(self.epochs >= 1, "optim.epochs", f"must be >= 1, got {self.epochs}")
        _check(self.schedule in ("constant", "cosine"), "optim.schedule",
               f"must be 'constant' or 'cosine', got {self.schedule!r}")
        _check(self.warmup_steps >= 0, "optim.warmup_steps", "must be >= 0")
        if self.grad_clip is not None:
            positive(self.grad_clip, "optim.grad_clip")
        in_range(self.label_smoothing, "optim.label_smoothing", low=0, high=1, high_open=True)
        non_negative(self.speed_loss_weight, "optim.speed_loss_weight")
        non_negative(self.target_speed_loss_weight, "optim.target_speed_loss_weight")
        positive(self.target_speed_yield_weight, "optim.target_speed_yield_weight")


@dataclass(frozen=True, kw_only=True)
class DataConfig:
    val_fraction: float = 0.1  # of the episodes (never of frames) held out for validation
    samples_per_epoch: int | None = None  # frames drawn per epoch; None: the training frames
    balance: Balance = Balance.NONE
    augment: bool = False  # brightness/contrast jitter per image (off in the paper)
    colour_jitter: float = 0.0  # with augment: each colour channel's gain in 1 +- this
    max_memory_gb: float = 16.0  # refuse to load more images than this into memory
    # frames in the last crash_window_s seconds before a crash (DAgger data: where the
    # learner failed) are drawn crash_weight times as often; 1: no change
    crash_weight: float = 1.0
    crash_window_s: float = 3.0

    def __post_init__(self) -> None:
        in_range(self.val_fraction, "data.val_fraction", low=0, high=1, high_open=True)
        in_range(self.crash_weight, "data.crash_weight", low=0, low_open=True)
        positive(self.crash_window_s, "data.crash_window_s")
        positive(self.max_memory_gb, "data.max_memory_gb")
        in_range(self.colour_jitter, "data.colour_jitter", low=0, high=1)
        _check(self.samples_per_epoch is None or self.samples_per_epoch >= 1,
               "data.samples_per_epoch", "must be >= 1 or null")


@dataclass(frozen=True, kw_only=True)
class TrainLoopConfig:
    seed: int = 0
    precision: Precision = Precision.AUTO
    device: str = "auto"  # "auto" (cuda if available), "cpu", "cuda", "cuda:1", ...
    threads: int | None = None  # torch intra-op threads on the CPU; None: torch's default
    eval_batch_size: int = 256
    init_from: str | None = None  # start from this checkpoint's weights (same network)

    def __post_init__(self) -> None:
        _check(self.seed >= 0, "train.seed", f"must be >= 0, got {self.seed}")
        _check(self.device == "auto" or self.device == "cpu" or self.device.startswith("cuda"),
               "train.device", f"must be auto, cpu or cuda[:N], got {self.device!r}")
        _check(self.threads is None or self.threads >= 1, "train.threads", "must be >= 1")
        _check(self.eval_batch_size >= 1, "train.eval_batch_size", "must be >= 1")


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    name: str = "custom"
    model: ModelConfig = field(default_factory=ModelConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    data: DataConfig = field(default_factory=DataConfig)
    train: TrainLoopConfig = field(default_factory=TrainLoopConfig)

    def to_dict(self) -> dict[str, Any]:
        return to_plain(self)


def load_config(source: str | os.PathLike[str] | Mapping[str, Any],
                overrides: Sequence[str] = ()) -> TrainConfig:
    """A validated training config from a shipped name, a YAML path or a mapping."""
    return load_typed(TrainConfig, source, overrides, shipped=SHIPPED_CONFIG_DIR)


def shipped_configs() -> list[str]:
    """The names of the training configs that ship with cildrive."""
    return _shipped(SHIPPED_CONFIG_DIR)
