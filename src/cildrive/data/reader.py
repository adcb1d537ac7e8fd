"""Reading datasets: the episodes that were committed, their frames, scenes and metadata.

:class:`Dataset` opens a file written by :class:`~cildrive.data.writer.DatasetWriter`,
checks it against :mod:`cildrive.data.format` and exposes only what was committed: the
``episodes`` rows whose checksum holds, in order, and the frames they cover. A file
whose writer was killed (its HDF5 consistency flag still set) is opened in SWMR read
mode, which HDF5 allows for such a file; ``clean`` tells the two apart. Any problem
raises :class:`~cildrive.core.errors.DatasetError` naming the file, the key and the reason.

A ``Dataset`` can be pickled (it reopens by path) and reopens itself after a fork, so a
torch ``DataLoader`` with worker processes can share one.
"""

from __future__ import annotations

import errno
import hashlib
import json
import logging
import math
import os
import re
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import h5py
import hdf5plugin  # noqa: F401  (registers the LZ4/Zstd/Blosc filters with HDF5)
import numpy as np

from cildrive.core.errors import DatasetError
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.data.format import (
    ADDED_FIELDS,
    EPISODE_DTYPE,
    FIELD_BY_NAME,
    FORMAT_NAME,
    FRAME_FIELDS,
    OUTCOME_NAMES,
    SCENE_DTYPE,
    SCHEMA_VERSION,
    describe_values,
    row_crc32,
    value_problem,
)
from cildrive.sim.scene import Scene
from cildrive.sim.scene_io import scene_from_yaml

try:
    import fcntl
except ImportError:  # not on POSIX
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

# what h5py raises for a damaged file (RuntimeError: e.g. a bad metadata checksum found
# while looking a name up)
H5_ERRORS = (OSError, RuntimeError, KeyError, ValueError, TypeError)
_FLAG_HINTS = ("already open for write", "consistency flag", "file is already open",
               "not already open for SWMR")


def open_h5(path: Path, mode: str = "r", *, lock_held: bool = False) -> tuple[h5py.File, bool]:
    """Open an HDF5 file, recovering one whose writer died; returns (file, was it clean).

    A writer that dies leaves the superblock's consistency flags set. A SWMR writer's
    file opens in SWMR read mode as it is. Where the flags say "written, not in SWMR
    mode" (HDF5 2.0 was seen to leave that, rarely, for a SWMR writer's file: its data
    intact), and no live writer holds the file's lock, the flags are cleared as HDF5's
    ``h5clear -s`` would, and the file opens normally. ``lock_held``: the caller holds
    that lock (a writer resuming the file).
    """
    file = str(path)
    if not path.exists():
        raise DatasetError("no such file", file=file)
    if not path.is_file():
        raise DatasetError("not a file", file=file)
    if not h5py.is_hdf5(file):
        raise DatasetError("not an HDF5 file", file=file)
    try:
        return _h5(file, mode), True
    except OSError as exc:
        if not any(h in str(exc) for h in _FLAG_HINTS):
            raise open_error(exc, file) from None
    if mode == "r":
        try:
            return h5py.File(file, "r", swmr=True), False
        except OSError as exc:
            if "not already open for SWMR" not in str(exc):
                raise open_error(exc, file) from None
    try:
        fd = lock_file(path) if not lock_held else None
    except PermissionError:
        raise DatasetError("was not closed by its writer and is read-only here, so its "
                           "consistency flags cannot be cleared (h5clear -s)",
                           file=file) from None
    try:
        clear_status_flags(path)
    finally:
        if fd is not None:
            os.close(fd)
    log.warning("%s: was not closed by its writer; cleared its consistency flags", file)
    try:
        return _h5(file, mode), False
    except OSError as exc:
        raise open_error(exc, file) from None


