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
config but its dropout): :func:`cildrive.pipelines.ensemble.build_ensemble` refuses
others with the key that differs.
Training cannot start from an ensemble (``train.init_from``, ``--resume``) and
``cildrive export --onnx`` exports single networks only: both refuse one by name.
``cildrive ensemble A.pt B.pt -o E.pt`` builds one (:mod:`cildrive.pipelines.ensemble`).
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

from cildrive.core.errors import CheckpointError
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


def refuse_ensemble(ck: dict[str, Any], file: str, what: str) -> None:
    """A :class:`CheckpointError` where ``what`` needs a single network."""
    if is_ensemble(ck):
        sources = ", ".join(str(m.get("source")) for m in ck[ENSEMBLE_KEY]["members"])
        raise CheckpointError(f"an ensemble of {ensemble_size(ck)} networks: {what} takes "
                              f"one network; use one of its members ({sources})",
                              file=file, key=ENSEMBLE_KEY)
