"""File I/O every layer shares: atomic writes and the one conversion to JSON.

An artifact is written to a temporary file beside its destination and moved into place
only when complete, so a reader (or a crash) never sees half a file and a failed write
leaves the old file as it was. The temporary name keeps the destination's suffix, for
libraries that choose the format by it (PNG, MP4, ONNX).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import json
import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np


def file_sha256(path: str | os.PathLike[str]) -> str:
    """The sha256 of a file's bytes, hex (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def temp_path_for(path: str | os.PathLike[str]) -> Path:
    """The temporary name that :func:`atomic_path` uses for ``path`` (same folder)."""
    p = Path(path)
    return p.with_name(f".{p.stem}.{os.getpid()}.tmp{p.suffix}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path; on success it replaces ``path``, on any error it is removed."""
    dest = Path(path)
    tmp = temp_path_for(dest)
    try:
        yield tmp
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def to_jsonable(value: Any) -> Any:
    """Plain JSON values from dataclasses, enums, mappings, sequences, paths and numpy.

    The one NaN policy: a non-finite float (NaN, +-inf) becomes ``None`` (JSON null,
    "no value"), since JSON has no such numbers. Sets are sorted. Anything else raises
    :class:`TypeError` naming the type.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return to_jsonable(value.value)
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, set | frozenset):
        return [to_jsonable(v) for v in sorted(value)]
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"cannot convert a {type(value).__name__} to JSON")


def dumps_json(value: Any, *, indent: int | None = 2) -> str:
    """``value`` (through :func:`to_jsonable`) as JSON text, ending in a newline if indented."""
    text = json.dumps(to_jsonable(value), indent=indent, allow_nan=False)
    return text + "\n" if indent is not None else text


def canonical_json(value: Any) -> str:
    """Sorted, compact JSON: equal inputs give equal text."""
    return json.dumps(to_jsonable(value), sort_keys=True, separators=(",", ":"),
                      allow_nan=False)


def write_json(path: str | os.PathLike[str], value: Any, *, indent: int | None = 2) -> None:
    """Write ``value`` as JSON to ``path`` atomically."""
    write_text_atomic(path, dumps_json(value, indent=indent))