def open_error(exc: OSError, file: str) -> DatasetError:
    """What HDF5's refusal to open ``file`` means, as one line.

    HDF5's texts are matched by whole phrases: its file lock ("unable to lock file,
    errno = 11"), a file shorter than its superblock says ("truncated file: eof = N, ...,
    stored_eof = M"); anything else is reported as corrupt, with HDF5's reason.
    """
    text = str(exc)
    if "unable to lock file" in text:
        if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK) or "errno = 11," in text:
            return DatasetError("is open for writing in another process (is a collection "
                                "still running?)", file=file)
        return DatasetError(f"cannot be locked on this file system ({_reason(exc)}); "
                            "HDF5_USE_FILE_LOCKING=FALSE turns HDF5's locking off",
                            file=file)
    if "truncated file" in text:
        m = re.search(r"\beof = (\d+).*\bstored_eof = (\d+)", text)
        size = f" ({m[1]} of its {m[2]} bytes are there)" if m else ""
        return DatasetError(f"is truncated{size}: an incomplete copy or download, or a "
                            "corrupt file", file=file)
    return DatasetError(f"is corrupt or not readable: {_reason(exc)}", file=file)


def _h5(file: str, mode: str) -> h5py.File:
    return h5py.File(file, "r") if mode == "r" else h5py.File(file, mode, libver="latest")


def lock_file(path: Path) -> int:
    """An open descriptor holding an exclusive lock on ``path``, or DatasetError.

    Linux open-file-description locks: released when the process dies (SIGKILL
    included), and independent of HDF5's own flock() and of other descriptors of the
    file, so a reader in the same process cannot drop it by closing its handle.
    """
    fd = os.open(path, os.O_RDWR)
    op = getattr(fcntl, "F_OFD_SETLK", None) if fcntl is not None else None
    if op is None:
        return fd  # no such locks here: one writer per file is then the user's to keep
    # struct flock: l_type, l_whence, l_start, l_len (0: to the end), l_pid
    request = struct.pack("hhqqi", fcntl.F_WRLCK, os.SEEK_SET, 0, 0, 0)
    try:
        fcntl.fcntl(fd, op, request)
    except OSError:
        os.close(fd)
        raise DatasetError("is being written by another process (is a collection still "
                           "running?)", file=str(path)) from None
    return fd


def _lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 ``hashlittle``: HDF5's metadata checksum."""
    m = 0xFFFFFFFF

    def rot(x: int, k: int) -> int:
        return ((x << k) | (x >> (32 - k))) & m

    n = len(data)
    a = b = c = (0xDEADBEEF + n + initval) & m
    i = 0
    while n > 12:
        x, y, z = struct.unpack_from("<III", data, i)
        a, b, c = (a + x) & m, (b + y) & m, (c + z) & m
        a = ((a - c) & m) ^ rot(c, 4)
        c = (c + b) & m
        b = ((b - a) & m) ^ rot(a, 6)
        a = (a + c) & m
        c = ((c - b) & m) ^ rot(b, 8)
        b = (b + a) & m
        a = ((a - c) & m) ^ rot(c, 16)
        c = (c + b) & m
        b = ((b - a) & m) ^ rot(a, 19)
        a = (a + c) & m
        c = ((c - b) & m) ^ rot(b, 4)
        b = (b + a) & m
        n -= 12
        i += 12
    if n == 0:
        return c
    x, y, z = struct.unpack("<III", data[i:] + bytes(12 - n))
    a, b, c = (a + x) & m, (b + y) & m, (c + z) & m
    c = ((c ^ b) - rot(b, 14)) & m
    a = ((a ^ c) - rot(c, 11)) & m
    b = ((b ^ a) - rot(a, 25)) & m
    c = ((c ^ b) - rot(b, 16)) & m
    a = ((a ^ c) - rot(c, 4)) & m
    b = ((b ^ a) - rot(a, 14)) & m
    return ((c ^ b) - rot(b, 24)) & m


def clear_status_flags(path: Path) -> None:
    """Zero the consistency flags of a version 2/3 superblock at offset 0 (``h5clear -s``)."""
    with open(path, "r+b") as f:
        sb = bytearray(f.read(_SUPERBLOCK_BYTES))
        ok = (len(sb) == _SUPERBLOCK_BYTES and sb[:8] == b"\x89HDF\r\n\x1a\n"
              and sb[8] in (2, 3) and sb[9] == 8
              and struct.unpack_from("<I", sb, 44)[0] == _lookup3(bytes(sb[:44])))
        if not ok:
            raise DatasetError("its superblock is not one cildrive writes (version 3, "
                               "checksummed) and cannot be recovered", file=str(path))
        sb[11] = 0
        struct.pack_into("<I", sb, 44, _lookup3(bytes(sb[:44])))
        f.seek(0)
        f.write(sb)
        f.flush()
        os.fsync(f.fileno())


