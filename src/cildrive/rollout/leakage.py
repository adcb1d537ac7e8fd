"""Leakage: evaluation runs that would drive a training episode again.

Run ``r`` of root seed ``S`` in a scene is the same episode whether ``collect`` or
``evaluate`` drives it (both draw from ``SeedSequence(S).spawn(n)[r]``). A checkpoint
records which episodes it was trained on (``data_provenance``, :mod:`cildrive.data.provenance`:
scene content hash, seed, run ids); :func:`check_runs` gives the runs of an evaluation
that repeat one of them, and :func:`assess` what ``evaluate`` reports and prints
(``report.json``'s ``leakage``; ``docs/evaluation.md``, "Leakage"). With ``--strict``,
:meth:`LeakageCheck.enforce` refuses such an evaluation before anything is driven
(:class:`LeakageError`), and one whose training data is not (wholly) known.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from cildrive.core.errors import CheckpointError, CildriveError
from cildrive.data.provenance import check_provenance, format_ranges, identity_runs
from cildrive.policy.checkpoint import read_provenance
from cildrive.sim.scene import Scene
from cildrive.sim.scene_io import scene_digest

SHA_SHOWN = 8  # hex digits of a scene hash in a message


class LeakageError(CildriveError):
    """An evaluation refused (``--strict``): its runs would repeat training episodes, or
    the checkpoint's training data is not known."""


def check_runs(provenance: Mapping[str, Any] | None, scene: Scene, seed: int,
               run_ids: Iterable[int]) -> list[int]:
    """The run ids among ``run_ids`` (sorted) that repeat a training episode of
    ``provenance``: same scene content (:func:`~cildrive.sim.scene_io.scene_digest`),
    same root ``seed``, same run. ``[]`` for ``provenance=None`` (unknown: see
    :func:`assess` to tell the two apart)."""
    if provenance is None:
        return []
    trained = identity_runs(provenance, scene_digest(scene), int(seed))
    return sorted({int(r) for r in run_ids} & trained)


@dataclass(frozen=True)
class LeakageCheck:
    """The outcome of :func:`assess`: ``checked`` (the training data was known),
    ``repeated_runs``, a ``note`` for the report, ``message`` (the line ``evaluate``
    prints on stderr, or None) and ``complete`` (the data was wholly known)."""

    checked: bool
    repeated_runs: list[int] = field(default_factory=list)
    note: str = ""
    message: str | None = None
    complete: bool = False
    refusal: str | None = None  # why --strict refuses; None: it does not

    def to_json(self) -> dict[str, Any]:
        """``report.json``'s ``leakage``."""
        return {"checked": self.checked, "repeated_runs": list(self.repeated_runs),
                "note": self.note}

    def enforce(self, strict: bool) -> None:
        """Raise :class:`LeakageError` under ``strict`` where this check refuses."""
        if strict and self.refusal is not None:
            raise LeakageError(f"evaluate --strict: {self.refusal}")


def assess(provenance: Mapping[str, Any] | None, scene: Scene, seed: int,
           run_ids: Iterable[int], *, source: str) -> LeakageCheck:
    """Check the runs ``run_ids`` of ``seed`` in ``scene`` against ``provenance``, the
    training data of ``source`` (the checkpoint's path, for messages)."""
    runs = sorted({int(r) for r in run_ids})
    if provenance is None:
        note = (f"{source} records no training-data provenance (written before cildrive "
                f"kept it): whether runs repeat training episodes is unknown")
        return LeakageCheck(checked=False, note=note, message=f"note: {note}",
                            refusal=f"{note}; drop --strict, or retrain to record it")
    repeated = check_runs(provenance, scene, seed, runs)
    unknown = list(provenance.get("unknown", []))
    partly = (f"; the data of {', '.join(unknown)} (which it started from) is unknown"
              if unknown else "")
    if repeated:
        what = (f"{len(repeated)} of {len(runs)} runs repeat training episodes of {source} "
                f"(scene {scene.name} sha256 {scene_digest(scene)[:SHA_SHOWN]}.., seed "
                f"{int(seed)}, runs {format_ranges(repeated)})")
        return LeakageCheck(checked=True, repeated_runs=repeated, note=what + partly,
                            message=f"warning: {what}; pick another --seed",
                            complete=not unknown, refusal=f"{what}; pick another --seed")
    note = f"no run repeats a training episode of {source}" + partly
    return LeakageCheck(checked=True, note=note, message=f"note: {note}" if unknown else None,
                        complete=not unknown,
                        refusal=f"{note}; drop --strict" if unknown else None)


def assess_checkpoint(checkpoint: str | os.PathLike[str] | None, scene: Scene, seed: int,
                      run_ids: Iterable[int], *, driver: str) -> LeakageCheck:
    """:func:`assess` for what ``evaluate`` drives: the learned policy of ``checkpoint``
    (its ``data_provenance`` read and checked), or a driver not trained on data."""
    if checkpoint is None:
        why = ("the expert is not trained on recorded data" if driver == "expert" else
               "no checkpoint file to read the training data's provenance from")
        if driver == "expert":
            return LeakageCheck(checked=False, note=why, complete=True)
        return LeakageCheck(checked=False, note=why, message=f"note: {why}",
                            refusal=f"{why}; pass the checkpoint's path")
    path = os.fspath(checkpoint)
    provenance = read_provenance(path)
    if provenance is not None:
        check_provenance(provenance, file=path, error=CheckpointError)
    return assess(provenance, scene, seed, run_ids, source=path)
