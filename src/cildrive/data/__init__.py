"""Datasets: the recording format, its writer and reader, and tools to look at the data.

``docs/dataset.md`` describes the file format; :mod:`cildrive.data.format` holds its
field table.
"""

from __future__ import annotations

from cildrive.data.format import (
    FRAME_FIELDS,
    SCHEMA_VERSION,
    EpisodeBuffer,
    EpisodeData,
    Outcome,
)
from cildrive.data.reader import Dataset, open_dataset
from cildrive.data.shards import merge_shards
from cildrive.data.writer import DatasetWriter, RolloutRecorder, WriteMode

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
