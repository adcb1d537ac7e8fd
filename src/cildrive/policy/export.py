"""Export a trained policy to ONNX, checked against PyTorch with onnxruntime.

``cildrive export --checkpoint C --onnx model.onnx`` calls :func:`export_onnx`. The ONNX
model is the network of the checkpoint with its branch selection built in:

* input ``image``: float32 (B, 3, h, w), RGB values 0..255 at the network's input size
  (``h`` x ``w``, stored in the metadata). A camera frame (H, W, 3) uint8 is brought there
  by :func:`cildrive.policy.preprocess.resize_images` with the metadata's ``resize``
  method (the resize training and the runtime use), then cast to float32; the model
  normalises it itself.
* input ``purpose``: int64 (B,), :class:`~cildrive.core.purposes.DrivingPurpose` values; the
  model maps them to branches through the checkpoint's ``branch_of_purpose`` (a constant
  index tensor), so a value outside 0..3 is an error in the runtime.
* input ``speed``: float32 (B,) [m/s], only for models trained with ``model.speed_input``.
* output ``probs``: float32 (B, n), the softmax of each sample's own branch over the ``n``
  steering classes (centres in the metadata, full right to full left).
* output ``target_speed``: float32 (B,) [m/s], each sample's own branch's target speed
  (clipped at 0), only for models trained with ``model.target_speed``; checked against
  PyTorch within :data:`SPEED_TOLERANCE_MPS`.

Every branch is computed and the wanted one gathered (``BranchedPolicy.forward_all``), so
no shape depends on the data; the batch axis is dynamic. The model's ``metadata_props``
hold the steering bins and class centres, purpose order, branch mapping, input size,
decode mode, config and the code versions (:data:`METADATA_KEYS`).

Exported with PyTorch's TorchScript-based exporter (``dynamo=False``): it needs nothing
beyond torch and onnx, takes a second for a small model, and writes opset 17 as asked
(the torch.export-based one needs onnxscript, which cildrive does not depend on, and
writes opset 18 whatever is asked). The file is written atomically, never over an
existing one without ``force``, and only after it has passed the parity check: on a
seeded random batch of :data:`PARITY_BATCH` images (every purpose present) onnxruntime's
probabilities must match PyTorch's (fp32, eval mode) within :data:`PROB_TOLERANCE`
(1e-4 absolute) with the same argmax class.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import onnxruntime as ort
import torch
from torch import nn

from cildrive.core.errors import CheckpointError, CildriveError, ConfigError
from cildrive.core.io import atomic_path
from cildrive.core.provenance import VERSION
from cildrive.policy.checkpoint import branch_index, load_checkpoint, model_from_checkpoint
from cildrive.policy.ensemble import refuse_ensemble
from cildrive.policy.network import BranchedPolicy

DEFAULT_OPSET = 17
MIN_OPSET = 13  # Softmax over one axis (not a flattened 2-D view) from opset 13 on
PROB_TOLERANCE = 1e-4  # max |onnxruntime - PyTorch| of a probability, fp32
SPEED_TOLERANCE_MPS = 1e-3  # max |onnxruntime - PyTorch| of a target speed [m/s], fp32
PARITY_BATCH = 8
PARITY_SEED = 0
ONNX_FORMAT = "cildrive-onnx-policy"
ONNX_FORMAT_VERSION = 2  # 2: the metadata names the resize method (``resize``)
METADATA_KEYS = ("cildrive.format", "cildrive.format_version", "cildrive.version",
                 "checkpoint.code_version", "checkpoint.epoch", "config.name", "config",
                 "input_height", "input_width", "resize", "camera_hw", "speed_input", "decode",
                 "steering_bins", "steering_centers_deg", "purpose_order",
                 "branch_of_purpose", "inputs", "outputs")
# stored raw, not as JSON
_TEXT_KEYS = ("cildrive.format", "cildrive.version", "config.name", "decode", "resize")


class OnnxPolicy(nn.Module):
    """Image, purpose (and speed) -> the steering-class probabilities of the purpose's branch."""

    branch_of_purpose: torch.Tensor  # (4,) int64 buffer: the branch of each purpose value

    def __init__(self, model: BranchedPolicy, branch_of_purpose: torch.Tensor):
        super().__init__()
        self.model = model
        self.register_buffer("branch_of_purpose", branch_of_purpose.to(torch.int64))

    def forward(self, image: torch.Tensor, purpose: torch.Tensor,
                speed: torch.Tensor | None = None
                ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        logits, targets = self.model.forward_all_outputs(image, speed)  # (B, branches, n)
        branch = self.branch_of_purpose[purpose]
        picked = logits.gather(1, branch.view(-1, 1, 1).expand(-1, 1, logits.shape[-1]))
        probs = torch.softmax(picked[:, 0].float(), dim=-1)
        if targets is None:
            return probs
        target = targets.gather(1, branch.view(-1, 1))[:, 0].float().clamp(min=0.0)
        return probs, target


def export_onnx(checkpoint: str | os.PathLike[str], onnx_path: str | os.PathLike[str], *,
                force: bool = False, check: bool = True,
                opset: int = DEFAULT_OPSET) -> dict[str, Any]:
    """Write the ONNX model of ``checkpoint`` to ``onnx_path`` (see the module docstring).

    Returns ``path``, ``opset``, ``checked``, ``max_abs_prob_diff`` and
    ``argmax_agreement`` (None without ``check``), ``tolerance``, ``inputs``, ``outputs``,
    ``bytes`` and ``metadata``. Raises :class:`~cildrive.core.errors.CheckpointError` for a bad
    checkpoint or a failed export or parity check, and
    :class:`~cildrive.core.errors.CildriveError` for an existing output without ``force``.
    """
    out = Path(onnx_path)
    if out.is_dir():
        raise CildriveError(f"{out}: is a folder; give the .onnx file to write")
    if out.exists() and not force:
        raise CildriveError(f"{out}: exists; pass --force to overwrite it")
    if not MIN_OPSET <= opset <= 20:
        raise ConfigError(f"opset: must be in {MIN_OPSET}..20, got {opset}")
    file = str(Path(checkpoint))
    ck = load_checkpoint(checkpoint)
    refuse_ensemble(ck, file, "the ONNX export")
    model, cfg, bins = model_from_checkpoint(ck, file)
    wrapper = OnnxPolicy(model.float(), branch_index(ck)).eval()
    speed_input = cfg.speed_input
    names = ["image", "purpose", *(["speed"] if speed_input else [])]
    outputs = ["probs", *(["target_speed"] if cfg.target_speed else [])]
    h, w = cfg.input_height, cfg.input_width
    sample = _inputs(2, h, w, speed_input, seed=PARITY_SEED + 1)

    out.parent.mkdir(parents=True, exist_ok=True)
    # moved into place only once the model has passed its checks; removed otherwise
    with atomic_path(out) as tmp:
        _export(wrapper, sample, tmp, names, outputs, opset, file)
        proto = onnx.load(str(tmp))
        meta = _metadata(ck, cfg, bins, names, outputs)
        for key, value in meta.items():
            entry = proto.metadata_props.add()
            entry.key, entry.value = key, value
        onnx.checker.check_model(proto)
        onnx.save(proto, str(tmp))
        info: dict[str, Any] = {"path": str(out), "opset": opset, "checked": False,
                                "max_abs_prob_diff": None, "argmax_agreement": None,
                                "tolerance": PROB_TOLERANCE}
        if cfg.target_speed:
            info["max_abs_speed_diff_mps"] = None
        if check:
            diff, agree, speed_diff = _parity(wrapper, tmp, h, w, speed_input, outputs)
            info.update(checked=True, max_abs_prob_diff=diff, argmax_agreement=agree)
            if speed_diff is not None:
                info["max_abs_speed_diff_mps"] = speed_diff
            if not (diff <= PROB_TOLERANCE and agree == 1.0):
                raise CheckpointError(f"the ONNX model disagrees with PyTorch: max |prob "
                                      f"diff| {diff:.2e} (tolerance {PROB_TOLERANCE:.0e}), "
                                      f"argmax agreement {100 * agree:.1f} %; nothing "
                                      f"written", file=file)
            if speed_diff is not None and not speed_diff <= SPEED_TOLERANCE_MPS:
                raise CheckpointError(f"the ONNX model's target speeds disagree with "
                                      f"PyTorch's by up to {speed_diff:.2e} m/s (tolerance "
                                      f"{SPEED_TOLERANCE_MPS:.0e}); nothing written",
                                      file=file)
    shapes = {"probs": ["batch", bins.num_classes], "target_speed": ["batch"]}
    info.update(inputs={n: _shape(n, h, w) for n in names},
                outputs={n: shapes[n] for n in outputs}, bytes=out.stat().st_size,
                metadata=meta)
    return info


def _export(wrapper: OnnxPolicy, sample: tuple[torch.Tensor, ...], tmp: Path,
            names: list[str], outputs: list[str], opset: int, file: str) -> None:
    axes = {n: {0: "batch"} for n in [*names, *outputs]}
    try:
        with warnings.catch_warnings(), torch.no_grad():
            # the TorchScript exporter is deprecated upstream, and says so at every call
            warnings.simplefilter("ignore", DeprecationWarning)
            torch.onnx.export(wrapper, sample, str(tmp), input_names=names,
                              output_names=outputs, dynamic_axes=axes,
                              opset_version=opset, do_constant_folding=True, dynamo=False)
    except Exception as exc:  # the exporter raises many kinds
        raise CheckpointError(f"cannot export to ONNX opset {opset}: "
                              f"{str(exc).splitlines()[0] if str(exc) else exc!r}",
                              file=file) from None


def _shape(name: str, h: int, w: int) -> list[Any]:
    return ["batch", 3, h, w] if name == "image" else ["batch"]


def _inputs(n: int, h: int, w: int, speed_input: bool, *, seed: int
            ) -> tuple[torch.Tensor, ...]:
    """A seeded batch: integer pixel values 0..255 as float32, every purpose, speeds."""
    gen = torch.Generator().manual_seed(seed)
    image = torch.randint(0, 256, (n, 3, h, w), generator=gen).to(torch.float32)
    purpose = torch.arange(n, dtype=torch.int64) % 4
    speed = torch.rand(n, generator=gen) * 6.0  # [m/s]
    return (image, purpose, speed) if speed_input else (image, purpose)


def _parity(wrapper: OnnxPolicy, path: Path, h: int, w: int, speed_input: bool,
            outputs: list[str]) -> tuple[float, float, float | None]:
    """(max |prob diff|, argmax agreement, max |target speed diff| or None) of
    onnxruntime against PyTorch."""
    batch = _inputs(PARITY_BATCH, h, w, speed_input, seed=PARITY_SEED)
    with torch.no_grad():
        res = wrapper(*batch)
    refs = [t.numpy() for t in (res if isinstance(res, tuple) else (res,))]
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    feed = {i.name: t.numpy() for i, t in zip(session.get_inputs(), batch, strict=True)}
    got = session.run(outputs, feed)
    diff = float(np.abs(got[0] - refs[0]).max())
    agree = float(np.mean(got[0].argmax(-1) == refs[0].argmax(-1)))
    speed = float(np.abs(got[1] - refs[1]).max()) if len(outputs) > 1 else None
    return diff, agree, speed


def _metadata(ck: dict[str, Any], cfg: Any, bins: Any, names: list[str],
              outputs: list[str]) -> dict[str, str]:
    m = cfg
    values: dict[str, Any] = {
        "cildrive.format": ONNX_FORMAT, "cildrive.format_version": ONNX_FORMAT_VERSION,
        "cildrive.version": VERSION, "checkpoint.code_version": ck.get("code_version"),
        "checkpoint.epoch": int(ck.get("epoch", 0)), "config.name": ck["config"].get("name"),
        "config": ck["config"], "input_height": m.input_height, "input_width": m.input_width,
        "resize": m.resize.value,
        "camera_hw": list(ck.get("camera_hw") or (120, 360)),
        "speed_input": m.speed_input, "decode": m.decode.value,
        "steering_bins": bins.to_dict(),
        "steering_centers_deg": [float(c) for c in bins.centers_deg],
        "purpose_order": list(ck["purpose_order"]),
        "branch_of_purpose": {k: int(v) for k, v in ck["branch_of_purpose"].items()},
        "inputs": names, "outputs": outputs,
    }
    assert tuple(values) == METADATA_KEYS
    return {k: str(v) if k in _TEXT_KEYS else json.dumps(v) for k, v in values.items()}


def read_metadata(onnx_path: str | os.PathLike[str]) -> dict[str, Any]:
    """The cildrive metadata of an exported model, JSON values decoded."""
    proto = onnx.load(str(onnx_path), load_external_data=False)
    return {e.key: e.value if e.key in _TEXT_KEYS else json.loads(e.value)
            for e in proto.metadata_props}
