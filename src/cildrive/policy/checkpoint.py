"""Self-describing checkpoints, loadable with ``torch.load(..., weights_only=True)``.

A checkpoint is a dict of plain values and tensors:

* ``format`` (``"cildrive-checkpoint"``) and ``format_version`` (:data:`FORMAT_VERSION`):
  a file of another format version is refused with a clear message;
* ``code_version``: the cildrive version and git commit that wrote it;
* ``config``: the whole training config
  (:class:`~cildrive.training.config.TrainConfig`) as plain values (this layer reads its
  ``model`` section and precision); ``steering_bins``: classes, range and width;
  ``purpose_order`` and ``branch_of_purpose``: which branch serves which driving purpose;
* ``model``: the network's state dict; ``epoch`` (finished epochs), ``metrics`` (the
  validation metrics of that epoch), ``history`` (every epoch's metrics);
* for resuming: ``optimizer``, ``scheduler``, ``best_metric`` and ``step``;
* ``ensemble`` (optional): the further networks of an ensemble and what each member
  came from (:mod:`cildrive.policy.ensemble`); ``model`` is then its first member's;
* ``data_provenance`` (optional; absent in checkpoints written before it existed): the
  episodes the weights were trained on, by scene content, seed and run
  (:mod:`cildrive.data.provenance`; read it with :func:`read_provenance`).

Files are written atomically (a temporary file, then a rename), so a crash never leaves a
half-written checkpoint in place of a good one, and equal contents give equal bytes.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import torch

from cildrive.core.config import build
from cildrive.core.errors import CheckpointError, CildriveError
from cildrive.core.io import write_bytes_atomic
from cildrive.core.provenance import code_version
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.policy.bins import SteeringBins
from cildrive.policy.config import ModelConfig, Precision, Resize
from cildrive.policy.ensemble import ENSEMBLE_KEY, EnsemblePolicy, check_ensemble, is_ensemble
from cildrive.policy.network import BRANCH_OF_PURPOSE, NUM_BRANCHES, BranchedPolicy

FORMAT = "cildrive-checkpoint"
FORMAT_VERSION = 1


PRETRAINED_PREFIX = "pretrained:"  # --checkpoint pretrained:NAME: a checkpoint shipped inside
PRETRAINED_DIR = Path(__file__).resolve().parent.parent / "pretrained"  # cildrive/pretrained


def shipped_checkpoints() -> list[str]:
    """The names of the checkpoints shipped with cildrive (``pretrained:NAME``)."""
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.pt"))


def resolve_checkpoint(path: str | os.PathLike[str]) -> Path:
    """The file of a checkpoint argument: ``pretrained:NAME`` is a shipped one (a
    :class:`CheckpointError` naming the shipped ones if there is none of that name), any
    other text a path."""
    text = os.fspath(path)
    if not text.startswith(PRETRAINED_PREFIX):
        return Path(text)
    name = text[len(PRETRAINED_PREFIX):]
    file = PRETRAINED_DIR / f"{name}.pt"
    if not name or "/" in name or not file.is_file():
        shipped = ", ".join(PRETRAINED_PREFIX + n for n in shipped_checkpoints()) or "none"
        raise CheckpointError(f"no shipped checkpoint of that name; shipped: {shipped}",
                              file=text)
    return file


def save_checkpoint(path: str | os.PathLike[str], state: dict[str, Any]) -> Path:
    """Write ``state`` (see the module docstring; format fields are added) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    full = {"format": FORMAT, "format_version": FORMAT_VERSION,
            "code_version": code_version(), "purpose_order": list(PURPOSE_ORDER),
            "branch_of_purpose": dict(BRANCH_OF_PURPOSE), **state}
    # through memory: torch names the archive's root folder after the file it writes, so
    # saving to the (per-process) temporary name would make equal checkpoints differ
    buffer = io.BytesIO()
    torch.save(full, buffer)
    write_bytes_atomic(path, buffer.getvalue())
    return path


