"""Where and in what precision the network runs: CUDA or the CPU, bf16 autocast or fp32.

``precision: auto`` means bf16 autocast where the hardware runs bf16 natively (a CPU
with AVX512-BF16 or AMX-BF16, read from ``/proc/cpuinfo``; a CUDA GPU that supports it),
and fp32 elsewhere. Training and the runtime predictor decide the same way, and run the
network inside the same context (:func:`autocast`).
"""

from __future__ import annotations

from pathlib import Path

import torch

from cildrive.core.errors import ConfigError
from cildrive.policy.config import Precision


def cpu_has_bf16() -> bool:
    """Whether this CPU runs bf16 natively (AVX512-BF16 or AMX-BF16)."""
    try:
        flags = Path("/proc/cpuinfo").read_text().split("flags", 2)[1].split("\n", 1)[0]
    except (OSError, IndexError):
        return False
    return "amx_bf16" in flags or "avx512_bf16" in flags


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"train.device: {name} asked for, but no CUDA device is available")
    return torch.device(name)


def autocast_dtype(precision: Precision, device: torch.device) -> torch.dtype | None:
    """bf16 for autocast, or None for plain fp32."""
    if precision == Precision.FP32:
        return None
    if precision == Precision.BF16:
        return torch.bfloat16
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else None
    return torch.bfloat16 if cpu_has_bf16() else None


def autocast(device: torch.device, dtype: torch.dtype | None) -> torch.autocast:
    """The one autocast context of a forward pass: ``dtype`` (from :func:`autocast_dtype`)
    on ``device``, or a disabled context (plain fp32) for None.

    Training steps, validation and the predictor all enter this, so they run the network
    in the same precision.
    """
    return torch.autocast(device.type, dtype=dtype or torch.float32, enabled=dtype is not None)
