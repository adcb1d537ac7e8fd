"""Where training data came from: each dataset's episodes by scene content, seed and run.

An episode's identity (``docs/dataset.md``, "Episode identity") is the SHA-256 of its
scene's YAML text (:func:`cildrive.sim.scene_io.scene_digest`), the root seed of its
collection (``seed_entropy``) and its run id within that scene's seeding (the last entry
of its ``spawn_key``): run ``r`` of ``collect --seed S`` and run ``r`` of ``evaluate
--seed S`` in the same scene draw from one ``SeedSequence(S).spawn(n)[r]``.

:func:`dataset_provenance` summarises one dataset compactly (episodes grouped by scene and
seed, run ids as ``[first, last]`` ranges); :func:`merge_provenance` unites several (the
``--data`` files of a training run and the provenance its ``train.init_from`` checkpoint
carries); :func:`check_provenance` validates one read from a file;
:func:`identity_runs` gives the run ids of one (scene, seed). Plain JSON values only, so a
checkpoint holding one still loads with ``torch.load(..., weights_only=True)``.
(Not to be confused with :mod:`cildrive.core.provenance`, the code version.)
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NoReturn

from cildrive.core.errors import CheckpointError, DatasetError
from cildrive.data.reader import Dataset

PROVENANCE_SCHEMA = "cildrive.data-provenance/1"


def compact_ranges(values: Iterable[int]) -> list[list[int]]:
    """Sorted ``[first, last]`` ranges (inclusive) covering exactly ``values``."""
    out: list[list[int]] = []
    for v in sorted({int(v) for v in values}):
        if out and v == out[-1][1] + 1:
            out[-1][1] = v
        else:
            out.append([v, v])
    return out


def format_ranges(values: Iterable[int]) -> str:
    """``"0-11, 15"``: run ids for a message."""
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in compact_ranges(values))


def in_ranges(value: int, ranges: Sequence[Sequence[int]]) -> bool:
    return any(a <= value <= b for a, b in ranges)


def episodes_digest(ds: Dataset) -> str:
    """SHA-256 of a dataset's committed episodes table (``data_report.json`` has it too)."""
    return hashlib.sha256(ds.episodes.tobytes()).hexdigest()


def dataset_provenance(ds: Dataset) -> dict[str, Any]:
    """One dataset: its path, episode count, episodes-table digest and episode groups.

    A group is ``{"scene", "scene_sha256", "seed_entropy", "runs"}`` (plus
    ``"spawn_prefix"`` for spawn keys longer than one entry, which no cildrive command
    writes); episodes without a spawn key are counted in ``"unidentified"``.
    """
    groups: dict[tuple[int, int, tuple[int, ...]], list[int]] = {}
    unidentified = 0
    for row in ds.episodes:
        key = [int(k) for k in row["spawn_key"] if k >= 0]
        if not key:
            unidentified += 1
            continue
        ident = (int(row["scene_index"]), int(row["seed_entropy"]), tuple(key[:-1]))
        groups.setdefault(ident, []).append(key[-1])
    names = ds.scene_names
    out_groups = []
    for (scene, seed, prefix), runs in sorted(groups.items()):
        g: dict[str, Any] = {"scene": names[scene], "scene_sha256": ds.scene_sha256(scene),
                             "seed_entropy": seed, "runs": compact_ranges(runs)}
        if prefix:
            g["spawn_prefix"] = list(prefix)
        out_groups.append(g)
    return {"path": str(ds.path), "episodes_sha256": episodes_digest(ds),
            "num_episodes": int(ds.num_episodes), "unidentified": unidentified,
            "episodes": out_groups}


def merge_provenance(datasets: Sequence[Mapping[str, Any]],
                     inherited: Sequence[Mapping[str, Any] | None] = (),
                     inherited_from: Sequence[str] = ()) -> dict[str, Any]:
    """The provenance of a run trained on ``datasets`` (from :func:`dataset_provenance`),
    starting from checkpoints whose provenances are ``inherited`` (None: unknown).

    A dataset is listed once (by its episodes digest), whichever way it arrives;
    ``unknown`` names the inherited checkpoints (``inherited_from``) that had none, and
    carries on what they themselves did not know.
    """
    everything: list[Mapping[str, Any]] = []  # the earlier rounds' data first
    unknown: list[str] = []
    for i, prov in enumerate(inherited):
        if prov is None:
            unknown.append(inherited_from[i] if i < len(inherited_from) else "?")
            continue
        unknown += [u for u in prov.get("unknown", []) if u not in unknown]
        everything += prov["datasets"]
    seen: set[str] = set()
    merged: list[dict[str, Any]] = []
    for d in [*everything, *datasets]:
        if d["episodes_sha256"] not in seen:
            seen.add(d["episodes_sha256"])
            merged.append(dict(d))
    return {"schema": PROVENANCE_SCHEMA, "datasets": merged, "unknown": unknown}


def identity_runs(provenance: Mapping[str, Any], scene_sha256: str, seed: int) -> set[int]:
    """The run ids of training episodes recorded in scene content ``scene_sha256`` with
    root seed ``seed`` (those evaluation runs of that seed would repeat)."""
    runs: set[int] = set()
    for d in provenance["datasets"]:
        for g in d["episodes"]:
            if g["scene_sha256"] == scene_sha256 and g["seed_entropy"] == int(seed) \
                    and not g.get("spawn_prefix"):
                for a, b in g["runs"]:
                    runs.update(range(a, b + 1))
    return runs


def check_provenance(value: Any, *, file: str | None = None, key: str = "data_provenance",
                     error: type[DatasetError | CheckpointError] = DatasetError
                     ) -> dict[str, Any]:
    """``value`` if it is a provenance of :data:`PROVENANCE_SCHEMA`; else ``error`` naming
    ``file``, the key path and the reason."""
    def fail(where: str, why: str) -> NoReturn:
        raise error(why, file=file, key=f"{key}{where}")

    if not isinstance(value, dict) or value.get("schema") != PROVENANCE_SCHEMA:
        fail(".schema", f"not a provenance of schema {PROVENANCE_SCHEMA!r}")
    if not isinstance(value.get("datasets"), list):
        fail(".datasets", "must be a list")
    if not (isinstance(value.get("unknown", []), list)
            and all(isinstance(u, str) for u in value.get("unknown", []))):
        fail(".unknown", "must be a list of checkpoint paths")
    for i, d in enumerate(value["datasets"]):
        if not (isinstance(d, dict) and isinstance(d.get("episodes_sha256"), str)
                and isinstance(d.get("episodes"), list)):
            fail(f".datasets[{i}]", "must have episodes_sha256 and a list of episodes")
        for j, g in enumerate(d["episodes"]):
            where = f".datasets[{i}].episodes[{j}]"
            ok = (isinstance(g, dict) and isinstance(g.get("scene_sha256"), str)
                  and type(g.get("seed_entropy")) is int and isinstance(g.get("runs"), list)
                  and all(isinstance(r, list) and len(r) == 2
                          and all(type(v) is int for v in r) and r[0] <= r[1]
                          for r in g["runs"]))
            if not ok:
                fail(where, "must have scene_sha256, an integer seed_entropy and runs as "
                     "[first, last] integer pairs")
    return value