def load_checkpoint(path: str | os.PathLike[str],
                    map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """A checkpoint's dict, checked for format, version, types and purpose mapping.
    ``path`` may name a shipped checkpoint (``pretrained:NAME``, :func:`resolve_checkpoint`)."""
    path = resolve_checkpoint(path)
    file = str(path)
    if not path.is_file():
        raise CheckpointError("no such file", file=file)
    if path.stat().st_size == 0:
        raise CheckpointError("empty file (0 bytes): not a checkpoint", file=file)
    try:
        ck = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # pickle, zip and torch errors alike
        raise CheckpointError(f"not a readable checkpoint: {_first_line(exc)}",
                              file=file) from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise CheckpointError(f"not a cildrive checkpoint (no format {FORMAT!r})", file=file,
                              key="format")
    version = ck.get("format_version")
    if type(version) is not int or version != FORMAT_VERSION:
        made = ck.get("code_version")
        if not isinstance(made, dict):
            made = {}
        made_by = made.get("version", made.get("cildrive", "?"))
        raise CheckpointError(f"checkpoint format version {_excerpt(version)} (written by "
                              f"cildrive {_excerpt(made_by, quote=False)}); this cildrive "
                              f"reads version {FORMAT_VERSION} (an integer)", file=file,
                              key="format_version")
    for key in ("config", "model", "steering_bins", "branch_of_purpose", "purpose_order"):
        if key not in ck:
            raise CheckpointError("missing", file=file, key=key)
    _check_contents(ck, file)
    if is_ensemble(ck):  # several networks (cildrive.policy.ensemble)
        check_ensemble(ck, file)
    return ck


def read_provenance(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The ``data_provenance`` of a checkpoint file; None for one written without it.

    Only its type is checked here (this layer does not know the data layer's schema):
    :func:`cildrive.data.provenance.check_provenance` checks the contents.
    """
    return checkpoint_provenance(load_checkpoint(path))


def checkpoint_provenance(ck: dict[str, Any]) -> dict[str, Any] | None:
    """The ``data_provenance`` of a loaded checkpoint (None: unknown, an old checkpoint)."""
    value = ck.get("data_provenance")
    return value if isinstance(value, dict) else None


def _check_contents(ck: dict[str, Any], file: str) -> None:
    """The types and ranges of what a checkpoint holds, each refused with its key."""
    prov = ck.get("data_provenance")
    if prov is not None and not isinstance(prov, dict):
        raise CheckpointError(f"must be a mapping, got {type(prov).__name__}", file=file,
                              key="data_provenance")
    for key in ("config", "model", "steering_bins", "branch_of_purpose"):
        if not isinstance(ck[key], dict):
            raise CheckpointError(f"must be a mapping, got {type(ck[key]).__name__}",
                                  file=file, key=key)
    bad = next((k for k, v in ck["model"].items()
                if not (isinstance(k, str) and isinstance(v, torch.Tensor))), None)
    if bad is not None:
        raise CheckpointError(f"not a state dict (entry {_excerpt(bad)} is "
                              f"{type(ck['model'][bad]).__name__}, not a tensor)",
                              file=file, key="model")
    order = ck["purpose_order"]
    if not isinstance(order, list | tuple) or not all(isinstance(p, str) for p in order):
        raise CheckpointError(f"must be a list of purpose names, got {_excerpt(order)}",
                              file=file, key="purpose_order")
    mapping = ck["branch_of_purpose"]
    for key, names in (("purpose_order", list(order)), ("branch_of_purpose", list(mapping))):
        if set(names) != set(PURPOSE_ORDER):
            raise CheckpointError(f"driving purposes {_excerpt(names)} do not match this "
                                  f"cildrive's {list(PURPOSE_ORDER)}", file=file, key=key)
    for name in PURPOSE_ORDER:
        branch = mapping[name]
        if type(branch) is not int or not 0 <= branch < NUM_BRANCHES:
            raise CheckpointError(f"branch {_excerpt(branch)} is not one of the network's "
                                  f"branches (an integer in 0..{NUM_BRANCHES - 1})", file=file,
                                  key=f"branch_of_purpose.{name}")


def _first_line(exc: BaseException) -> str:
    """The first line of an exception's text, or its type where it has none."""
    lines = str(exc).strip().splitlines()
    return _excerpt(lines[0], quote=False) if lines else type(exc).__name__


def _excerpt(value: Any, limit: int = 60, *, quote: bool = True) -> str:
    """``repr(value)`` (or ``str``), cut to ``limit`` characters: messages stay one short line."""
    text = repr(value) if quote else str(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def stored_config(cfg: Any) -> Any:
    """A checkpoint's training config with the values of keys added since it was saved:
    ``model.resize`` is ``float`` (the resize before the key existed), whatever a new
    config's default is. Anything not a mapping is returned as it is, for the caller to
    refuse."""
    if not isinstance(cfg, dict) or not isinstance(cfg.get("model"), dict) \
            or "resize" in cfg["model"]:
        return cfg
    return {**cfg, "model": {**cfg["model"], "resize": Resize.FLOAT.value}}


def checkpoint_model_config(ck: dict[str, Any], file: str = "<checkpoint>"
                            ) -> tuple[ModelConfig, Precision]:
    """The network's config (``config.model``) and precision (``config.train.precision``).

    The rest of the training config is the training layer's to read
    (:func:`cildrive.training.config.checkpoint_config`).
    """
    cfg = ck["config"]
    try:
        if not isinstance(cfg, dict):
            raise CildriveError("must be a mapping")
        model = build(ModelConfig, stored_config(cfg).get("model", {}), "model.")
        precision = Precision((cfg.get("train") or {}).get("precision", Precision.AUTO.value))
    except (CildriveError, ValueError) as exc:
        raise CheckpointError(f"its config is not valid here: {exc}", file=file,
                              key="config") from None
    return model, precision


def model_from_checkpoint(ck: dict[str, Any], file: str = "<checkpoint>"
                          ) -> tuple[BranchedPolicy, ModelConfig, SteeringBins]:
    """The network (weights loaded, in eval mode), its config and its steering bins."""
    cfg, _precision = checkpoint_model_config(ck, file)
    model = _network_with(cfg, ck["model"], file, "model", "weights")
    bins = SteeringBins(num_classes=cfg.num_classes,
                        max_steer_wheel_deg=cfg.max_steer_wheel_deg)
    return model, cfg, bins


def ensemble_from_checkpoint(ck: dict[str, Any], first: BranchedPolicy,
                             file: str = "<checkpoint>") -> EnsemblePolicy:
    """The ensemble of a loaded ensemble checkpoint whose first member is ``first`` (from
    :func:`model_from_checkpoint`); every further member in eval mode."""
    members = [first] + [
        _network_with(first.cfg, state, file, f"{ENSEMBLE_KEY}.models[{i}]",
                      f"member {i + 2}'s weights")
        for i, state in enumerate(ck[ENSEMBLE_KEY]["models"])]
    return EnsemblePolicy(members).eval()


def _network_with(cfg: ModelConfig, state: dict[str, Any], file: str, key: str,
                  what: str) -> BranchedPolicy:
    """A network of ``cfg`` with weights ``state``, in eval mode, or a CheckpointError."""
    model = BranchedPolicy(cfg)
    try:
        model.load_state_dict(state)
    except (RuntimeError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{what} do not fit the network: {_first_line(exc)}",
                              file=file, key=key) from None
    return model.eval()


def branch_index(ck: dict[str, Any]) -> torch.Tensor:
    """(4,) int64: the branch of each DrivingPurpose value, from the checkpoint's mapping."""
    return torch.tensor([int(ck["branch_of_purpose"][name]) for name in PURPOSE_ORDER],
                        dtype=torch.int64)
