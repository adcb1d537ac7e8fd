"""Several trained policies of one network config driving as one: their probabilities averaged.

An ensemble checkpoint is an ordinary checkpoint (``model`` holds the first member's
weights, so every reader of one network still works) with one more key, ``ensemble``:

* ``combine``: ``"mean_probability"``, the only rule: for each sample, the softmax of each
  member's logits over the steering classes (of the sample's own branch) is averaged, and
  the ensemble's logits are the log of that mean, so that argmax and expectation decoding
  read it as they read one network's logits. Target speeds (``model.target_speed``) are
  averaged too;
* ``members``: one mapping per member, in order: ``source`` (the file it came from),
  ``sha256`` (that file's), ``epoch``, ``metrics`` and ``recipe`` (what it carried, or None);
* ``models``: the state dicts of the members after the first.

Members must share everything the predictor reads (:data:`SHARED_KEYS` and the network's
config but its dropout): :func:`build_ensemble` refuses others with the key that differs.
Training cannot start from an ensemble (``train.init_from``, ``--resume``) and
``cildrive export --onnx`` exports single networks only: both refuse one by name.
``cildrive ensemble A.pt B.pt -o E.pt`` builds one (:func:`build_ensemble`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import torch
from torch import nn

from cildrive.core.errors import CheckpointError, CildriveError
from cildrive.core.io import file_sha256
from cildrive.data.provenance import merge_provenance
from cildrive.policy.checkpoint import (
    checkpoint_provenance,
    load_checkpoint,
    resolve_checkpoint,
    save_checkpoint,
    stored_config,
)
from cildrive.policy.network import BranchedPolicy

COMBINE = "mean_probability"
ENSEMBLE_KEY = "ensemble"
# what every member must hold alike (the config's model section is compared apart)
SHARED_KEYS = ("camera_hw", "steering_bins", "branch_of_purpose", "purpose_order")
IGNORED_MODEL_KEYS = ("dropout", "pretrained_path")  # training-time only
KEEP_KEYS = ("config", "camera_hw", "steering_bins", "epoch", "metrics", "history")


class EnsemblePolicy(nn.Module):
    """Networks of one config as one: ``forward`` as :class:`BranchedPolicy`'s, its
    ``logits`` the log of the members' mean probabilities (see the module docstring)."""

    def __init__(self, members: list[BranchedPolicy]):
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one member")
        self.members = nn.ModuleList(members)
        self.cfg = members[0].cfg

    @property
    def networks(self) -> list[Any]:
        """Every member's backbone-and-heads networks (for batch-norm folding)."""
        return [net for m in self.members for net in m.networks]  # type: ignore[union-attr]

    def forward(self, image: torch.Tensor, branch: torch.Tensor,
                speed: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        outs = [m(image, branch, speed) for m in self.members]
        logp = torch.stack([o["logits"].float().log_softmax(-1) for o in outs])
        result = {"logits": torch.logsumexp(logp, 0) - math.log(len(outs))}
        for key in ("target_speed", "speed"):
            if key in outs[0]:
                result[key] = torch.stack([o[key].float() for o in outs]).mean(0)
        return result


def is_ensemble(ck: dict[str, Any]) -> bool:
    """Whether a loaded checkpoint holds an ensemble."""
    return ENSEMBLE_KEY in ck


def ensemble_size(ck: dict[str, Any]) -> int:
    """How many networks a loaded checkpoint holds (1 for an ordinary one)."""
    return len(ck[ENSEMBLE_KEY]["members"]) if is_ensemble(ck) else 1


def check_ensemble(ck: dict[str, Any], file: str) -> None:
    """The ``ensemble`` key's types, each refused with its key (``load_checkpoint`` calls
    this for every checkpoint that has one)."""
    ens = ck[ENSEMBLE_KEY]
    if not isinstance(ens, dict):
        raise CheckpointError(f"must be a mapping, got {type(ens).__name__}", file=file,
                              key=ENSEMBLE_KEY)
    if ens.get("combine") != COMBINE:
        raise CheckpointError(f"must be {COMBINE!r}, got {str(ens.get('combine'))[:40]!r}",
                              file=file, key=f"{ENSEMBLE_KEY}.combine")
    members, models = ens.get("members"), ens.get("models")
    if not isinstance(members, list) or not all(isinstance(m, dict) for m in members):
        raise CheckpointError("must be a list of mappings", file=file,
                              key=f"{ENSEMBLE_KEY}.members")
    if not isinstance(models, list) or len(members) < 2 or len(models) != len(members) - 1:
        raise CheckpointError(f"must hold the state dicts of the members after the first "
                              f"({max(len(members) - 1, 1)} for {len(members)} members, at "
                              f"least 2 members)", file=file, key=f"{ENSEMBLE_KEY}.models")
    for i, state in enumerate(models):
        if not isinstance(state, dict) or not all(
                isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()):
            raise CheckpointError("not a state dict of tensors", file=file,
                                  key=f"{ENSEMBLE_KEY}.models[{i}]")


def ensemble_from_checkpoint(ck: dict[str, Any], first: BranchedPolicy,
                             file: str) -> EnsemblePolicy:
    """The ensemble of a loaded checkpoint whose first member is ``first`` (weights loaded)."""
    members = [first]
    for i, state in enumerate(ck[ENSEMBLE_KEY]["models"], start=1):
        net = BranchedPolicy(first.cfg)
        try:
            net.load_state_dict(state)
        except (RuntimeError, TypeError, ValueError) as exc:
            line = str(exc).strip().splitlines()[0][:80] if str(exc).strip() else "?"
            raise CheckpointError(f"member {i + 1}'s weights do not fit the network: {line}",
                                  file=file, key=f"{ENSEMBLE_KEY}.models[{i - 1}]") from None
        members.append(net.eval())
    return EnsemblePolicy(members).eval()


def refuse_ensemble(ck: dict[str, Any], file: str, what: str) -> None:
    """A :class:`CheckpointError` where ``what`` needs a single network."""
    if is_ensemble(ck):
        sources = ", ".join(str(m.get("source")) for m in ck[ENSEMBLE_KEY]["members"])
        raise CheckpointError(f"an ensemble of {ensemble_size(ck)} networks: {what} takes "
                              f"one network; use one of its members ({sources})",
                              file=file, key=ENSEMBLE_KEY)


def _model_section(ck: dict[str, Any]) -> dict[str, Any]:
    model = dict((stored_config(ck["config"]) or {}).get("model") or {})
    for key in IGNORED_MODEL_KEYS:
        model.pop(key, None)
    return model


def compose(paths: list[str]) -> dict[str, Any]:
    """The ensemble checkpoint's dict (without format fields) of the checkpoint files
    ``paths`` (at least two; none an ensemble itself), checked alike."""
    if len(paths) < 2:
        raise CildriveError(f"ensemble: needs at least two checkpoints, got {len(paths)}")
    cks = [load_checkpoint(p) for p in paths]
    files = [str(resolve_checkpoint(p)) for p in paths]
    for ck, file in zip(cks, files, strict=True):
        refuse_ensemble(ck, file, "an ensemble's member")
    first, file0 = cks[0], files[0]
    for ck, file in zip(cks[1:], files[1:], strict=True):
        for key in SHARED_KEYS:
            if ck.get(key) != first.get(key):
                raise CheckpointError(f"differs from {file0}'s ({str(ck.get(key))[:60]} "
                                      f"against {str(first.get(key))[:60]}): members must "
                                      f"share it", file=file, key=key)
        a, b = _model_section(first), _model_section(ck)
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                raise CheckpointError(f"{b.get(key)!r} where {file0} has {a.get(key)!r}: "
                                      f"members must share the network's config", file=file,
                                      key=f"config.model.{key}")
    out = {k: first[k] for k in KEEP_KEYS if k in first}
    out["model"] = first["model"]
    out[ENSEMBLE_KEY] = {
        "combine": COMBINE,
        "members": [{"source": p, "sha256": file_sha256(f), "epoch": ck.get("epoch"),
                     "metrics": ck.get("metrics"), "recipe": ck.get("recipe")}
                    for p, f, ck in zip(paths, files, cks, strict=True)],
        "models": [ck["model"] for ck in cks[1:]]}
    provs = [checkpoint_provenance(ck) for ck in cks]
    out["data_provenance"] = merge_provenance([], provs, paths)
    recipe = first.get("recipe")
    if isinstance(recipe, dict):  # the first member's recipe, as the ensemble's own
        out["recipe"] = {**recipe, "benchmark": None,
                         "ensemble_of": [m["source"] for m in out[ENSEMBLE_KEY]["members"]]}
    return out


def same_weights(ck: dict[str, Any], state: dict[str, Any]) -> bool:
    """Whether loaded checkpoint ``ck`` holds exactly the networks of ensemble ``state``."""
    if not is_ensemble(ck):
        return False
    a = [ck["model"], *ck[ENSEMBLE_KEY]["models"]]
    b = [state["model"], *state[ENSEMBLE_KEY]["models"]]
    return len(a) == len(b) and all(
        x.keys() == y.keys() and all(torch.equal(x[k], y[k]) for k in x)
        for x, y in zip(a, b, strict=True))


def build_ensemble(paths: list[str], out: str | os.PathLike[str], *,
                   benchmark_rows: list[dict[str, Any]] | None = None,
                   benchmarked: str | os.PathLike[str] | None = None,
                   force: bool = False) -> dict[str, Any]:
    """Write the ensemble of checkpoints ``paths`` to ``out`` (see the module docstring).

    ``benchmark_rows`` (the policy rows of a ``cildrive benchmark`` report) are stored as
    ``recipe.benchmark``, only together with ``benchmarked``, the checkpoint file that
    report measured, which must hold exactly these networks (a :class:`CildriveError`
    otherwise). ``out`` is never overwritten without ``force``. Returns a summary."""
    out = Path(out)
    if out.is_dir():
        raise CildriveError(f"{out}: is a folder; give the .pt file to write")
    if out.exists() and not force:
        raise CildriveError(f"{out}: exists; pass --force to overwrite it")
    if (benchmark_rows is None) != (benchmarked is None):
        raise CildriveError("ensemble: benchmark rows need the checkpoint they measured")
    state = compose([os.fspath(p) for p in paths])
    if benchmarked is not None:
        if not same_weights(load_checkpoint(benchmarked), state):
            raise CildriveError(f"{benchmarked}: the benchmarked checkpoint does not hold "
                                f"these members' networks: its rows are not this ensemble's")
        if "recipe" in state:
            state["recipe"]["benchmark"] = benchmark_rows
    save_checkpoint(out, state)
    return {"path": str(out), "members": len(paths), "bytes": out.stat().st_size,
            "benchmark_rows": None if benchmark_rows is None else len(benchmark_rows)}
