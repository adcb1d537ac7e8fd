"""Writing ensemble checkpoints: ``cildrive ensemble A.pt B.pt [...] -o E.pt``.

The format and the predictor's rule are :mod:`cildrive.policy.ensemble`'s; this module
checks that the members agree, merges what they carry (provenance above all, so that
leakage checks see every member's training episodes) and binds benchmark rows to the
weights they measured.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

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
from cildrive.policy.ensemble import (
    COMBINE,
    ENSEMBLE_KEY,
    IGNORED_MODEL_KEYS,
    KEEP_KEYS,
    SHARED_KEYS,
    is_ensemble,
    refuse_ensemble,
)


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
