"""The policy's config: the network's shape and how its output is read.

:class:`ModelConfig` is the ``model`` section of a training config
(:mod:`cildrive.training.config`) and all a checkpoint needs to rebuild its network.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from cildrive.core.checks import in_range, positive
from cildrive.core.config import check as _check
from cildrive.core.units import FULL_LOCK_WHEEL_DEG


class Branching(enum.StrEnum):
    """How the network is split by driving purpose."""

    HEADS = "heads"  # one shared backbone, one dropout + linear head per purpose
    NETWORKS = "networks"  # four separate networks, the paper's F_d taken literally


class Decode(enum.StrEnum):
    """How a steering class distribution becomes one steering angle."""

    ARGMAX = "argmax"  # the centre of the most probable class (the paper)
    EXPECTATION = "expectation"  # the probability-weighted mean of the class centres


class Resize(enum.StrEnum):
    """How a camera frame is brought to the network's input size
    (:func:`cildrive.policy.preprocess.resize_images`); training and the runtime of one
    checkpoint use the same one."""

    UINT8 = "uint8"  # torch's integer antialiased bilinear resize: about 6x faster
    FLOAT = "float"  # the same filter in float32, rounded back to uint8 (checkpoints before
    # this key; a value differs from uint8's by at most 1, in about 1 pixel in 8)


class Precision(enum.StrEnum):
    AUTO = "auto"  # bf16 autocast where the CPU (AVX512-BF16 / AMX) or GPU has it, else fp32
    BF16 = "bf16"
    FP32 = "fp32"


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    backbone: str = "inception_resnet_v2"  # a timm model name, built without weights
    pretrained_path: str | None = None  # a local weights file for the backbone (never a hub)
    branching: Branching = Branching.HEADS
    input_height: int = 120  # [px] the image the network sees (the camera is resized)
    input_width: int = 360  # [px]
    dropout: float = 0.5
    num_classes: int = 30  # steering classes over the steering-wheel range
    max_steer_wheel_deg: float = FULL_LOCK_WHEEL_DEG  # [deg] the range is +-this
    decode: Decode = Decode.ARGMAX
    speed_input: bool = False  # CILRS: the measured speed joins the image features
    speed_head: bool = False  # CILRS: a head predicts the speed from the image features
    target_speed: bool = False  # each branch also predicts the target speed [m/s]
    resize: Resize = Resize.UINT8  # camera frame -> input size (a checkpoint without it: float)

    def __post_init__(self) -> None:
        _check(bool(self.backbone), "model.backbone", "must name a timm model")
        _check(self.input_height >= 16 and self.input_width >= 16, "model.input_height",
               f"input must be at least 16 x 16 px, got {self.input_height} x "
               f"{self.input_width}")
        in_range(self.dropout, "model.dropout", low=0, high=1, high_open=True)
        _check(self.num_classes >= 2, "model.num_classes", f"must be >= 2, got "
               f"{self.num_classes}")
        positive(self.max_steer_wheel_deg, "model.max_steer_wheel_deg")
