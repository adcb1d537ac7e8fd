"""A trained policy ready to drive: camera images and purposes in, steering angles out.

:func:`load_predictor` loads a checkpoint; :meth:`Predictor.predict` resizes the camera
images exactly as training did (:func:`~cildrive.policy.preprocess.resize_images` with the
checkpoint's ``model.resize``), runs each sample through its purpose's branch (of every
member of an ensemble checkpoint, their probabilities averaged:
:mod:`cildrive.policy.ensemble`) and decodes
the steering class distribution into a steering-wheel angle by the config's
``model.decode`` (argmax or expectation).
It reads nothing but the image, the purpose and (for ``speed_input`` models) the speed.
A checkpoint trained with ``model.target_speed`` also predicts the target speed of each
sample's branch (:meth:`Predictor.predict_controls`).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.fx.experimental.optimization import fuse as fx_fuse

from cildrive.core.errors import CheckpointError
from cildrive.policy.checkpoint import (
    branch_index,
    checkpoint_model_config,
    ensemble_from_checkpoint,
    load_checkpoint,
    model_from_checkpoint,
)
from cildrive.policy.config import Decode
from cildrive.policy.device import autocast, autocast_dtype
from cildrive.policy.ensemble import EnsemblePolicy, ensemble_size, is_ensemble
from cildrive.policy.network import BranchedPolicy
from cildrive.policy.preprocess import resize_images

log = logging.getLogger(__name__)


class Predictor:
    """The learned steering policy of one checkpoint (see the module docstring)."""

    def __init__(self, ck: dict[str, Any], *, file: str = "<checkpoint>", device: str = "cpu",
                 decode: Decode | None = None):
        first, self.model_config, self.bins = model_from_checkpoint(ck, file)
        self.members = ensemble_size(ck)
        self.model: BranchedPolicy | EnsemblePolicy = (
            ensemble_from_checkpoint(ck, first, file) if is_ensemble(ck) else first)
        _, precision = checkpoint_model_config(ck, file)
        self.device = torch.device(device)
        fold_batch_norms(self.model)
        # channels-last: oneDNN's convolutions on a CPU run about twice as fast in it (the
        # resize hands images over in the same order); logits differ in the last bits only
        self.model.to(self.device).to(memory_format=torch.channels_last)
        self.decode = Decode(decode) if decode is not None else self.model_config.decode
        # the training config's precision: bf16 autocast where the hardware has it
        self.dtype = autocast_dtype(precision, self.device)
        self.branch_of = branch_index(ck).to(self.device)
        self.input_hw = (self.model_config.input_height, self.model_config.input_width)
        cam = ck.get("camera_hw") or (120, 360)
        self.camera_hw: tuple[int, int] = (int(cam[0]), int(cam[1]))
        metrics = ck.get("metrics") or {}
        self.info: dict[str, Any] = {
            "checkpoint": file, "config": ck["config"].get("name"),
            "epoch": int(ck.get("epoch", 0)),
            "backbone": self.model_config.backbone,
            "branching": self.model_config.branching.value, "decode": self.decode.value,
            "input_hw": list(self.input_hw),
            "precision": str(self.dtype or torch.float32).removeprefix("torch."),
            "val_top1": metrics.get("val_top1"), "code_version": ck.get("code_version"),
            "target_speed": self.model_config.target_speed,
            "ensemble_members": self.members,
        }

    @property
    def has_target_speed(self) -> bool:
        """Whether the checkpoint predicts a target speed beside the steering."""
        return bool(self.model_config.target_speed)

    @torch.inference_mode()
    def logits(self, images: np.ndarray, purposes: np.ndarray,
               speeds_mps: np.ndarray | None = None) -> torch.Tensor:
        """(N, n) logits of each sample's own branch."""
        return self._outputs(images, purposes, speeds_mps)["logits"].float()

    @torch.inference_mode()
    def _outputs(self, images: np.ndarray, purposes: np.ndarray,
                 speeds_mps: np.ndarray | None) -> dict[str, torch.Tensor]:
        x = resize_images(images, *self.input_hw, self.model_config.resize).to(self.device)
        p = torch.as_tensor(np.asarray(purposes, dtype=np.int64).reshape(-1),
                            device=self.device)
        speed = None
        if self.model_config.speed_input:
            speed = torch.as_tensor(np.asarray(speeds_mps, dtype=np.float32).reshape(-1),
                                    device=self.device)
        with autocast(self.device, self.dtype):
            return self.model(x, self.branch_of[p], speed)

    def predict(self, images: np.ndarray, purposes: np.ndarray,
                speeds_mps: np.ndarray | None = None) -> np.ndarray:
        """(N,) steering-wheel angles [deg], positive left, for (N, H, W, 3) uint8 images."""
        return self.predict_controls(images, purposes, speeds_mps)[0]

    def predict_controls(self, images: np.ndarray, purposes: np.ndarray,
                         speeds_mps: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray | None]:
        """(N,) steering-wheel angles [deg] and, for a checkpoint with a target-speed
        head, (N,) target speeds [m/s, >= 0] from one forward pass (``None`` without)."""
        if len(images) == 0:
            return np.zeros(0), (np.zeros(0) if self.has_target_speed else None)
        out = self._outputs(images, purposes, speeds_mps)
        angles = self.bins.decode(out["logits"].float(), self.decode).cpu().numpy()
        target = out.get("target_speed")
        speeds = (np.maximum(target.float().cpu().numpy().astype(np.float64), 0.0)
                  if target is not None else None)
        return angles.astype(np.float64), speeds


def fold_batch_norms(model: BranchedPolicy | EnsemblePolicy) -> None:
    """Fold each backbone's convolution + batch-norm pairs into single convolutions, in
    place (``model`` in eval mode): the same function up to float rounding, one pass over
    the feature maps fewer per pair (``cil_cnn_m``'s backbone runs 2.4 times as fast). A
    backbone torch.fx cannot trace is kept as it is."""
    for net in model.networks:
        try:
            net.backbone = fx_fuse(net.backbone)
        except Exception:  # fx raises many kinds on code it cannot trace
            log.debug("cannot fold the batch norms of %s", type(net.backbone).__name__,
                      exc_info=True)


def load_predictor(path: str | os.PathLike[str], *, device: str = "cpu",
                   decode: Decode | str | None = None) -> Predictor:
    """The policy of a checkpoint file; raises :class:`~cildrive.core.errors.CheckpointError`."""
    file = str(Path(path))
    ck = load_checkpoint(path, map_location=device)
    try:
        return Predictor(ck, file=file, device=device,
                         decode=Decode(decode) if decode is not None else None)
    except ValueError as exc:
        raise CheckpointError(str(exc), file=file) from None
