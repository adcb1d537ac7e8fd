"""Steering classes: the paper's discretisation of the steering-wheel angle.

``n`` classes of equal width span ``[-max, +max]`` at the steering wheel; the defaults
(30 classes over +-540 degrees) give the paper's 36 degrees a class. Class ``k`` covers
``[-max + k w, -max + (k + 1) w)`` and its centre is ``-max + (k + 0.5) w``. With an even
``n`` no class is centred on zero: decoding by the softmax expectation, or the runtime's
low-pass filter, gives straight driving.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from cildrive.core.checks import positive
from cildrive.core.errors import ConfigError
from cildrive.core.units import FULL_LOCK_WHEEL_DEG
from cildrive.policy.config import Decode


@dataclass(frozen=True, kw_only=True)
class SteeringBins:
    num_classes: int = 30
    max_steer_wheel_deg: float = FULL_LOCK_WHEEL_DEG  # [deg] full lock

    def __post_init__(self) -> None:
        if self.num_classes < 2:
            raise ConfigError(f"model.num_classes: must be >= 2, got {self.num_classes}")
        positive(self.max_steer_wheel_deg, "model.max_steer_wheel_deg")

    @property
    def width_deg(self) -> float:
        """[deg] the width of one class (36 with the defaults)."""
        return 2.0 * self.max_steer_wheel_deg / self.num_classes

    @property
    def centers_deg(self) -> np.ndarray:
        """(n,) [deg] the class centres, from full right (negative) to full left."""
        k = np.arange(self.num_classes, dtype=np.float64)
        return -self.max_steer_wheel_deg + (k + 0.5) * self.width_deg

    def encode(self, steer_wheel_deg: np.ndarray | float) -> np.ndarray:
        """Class indices (int64) of steering-wheel angles; angles beyond the range clip."""
        x = np.asarray(steer_wheel_deg, dtype=np.float64)
        k = np.floor((x + self.max_steer_wheel_deg) / self.width_deg)
        return np.clip(k, 0, self.num_classes - 1).astype(np.int64)

    def decode(self, logits: torch.Tensor, mode: Decode) -> torch.Tensor:
        """Steering-wheel angles [deg] (float32) from logits (..., n)."""
        centers = torch.as_tensor(self.centers_deg, dtype=torch.float32, device=logits.device)
        if mode == Decode.ARGMAX:
            return centers[logits.argmax(dim=-1)]
        probs = torch.softmax(logits.float(), dim=-1)
        return probs @ centers

    def to_dict(self) -> dict[str, float | int]:
        return {"num_classes": self.num_classes,
                "max_steer_wheel_deg": float(self.max_steer_wheel_deg),
                "width_deg": float(self.width_deg)}