_SUPERBLOCK_BYTES = 48  # signature .. root object header address, then the checksum


def _reason(exc: BaseException) -> str:
    """HDF5's (or h5py's) reason, without its "Unable to open" preamble, on one line."""
    msg = " ".join((exc.args[0] if isinstance(exc, KeyError) and exc.args
                    and isinstance(exc.args[0], str) else str(exc)).split())
    for prefix in ("Unable to synchronously open file", "Unable to synchronously open object",
                   "Unable to open file", "Can't synchronously read data",
                   "Unable to synchronously"):
        if msg.startswith(prefix):
            msg = msg[len(prefix):].strip(" ()") or msg
    return msg


def _json_attr(f: h5py.File, key: str, file: str) -> Any:
    try:
        raw = f.attrs[key]
    except KeyError:
        raise DatasetError("missing attribute", file=file, key=key) from None
    try:
        return json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
    except (ValueError, UnicodeDecodeError) as exc:
        raise DatasetError(f"not valid JSON ({exc})", file=file, key=key) from None


def _json_object(f: h5py.File, key: str, file: str) -> dict[str, Any]:
    value = _json_attr(f, key, file)
    if not isinstance(value, dict):
        raise DatasetError(f"must be a JSON object, got {type(value).__name__}", file=file,
                           key=key)
    return value


def _checked_file_attrs(attrs: dict[str, Any], file: str
                        ) -> tuple[tuple[int, int, int], tuple[str, ...]]:
    """The image shape and purpose order of ``file_json``, and its other values' types."""
    shape = attrs.get("image_shape")
    if not (isinstance(shape, list) and len(shape) == 3 and shape[2] == 3
            and all(type(v) is int and v >= 1 for v in shape)):
        raise DatasetError(f"must be [height, width, 3], got {_excerpt(shape)}", file=file,
                           key="file_json.image_shape")
    order = attrs.get("purpose_order")
    if order != list(PURPOSE_ORDER):
        raise DatasetError(f"{_excerpt(order)} is not this cildrive's purpose order "
                           f"{list(PURPOSE_ORDER)}", file=file, key="file_json.purpose_order")
    rate = attrs.get("frame_rate_hz")
    if not (isinstance(rate, int | float) and not isinstance(rate, bool)
            and math.isfinite(rate) and rate > 0):
        raise DatasetError(f"must be a positive number, got {_excerpt(rate)}", file=file,
                           key="file_json.frame_rate_hz")
    if not isinstance(attrs.get("compression"), str):
        raise DatasetError(f"must be a name, got {_excerpt(attrs.get('compression'))}",
                           file=file, key="file_json.compression")
    if not isinstance(attrs.get("history", []), list):
        raise DatasetError("must be a list", file=file, key="file_json.history")
    return (shape[0], shape[1], shape[2]), tuple(order)


