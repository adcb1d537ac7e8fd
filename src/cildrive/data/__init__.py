"""Datasets: the recording format, its writer and reader, and tools to look at the data.

``docs/dataset.md`` describes the file format; :mod:`cildrive.data.format` holds its
field table. Heavy dependencies (h5py) load when the writer or reader is imported.
"""

from __future__ import annotations

from cildrive.data.format import (
    FRAME_FIELDS,
    SCHEMA_VERSION,
    EpisodeBuffer,
    EpisodeData,
    Outcome,
)

__all__ = [
    "FRAME_FIELDS",
    "SCHEMA_VERSION",
    "Dataset",
    "DatasetWriter",
    "EpisodeBuffer",
    "EpisodeData",
    "Outcome",
    "RolloutRecorder",
    "WriteMode",
    "merge_shards",
    "open_dataset",
]


def __getattr__(name: str):  # type: ignore[no-untyped-def]
    if name in ("Dataset", "open_dataset"):
        from cildrive.data import reader

        return getattr(reader, name)
    if name in ("DatasetWriter", "RolloutRecorder", "WriteMode"):
        from cildrive.data import writer

        return getattr(writer, name)
    if name == "merge_shards":
        from cildrive.data import shards

        return shards.merge_shards
    raise AttributeError(name)
