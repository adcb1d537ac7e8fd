"""Training configs: YAML files loaded into frozen dataclasses, with ``--set`` overrides.

A config has four sections (``model``, ``optim``, ``data``, ``train``), each one of the
dataclasses below; ``configs/paper.yaml`` and ``configs/cpu.yaml`` ship with cildrive
(``docs/training.md`` lists every key). :func:`load_config` takes a shipped name or a
path, applies overrides such as ``optim.lr=3e-4`` (the value is read as YAML), and
validates: an unknown key, a wrong type or a value out of range raises
:class:`~cildrive.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cildrive.errors import ConfigError

CONFIG_DIR = Path(__file__).resolve().parent / "configs"


class Branching(enum.StrEnum):
    """How the network is split by driving purpose."""

    HEADS = "heads"  # one shared backbone, one dropout + linear head per purpose
    NETWORKS = "networks"  # four separate networks, the paper's F_d taken literally


class Decode(enum.StrEnum):
    """How a steering class distribution becomes one steering angle."""

    ARGMAX = "argmax"  # the centre of the most probable class (the paper)
    EXPECTATION = "expectation"  # the probability-weighted mean of the class centres


class Precision(enum.StrEnum):
    AUTO = "auto"  # bf16 autocast where the CPU (AVX512-BF16 / AMX) or GPU has it, else fp32
    BF16 = "bf16"
    FP32 = "fp32"


class Balance(enum.StrEnum):
    """How training samples are drawn."""

    NONE = "none"  # every frame once per epoch, shuffled
    PURPOSE = "purpose"  # frames weighted so each purpose is drawn equally often
    SQRT = "sqrt"  # purposes drawn in proportion to the square root of their frame counts


def _check(cond: bool, key: str, reason: str) -> None:
    if not cond:
        raise ConfigError(f"{key}: {reason}")


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    backbone: str = "inception_resnet_v2"  # a timm model name, built without weights
    pretrained_path: str | None = None  # a local weights file for the backbone (never a hub)
    branching: Branching = Branching.HEADS
    input_height: int = 120  # [px] the image the network sees (the camera is resized)
    input_width: int = 360  # [px]
    dropout: float = 0.5
    num_classes: int = 30  # steering classes over the steering-wheel range
    max_steer_wheel_deg: float = 540.0  # [deg] the range is +-this
    decode: Decode = Decode.ARGMAX
    speed_input: bool = False  # CILRS: the measured speed joins the image features
    speed_head: bool = False  # CILRS: a head predicts the speed from the image features

    def __post_init__(self) -> None:
        _check(bool(self.backbone), "model.backbone", "must name a timm model")
        _check(self.input_height >= 16 and self.input_width >= 16, "model.input_height",
               f"input must be at least 16 x 16 px, got {self.input_height} x "
               f"{self.input_width}")
        _check(0.0 <= self.dropout < 1.0, "model.dropout", f"must be in [0, 1), got "
               f"{self.dropout}")
        _check(self.num_classes >= 2, "model.num_classes", f"must be >= 2, got "
               f"{self.num_classes}")
        _check(self.max_steer_wheel_deg > 0, "model.max_steer_wheel_deg", "must be > 0")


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

    def __post_init__(self) -> None:
        _check(self.lr > 0, "optim.lr", f"must be > 0, got {self.lr}")
        _check(self.weight_decay >= 0, "optim.weight_decay", "must be >= 0")
        _check(self.batch_size >= 1, "optim.batch_size", f"must be >= 1, got "
               f"{self.batch_size}")
        _check(self.epochs >= 1, "optim.epochs", f"must be >= 1, got {self.epochs}")
        _check(self.schedule in ("constant", "cosine"), "optim.schedule",
               f"must be 'constant' or 'cosine', got {self.schedule!r}")
        _check(self.warmup_steps >= 0, "optim.warmup_steps", "must be >= 0")
        _check(self.grad_clip is None or self.grad_clip > 0, "optim.grad_clip",
               "must be > 0 or null")
        _check(0.0 <= self.label_smoothing < 1.0, "optim.label_smoothing", "must be in [0, 1)")
        _check(self.speed_loss_weight >= 0, "optim.speed_loss_weight", "must be >= 0")


@dataclass(frozen=True, kw_only=True)
class DataConfig:
    val_fraction: float = 0.1  # of the episodes (never of frames) held out for validation
    samples_per_epoch: int | None = None  # frames drawn per epoch; None: the training frames
    balance: Balance = Balance.NONE
    augment: bool = False  # brightness/contrast jitter and small shifts (off in the paper)
    max_memory_gb: float = 16.0  # refuse to load more images than this into memory

    def __post_init__(self) -> None:
        _check(0.0 <= self.val_fraction < 1.0, "data.val_fraction", "must be in [0, 1)")
        _check(self.max_memory_gb > 0, "data.max_memory_gb", "must be > 0")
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


def to_plain(value: Any) -> Any:
    """A config as plain YAML/JSON values (enums as their strings)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    return value


# ------------------------------------------------------------------------------ loading
def shipped_configs() -> list[str]:
    """The names of the configs that ship with cildrive."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))


def load_config(source: str | os.PathLike[str] | Mapping[str, Any],
                overrides: Sequence[str] = ()) -> TrainConfig:
    """A validated config from a shipped name, a YAML path or a mapping, plus overrides."""
    if isinstance(source, Mapping):
        raw, file = dict(source), "<config>"
    else:
        path = Path(source)
        if not path.suffix and not path.exists():
            path = CONFIG_DIR / f"{source}.yaml"
            if not path.exists():
                raise ConfigError(f"--config: no config named {str(source)!r}; shipped: "
                                  f"{', '.join(shipped_configs())}, or give a YAML path")
        file = str(path)
        try:
            raw = yaml.safe_load(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"{file}: cannot read: {exc.strerror or exc}") from None
        except yaml.YAMLError as exc:
            raise ConfigError(f"{file}: not valid YAML: {exc}") from None
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise ConfigError(f"{file}: the top level must be a mapping")
    for item in overrides:
        _apply_override(raw, item)
    try:
        return _build(TrainConfig, raw, "")
    except ConfigError as exc:
        raise ConfigError(f"{file}: {exc}") from None


def _apply_override(raw: dict[str, Any], item: str) -> None:
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. optim.lr=3e-4")
    try:
        value = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        value = text
    node = raw
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {item!r}: {part} is not a section")
    node[parts[-1]] = value


def _build(cls: type, raw: Any, prefix: str) -> Any:
    where = prefix.rstrip(".") or "config"
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{where}: must be a mapping, got {type(raw).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - names)
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}: unknown key; {where} takes "
                          f"{', '.join(sorted(names))}")
    values = {name: _coerce(hints[name], raw[name], f"{prefix}{name}") for name in raw}
    return cls(**values)


def _coerce(hint: Any, value: Any, key: str) -> Any:
    if dataclasses.is_dataclass(hint):
        return _build(hint, value, f"{key}.")
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        hint = next(a for a in args if a is not type(None))
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            raise ConfigError(f"{key}: must be one of {[m.value for m in hint]}, got "
                              f"{value!r}") from None
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, str):  # YAML reads 1e-5 (no dot) as a string
            try:
                value = float(value)
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            raise ConfigError(f"{key}: must be a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: must be a string, got {value!r}")
        return value
    return value
