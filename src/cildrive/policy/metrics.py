"""Validation metrics of a steering classifier, overall and per driving purpose.

* ``top1``: the most probable class is the label's class;
* ``within1``: it is at most one class away (36 degrees with the defaults);
* ``mae_deg``: mean |decoded angle - label| at the steering wheel [deg], decoded by the
  config's mode (argmax or expectation) against the continuous label.

Keys are ``val_top1``, ``val_within1``, ``val_mae_deg`` and, per purpose,
``val_<purpose>_<metric>`` plus ``val_<purpose>_frames``; a purpose without validation
frames has no entries.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.policy.bins import SteeringBins
from cildrive.policy.config import Decode


def steering_metrics(logits: torch.Tensor, steer_wheel_deg: np.ndarray, purposes: np.ndarray,
                     bins: SteeringBins, decode: Decode) -> dict[str, Any]:
    """The metrics of the module docstring for (N, n) logits and their labels."""
    label = bins.encode(steer_wheel_deg)
    pred = logits.argmax(-1).cpu().numpy()
    angle = bins.decode(logits, decode).cpu().numpy().astype(np.float64)
    err = np.abs(angle - np.asarray(steer_wheel_deg, dtype=np.float64))
    hit = pred == label
    near = np.abs(pred - label) <= 1
    out: dict[str, Any] = {"val_frames": int(label.size)}

    def put(prefix: str, sel: np.ndarray) -> None:
        out[f"{prefix}top1"] = float(hit[sel].mean())
        out[f"{prefix}within1"] = float(near[sel].mean())
        out[f"{prefix}mae_deg"] = float(err[sel].mean())

    put("val_", np.ones(label.size, dtype=bool))
    for p, name in enumerate(PURPOSE_ORDER):
        sel = np.asarray(purposes) == p
        if sel.any():
            out[f"val_{name}_frames"] = int(sel.sum())
            put(f"val_{name}_", sel)
    return out
