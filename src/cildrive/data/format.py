"""The dataset format: field names, dtypes, units and the schema version, written once.

The writer, the reader and ``docs/dataset.md`` all follow the tables here. A dataset is
one HDF5 file (schema version :data:`SCHEMA_VERSION`):

* ``frames/<field>``: one flat, extendible dataset per field of :data:`FRAME_FIELDS`,
  every frame of every episode one after another (10 Hz);
* ``episodes``: one compound row per finished episode (:data:`EPISODE_DTYPE`); a row
  is written last, so it is the commit marker of its episode;
* ``scenes/yaml_bytes`` and ``scenes/table``: every scene once, as UTF-8 YAML text, and
  episodes refer to their scene by index;
* root attributes: the metadata (configs, seeds, code version, command line) as JSON.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import hdf5plugin
import numpy as np

from cildrive.core.errors import DatasetError
from cildrive.core.outcomes import ENDED, OUTCOME_NAMES, Outcome
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.core.units import FULL_LOCK_WHEEL_DEG

FORMAT_NAME = "cildrive-dataset"
SCHEMA_VERSION = 1
FRAME_RATE_HZ = 10.0
STEER_NORM_WHEEL_DEG = FULL_LOCK_WHEEL_DEG  # [deg] full lock: normalised steering 1.0
MAX_SPAWN_KEY = 4  # spawn-key entries kept per episode; unused entries are -1
SCENE_NAME_BYTES = 128
NORM_TOLERANCE = 1e-6  # steering labels may exceed full lock by this share (rounding)

@dataclass(frozen=True)
class Field:
    """One per-frame field: its dataset name, dtype, shape of one frame, unit and meaning."""

    name: str
    dtype: str
    unit: str
    doc: str
    shape: tuple[int, ...] = ()  # per frame; the image's is filled in from the file
    added: bool = False  # added after the first files: a file may lack it (see ADDED_FIELDS)


FRAME_FIELDS: tuple[Field, ...] = (
    Field("image", "uint8", "RGB 0..255", "front camera, row 0 at the top", (-1, -1, 3)),
    Field("steer_label_wheel_deg", "float32", "deg",
          "the expert's clean steering command at the steering wheel, positive left"),
    Field("steer_label_norm", "float32", "1",
          f"steer_label_wheel_deg / {STEER_NORM_WHEEL_DEG:g}, in -1..1 (written by the writer)"),
    Field("purpose", "int8", "enum", "driving purpose, index into attribute purpose_order"),
    Field("speed_mps", "float32", "m/s", "vehicle speed"),
    Field("pose_x_m", "float64", "m", "rear-axle position, x east"),
    Field("pose_y_m", "float64", "m", "rear-axle position, y north"),
    Field("pose_yaw_rad", "float64", "rad", "heading, counter-clockwise from east"),
    Field("applied_steer_wheel_deg", "float32", "deg",
          "steering-wheel command the vehicle executed (after noise injection)"),
    Field("applied_target_speed_mps", "float32", "m/s", "target speed the vehicle executed"),
    Field("target_speed_label_mps", "float32", "m/s",
          "the expert's clean target speed: its speed rule, capped where it yields to a "
          "moving agent", added=True),
    Field("crashed", "uint8", "0/1", "1 on the frame a collision was detected"),
    Field("episode_index", "int32", "1", "row of this frame's episode in `episodes`"),
    Field("frame_index", "int32", "1", "frame number within the episode, from 0"),
    Field("time_s", "float64", "s", "time since the episode's start"),
)
FIELD_BY_NAME: dict[str, Field] = {f.name: f for f in FRAME_FIELDS}
# what a caller hands the writer; the rest the writer derives
DERIVED_FIELDS = ("steer_label_norm", "episode_index", "frame_index")
INPUT_FIELDS = tuple(f.name for f in FRAME_FIELDS if f.name not in DERIVED_FIELDS)
# Fields added after files of this schema version were first written. Older readers
# ignore them; this reader opens a file without them and refuses only a request for one.
ADDED_FIELDS = frozenset(f.name for f in FRAME_FIELDS if f.added)

EPISODE_DTYPE = np.dtype([
    ("start", "<i8"),  # global index of the episode's first frame
    ("length", "<i4"),  # frames in the episode (>= 1)
    ("run_id", "<i8"),  # the collector's run number; seeds derive from it
    ("scene_index", "<i4"),  # row in scenes/table
    ("outcome", "i1"),  # Outcome
    ("noise", "u1"),  # 1 if noise injection was on for this episode
    ("route_length_m", "<f8"),  # [m] length of the planned route
    ("seed_entropy", "<u8"),  # numpy SeedSequence entropy of the episode
    ("spawn_key", "<i8", (MAX_SPAWN_KEY,)),  # SeedSequence spawn key, padded with -1
    ("row_crc32", "<u4"),  # CRC-32 of the row's other bytes: a torn row never counts
])
SCENE_DTYPE = np.dtype([
    ("offset", "<i8"),  # [bytes] into scenes/yaml_bytes
    ("length", "<i8"),  # [bytes]
    ("name", f"S{SCENE_NAME_BYTES}"),  # the scene's name, UTF-8
    ("sha256", "S64"),  # hex digest of the YAML bytes: a torn scene never counts
])


def value_problem(name: str, values: np.ndarray) -> tuple[np.ndarray, str] | None:
    """Where a frame field's values break the format's rules: (mask of the bad ones, why).

    The one table of value rules: the writer refuses such frames and the reader refuses
    to hand them out. Vectorised; ``None`` when every value is fine.
    """
    v = np.asarray(values)
    if v.dtype.kind == "f":
        bad = ~np.isfinite(v)
        if bad.any():
            return bad, "is NaN or infinite"
    if name == "purpose":
        bad = ~np.isin(v, np.arange(len(PURPOSE_ORDER)))
        why = f"is not a driving-purpose code (0..{len(PURPOSE_ORDER) - 1})"
    elif name == "crashed":
        bad, why = ~np.isin(v, (0, 1)), "is not 0 or 1"
    elif name == "steer_label_wheel_deg":
        bad = np.abs(v.astype(np.float64)) > STEER_NORM_WHEEL_DEG * (1.0 + NORM_TOLERANCE)
        why = f"is beyond full lock (+-{STEER_NORM_WHEEL_DEG:g} deg)"
    elif name == "target_speed_label_mps":
        bad, why = v < 0, "is a negative target speed"
    elif name == "steer_label_norm":
        bad, why = np.abs(v.astype(np.float64)) > 1.0 + NORM_TOLERANCE, "is beyond +-1"
    else:
        return None
    return (bad, why) if bad.any() else None


def describe_values(values: np.ndarray, bad: np.ndarray, why: str) -> tuple[int, str]:
    """(index of the first bad value, ``"VALUE why (N of M values)"``) for a message."""
    first = int(np.flatnonzero(bad)[0])
    v = np.asarray(values).reshape(-1)[first]
    shown = f"{float(v):.6g}" if np.asarray(v).dtype.kind == "f" else str(v)
    return first, f"{shown} {why} ({int(bad.sum())} of {bad.size} values)"


def _field_offset(dtype: np.dtype, name: str) -> int:
    """[bytes] where field ``name`` of a structured dtype starts."""
    fields = dtype.fields
    if fields is None or name not in fields:
        raise TypeError(f"{dtype} has no field {name!r}")
    return int(fields[name][1])


_CRC_OFFSET = _field_offset(EPISODE_DTYPE, "row_crc32")  # the checksum covers what precedes


def row_crc32(row: np.void | np.ndarray) -> int:
    """The checksum an episode row carries over its other fields."""
    raw = np.asarray(row, EPISODE_DTYPE).tobytes()
    return zlib.crc32(raw[:_CRC_OFFSET]) & 0xFFFFFFFF


# ------------------------------------------------------------------------------ compression
def compression_options(name: str) -> dict[str, Any]:
    """h5py keyword arguments of the image compression ``name`` (see docs/dataset.md)."""
    choices: dict[str, Any] = {
        "lz4": lambda: dict(hdf5plugin.LZ4()),
        "zstd": lambda: dict(hdf5plugin.Zstd(clevel=1)),
        "blosc-lz4": lambda: dict(hdf5plugin.Blosc(cname="lz4", clevel=5,
                                                   shuffle=hdf5plugin.Blosc.NOSHUFFLE)),
        "gzip": lambda: {"compression": "gzip", "compression_opts": 1},
        "lzf": lambda: {"compression": "lzf"},
        "none": lambda: {},
    }
    if name not in choices:
        raise DatasetError(f"unknown compression {name!r}; one of {sorted(choices)}",
                           key="compression")
    return choices[name]()


COMPRESSIONS = ("lz4", "zstd", "blosc-lz4", "gzip", "lzf", "none")
DEFAULT_COMPRESSION = "lz4"
SCALAR_COMPRESSION: dict[str, Any] = {"compression": "gzip", "compression_opts": 1,
                                      "shuffle": True}
SCALAR_CHUNK_ROWS = 1024


# ------------------------------------------------------------------------------ episodes
@dataclass(frozen=True, kw_only=True)
class EpisodeData:
    """One finished episode: its frames stacked as arrays, and its per-episode fields.

    ``frames`` holds every name of :data:`INPUT_FIELDS`, each with the episode's frames on
    axis 0 (the image (T, H, W, 3) uint8; the others (T,)). The writer derives
    ``steer_label_norm``, ``episode_index`` and ``frame_index``.
    """

    run_id: int
    scene_index: int
    outcome: Outcome | str | int
    route_length_m: float
    noise: bool
    seed_entropy: int
    spawn_key: tuple[int, ...]
    frames: Mapping[str, np.ndarray]

    @property
    def length(self) -> int:
        return len(self.frames["image"]) if "image" in self.frames else 0


def parse_outcome(value: Outcome | str | int) -> Outcome:
    """An :class:`Outcome` from itself, its name or its value."""
    try:
        outcome = Outcome.parse(value)
    except (TypeError, ValueError):
        outcome = Outcome.RUNNING
    if outcome not in ENDED:
        raise DatasetError(f"unknown outcome {value!r}; one of {list(OUTCOME_NAMES)}",
                           key="outcome") from None
    return outcome


class EpisodeBuffer:
    """Collects one episode's frames step by step (e.g. from a rollout's ``on_step``).

    Images are copied into blocks allocated ``BLOCK`` frames at a time: one copy per
    frame into memory already mapped, instead of a fresh 130 kB array per frame.
    """

    BLOCK = 64  # frames per image block

    def __init__(self) -> None:
        self._clear()

    def _clear(self) -> None:
        self._cols: dict[str, list[Any]] = {n: [] for n in INPUT_FIELDS if n != "image"}
        self._blocks: list[np.ndarray] = []
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def add(self, **values: Any) -> None:
        """Append one frame; every name of :data:`INPUT_FIELDS` is required."""
        missing = set(INPUT_FIELDS) - set(values)
        extra = set(values) - set(INPUT_FIELDS)
        if missing or extra:
            raise DatasetError(f"frame fields: missing {sorted(missing)}, unknown {sorted(extra)}",
                               key="frames")
        image = np.asarray(values.pop("image"))
        k = self._n % self.BLOCK
        if k == 0:
            self._blocks.append(np.empty((self.BLOCK, *image.shape), image.dtype))
        block = self._blocks[-1]
        if image.shape != block.shape[1:] or image.dtype != block.dtype:
            raise DatasetError(f"image {image.dtype} {image.shape} differs from the episode's "
                               f"first, {block.dtype} {block.shape[1:]}", key="frames/image")
        block[k] = image
        for name, v in values.items():
            self._cols[name].append(v)
        self._n += 1

    def finish(self, **episode: Any) -> EpisodeData:
        """The episode with its frames stacked; the buffer is emptied."""
        if len(self._blocks) == 1:
            images = self._blocks[0][: self._n]
        else:
            images = np.concatenate(self._blocks)[: self._n] if self._blocks \
                else np.zeros((0, 1, 1, 3), np.uint8)
        frames = {"image": images, **{n: np.asarray(v, FIELD_BY_NAME[n].dtype)
                                      for n, v in self._cols.items()}}
        self._clear()
        return EpisodeData(frames=frames, **episode)


# ------------------------------------------------------------------------------ metadata
def first_difference(a: Any, b: Any, path: str = "") -> str | None:
    """The key path of the first place two JSON values differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            sub = f"{path}.{k}" if path else str(k)
            if k not in a or k not in b:
                return f"{sub}: file has {a.get(k, '<missing>')!r}, request has " \
                       f"{b.get(k, '<missing>')!r}"
            found = first_difference(a[k], b[k], sub)
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = first_difference(x, y, f"{path}[{i}]")
            if found:
                return found
        return None
    return None if a == b else f"{path or '<root>'}: file has {a!r}, request has {b!r}"


PURPOSE_ORDER_JSON = json.dumps(list(PURPOSE_ORDER))