def _excerpt(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, so that a message stays one short line."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class Dataset:
    """A recorded dataset, read-only. See ``docs/dataset.md`` for the format."""

    def __init__(self, path: str | os.PathLike[str], *, lock_held: bool = False):
        self.path = Path(path)
        self._lock_held = lock_held
        self._h5: h5py.File | None = None
        self._pid = -1
        self._load()

    # ------------------------------------------------------------------ opening
    def _load(self) -> None:
        f, self.clean = open_h5(self.path, lock_held=self._lock_held)
        self._h5, self._pid = f, os.getpid()
        file = str(self.path)
        try:
            self._validate(f, file)
        except DatasetError:
            f.close()
            raise
        except H5_ERRORS as exc:
            f.close()
            raise DatasetError(f"unreadable: {_reason(exc)}", file=file) from None

    def _validate(self, f: h5py.File, file: str) -> None:
        fmt = f.attrs.get("format")
        fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
        if fmt != FORMAT_NAME:
            raise DatasetError(f"not a cildrive dataset (format is {fmt!r}, expected "
                               f"{FORMAT_NAME!r})", file=file, key="format")
        raw = f.attrs.get("schema_version", -1)
        shown = raw.item() if isinstance(raw, np.generic) else raw
        version = int(shown) if np.ndim(raw) == 0 and np.asarray(raw).dtype.kind in "iu" \
            else -1
        if not 1 <= version <= SCHEMA_VERSION:
            raise DatasetError(f"schema version {_excerpt(shown)} is not one this "
                               f"cildrive reads (1..{SCHEMA_VERSION}); upgrade cildrive",
                               file=file, key="schema_version")
        self.schema_version = version
        self.metadata: dict[str, Any] = _json_object(f, "metadata_json", file)
        self.attrs: dict[str, Any] = _json_object(f, "file_json", file)
        self.image_shape, self.purpose_order = _checked_file_attrs(self.attrs, file)
        extents = {}
        self.missing_fields: frozenset[str] = frozenset(
            n for n in ADDED_FIELDS if f"frames/{n}" not in f)
        for fld in FRAME_FIELDS:
            key = f"frames/{fld.name}"
            if fld.name in self.missing_fields:
                continue  # written before the field was added
            if key not in f:
                raise DatasetError("missing dataset", file=file, key=key)
            ds = f[key]
            shape = self.image_shape if fld.name == "image" else fld.shape
            if ds.dtype != np.dtype(fld.dtype) or tuple(ds.shape[1:]) != tuple(shape):
                raise DatasetError(f"expected {fld.dtype} frames of shape {tuple(shape)}, "
                                   f"found {ds.dtype} {tuple(ds.shape[1:])}",
                                   file=file, key=key)
            extents[fld.name] = ds.shape[0]
        for key, dtype in (("episodes", EPISODE_DTYPE), ("scenes/table", SCENE_DTYPE)):
            if key not in f:
                raise DatasetError("missing dataset", file=file, key=key)
            if f[key].dtype != dtype:
                raise DatasetError(f"unexpected row type {f[key].dtype}", file=file, key=key)
        self._scenes = self._committed_scenes(f, file)
        self.episodes = self._committed_episodes(f, file, min(extents.values()))
        self.num_episodes = len(self.episodes)
        self.num_frames = int(self.episodes["start"][-1] + self.episodes["length"][-1]) \
            if self.num_episodes else 0

    def _committed_scenes(self, f: h5py.File, file: str) -> np.ndarray:
        table = f["scenes/table"][()]
        size = f["scenes/yaml_bytes"].shape[0]
        n = len(table)
        # only the last row can be torn: the writer appends one scene at a time
        if n and not self._scene_row_ok(f, table[-1], size):
            n -= 1
        for i in range(n):
            if table[i]["offset"] + table[i]["length"] > size:
                raise DatasetError("points past the end of scenes/yaml_bytes", file=file,
                                   key=f"scenes/table[{i}]")
            try:
                bytes(table[i]["name"]).decode()
            except UnicodeDecodeError:
                raise DatasetError("the scene's name is not UTF-8: the file is corrupt",
                                   file=file, key=f"scenes/table[{i}].name") from None
        return table[:n]

    @staticmethod
    def _scene_row_ok(f: h5py.File, row: np.void, size: int) -> bool:
        off, length = int(row["offset"]), int(row["length"])
        if length <= 0 or off < 0 or off + length > size:
            return False
        raw = f["scenes/yaml_bytes"][off:off + length].tobytes()
        return hashlib.sha256(raw).hexdigest().encode() == bytes(row["sha256"])

    def _committed_episodes(self, f: h5py.File, file: str, frames: int) -> np.ndarray:
        rows = f["episodes"][()]
        end, n = 0, 0
        for i, row in enumerate(rows):
            ok = (int(row["row_crc32"]) == row_crc32(row) and row["length"] >= 1
                  and int(row["start"]) == end)
            if not ok:
                if i == len(rows) - 1:
                    break  # the row being written when the writer stopped
                raise DatasetError("bad row before the last one (checksum or start does "
                                   "not match): the file is corrupt", file=file,
                                   key=f"episodes[{i}]")
            end += int(row["length"])
            if end > frames:
                raise DatasetError(f"ends at frame {end} but the frames datasets hold only "
                                   f"{frames}: the file is truncated or corrupt",
                                   file=file, key=f"episodes[{i}]")
            if not 0 <= row["scene_index"] < len(self._scenes):
                raise DatasetError(f"scene_index {row['scene_index']} is not a stored scene",
                                   file=file, key=f"episodes[{i}]")
            n += 1
        self._check_episode_values(rows[:n], file)
        return rows[:n]

    @staticmethod
    def _check_episode_values(rows: np.ndarray, file: str) -> None:
        """The committed rows' codes and numbers (a row's checksum does not vouch for them)."""
        checks = (
            ("outcome", ~np.isin(rows["outcome"], np.arange(len(OUTCOME_NAMES))),
             "is not an outcome code (" + ", ".join(
                 f"{i} {name}" for i, name in enumerate(OUTCOME_NAMES)) + ")"),
            ("noise", ~np.isin(rows["noise"], (0, 1)), "is not 0 or 1"),
            ("route_length_m", ~(np.isfinite(rows["route_length_m"])
                                 & (rows["route_length_m"] >= 0)),
             "is not a finite length >= 0"),
        )
        for name, bad, why in checks:
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise DatasetError(f"{_excerpt(rows[name][i].item())} {why}", file=file,
                                   key=f"episodes[{i}].{name}")

    @property
    def _file(self) -> h5py.File:
        if self._h5 is None or self._pid != os.getpid():
            # after a fork (DataLoader workers) each process needs its own handle
            self._h5, _ = open_h5(self.path)
            self._pid = os.getpid()
        return self._h5

    def close(self) -> None:
        if self._h5 is not None and self._pid == os.getpid():
            self._h5.close()
        self._h5 = None

    def __enter__(self) -> Dataset:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_h5"], state["_pid"] = None, -1
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def __len__(self) -> int:
        return self.num_frames

    def __repr__(self) -> str:
        return (f"Dataset({str(self.path)!r}: {self.num_episodes} episodes, "
                f"{self.num_frames} frames, {len(self._scenes)} scenes)")

    # ------------------------------------------------------------------ reading
    def _read(self, name: str, sel: Any) -> np.ndarray:
        try:
            return self._file[f"frames/{name}"][sel]
        except H5_ERRORS as exc:
            raise DatasetError(f"cannot read (the file is corrupt?): {_reason(exc)}",
                               file=str(self.path), key=f"frames/{name}") from None

    def _episode_range(self, episode: int) -> slice:
        if not -self.num_episodes <= episode < self.num_episodes:
            raise DatasetError(f"no episode {episode} (the file has {self.num_episodes})",
                               file=str(self.path), key="episodes")
        row = self.episodes[episode]
        return slice(int(row["start"]), int(row["start"] + row["length"]))

    def frames(self, episode: int, fields: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """The frames of one episode: field name -> array with the frames on axis 0."""
        sel = self._episode_range(episode)
        return {name: self._column(name, sel) for name in self._fields(fields)}

    def field(self, name: str) -> np.ndarray:
        """One field over every committed frame (the image field loads every image)."""
        self.require(name)
        return self._column(name, slice(0, self.num_frames))

    def _column(self, name: str, sel: slice) -> np.ndarray:
        out = self._read(name, sel)
        self._check_values(name, out, sel.start or 0)
        return out.astype(bool) if name == "crashed" else out

    def _check_values(self, name: str, values: np.ndarray, first: int) -> None:
        """Refuse frames ``first ..`` of field ``name`` whose values break the format."""
        problem = value_problem(name, values)
        if problem is None and name in ("episode_index", "frame_index"):
            # each frame must name its own episode, and count from 0 within it
            index = np.arange(first, first + len(values))
            ep = np.searchsorted(self.episodes["start"], index, side="right") - 1
            want = ep if name == "episode_index" else index - self.episodes["start"][ep]
            bad = values != want
            if bad.any():
                problem = bad, "does not match the episodes table"
        if problem is None:
            return
        at, what = describe_values(values, *problem)
        frame = first + at
        e = int(np.searchsorted(self.episodes["start"], frame, side="right")) - 1
        raise DatasetError(f"episode {e}, frame {frame - int(self.episodes['start'][e])}: "
                           f"{what}", file=str(self.path), key=f"frames/{name}")

    def _fields(self, fields: Sequence[str] | None) -> list[str]:
        if fields is None:
            return [f.name for f in FRAME_FIELDS if f.name not in self.missing_fields]
        names = list(fields)
        for n in names:
            if n not in FIELD_BY_NAME:
                raise DatasetError(f"unknown field {n!r}", file=str(self.path), key="frames")
            self.require(n)
        return names

    def has_field(self, name: str) -> bool:
        """Whether the file holds field ``name`` (files written before a field was added
        lack it: :data:`~cildrive.data.format.ADDED_FIELDS`)."""
        return name in FIELD_BY_NAME and name not in self.missing_fields

    def require(self, name: str) -> None:
        """Refuse, with one clear message, a field this file was written without."""
        if name in self.missing_fields:
            raise DatasetError("the file has no such field: it was written by a cildrive "
                               "from before the field was added; collect it again to get "
                               "it", file=str(self.path), key=f"frames/{name}")

    def frame(self, index: int, fields: Sequence[str] | None = None) -> dict[str, Any]:
        """One frame by its global index: the image array and the scalar fields."""
        i = self._global(index)
        return {name: self._column(name, slice(i, i + 1))[0] for name in self._fields(fields)}

    def images(self, indices: int | slice | Sequence[int] | np.ndarray) -> np.ndarray:
        """Images by global frame index (in the order given), e.g. for a torch Dataset."""
        if isinstance(indices, slice):
            start, stop, step = indices.indices(self.num_frames)
            return self._read("image", slice(start, stop, step))
        if isinstance(indices, int | np.integer):
            return self._read("image", self._global(int(indices)))
        idx = np.asarray([self._global(int(i)) for i in np.asarray(indices).ravel()], np.int64)
        if len(idx) == 0:
            return np.zeros((0, *self.image_shape), np.uint8)
        uniq, inverse = np.unique(idx, return_inverse=True)
        return self._read("image", uniq)[inverse]

    def _global(self, index: int) -> int:
        i = index + self.num_frames if index < 0 else index
        if not 0 <= i < self.num_frames:
            raise DatasetError(f"no frame {index} (the file has {self.num_frames})",
                               file=str(self.path), key="frames")
        return i

    # ------------------------------------------------------------------ episodes, scenes
    def episode(self, index: int) -> dict[str, Any]:
        """One episode's row as plain values (outcome and scene by name)."""
        self._episode_range(index)
        row = self.episodes[index]
        key = [int(k) for k in row["spawn_key"] if k >= 0]
        return {
            "episode": index % self.num_episodes, "start": int(row["start"]),
            "length": int(row["length"]), "run_id": int(row["run_id"]),
            "scene_index": int(row["scene_index"]),
            "scene": self.scene_names[int(row["scene_index"])],
            "outcome": OUTCOME_NAMES[int(row["outcome"])], "noise": bool(row["noise"]),
            "route_length_m": float(row["route_length_m"]),
            "seed_entropy": int(row["seed_entropy"]), "spawn_key": tuple(key),
        }

    def completed_runs(self) -> frozenset[int]:
        """The run ids of every committed episode."""
        return frozenset(int(r) for r in self.episodes["run_id"])

    @property
    def num_scenes(self) -> int:
        return len(self._scenes)

    @property
    def scene_names(self) -> list[str]:
        return [bytes(r["name"]).decode() for r in self._scenes]

    def scene_sha256(self, index: int) -> str:
        return bytes(self._scene_row(index)["sha256"]).decode()

    def _scene_row(self, index: int) -> np.void:
        if not 0 <= index < len(self._scenes):
            raise DatasetError(f"no scene {index} (the file has {len(self._scenes)})",
                               file=str(self.path), key="scenes/table")
        return self._scenes[index]

    def scene_yaml(self, index: int) -> str:
        """The scene's YAML text as embedded (checked against its SHA-256)."""
        row = self._scene_row(index)
        off, length = int(row["offset"]), int(row["length"])
        try:
            raw = self._file["scenes/yaml_bytes"][off:off + length].tobytes()
        except H5_ERRORS as exc:
            raise DatasetError(f"cannot read (the file is corrupt?): {_reason(exc)}",
                               file=str(self.path), key="scenes/yaml_bytes") from None
        if hashlib.sha256(raw).hexdigest().encode() != bytes(row["sha256"]):
            raise DatasetError("scene text does not match its checksum: the file is corrupt",
                               file=str(self.path), key=f"scenes/table[{index}]")
        return raw.decode("utf-8")

    def scene(self, index: int) -> Scene:
        """The embedded scene, re-created (and validated) from its YAML text."""
        return scene_from_yaml(self.scene_yaml(index), file=f"{self.path}:scenes[{index}]")


def open_dataset(path: str | os.PathLike[str]) -> Dataset:
    """Open a dataset for reading; raises :class:`~cildrive.core.errors.DatasetError`."""
    return Dataset(path)
