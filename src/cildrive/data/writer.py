"""Writing datasets, crash-safe: every finished episode survives a SIGKILL.

The file is HDF5 in SWMR mode (single writer, multiple readers). HDF5 orders its
metadata writes in that mode so that a reader opening the file at *any* moment sees a
consistent file, and a process killed at any moment leaves the same state behind as the
one such a reader would see. On top of that each episode is committed in three steps:
its frames are appended to every ``frames/*`` dataset and flushed, then one row is
appended to ``episodes`` and flushed. A reader counts only the rows whose checksum
holds and ignores frames past the last one, so an episode is either wholly in the file
or not at all. Measurements and the alternatives tried are in ``docs/dataset.md``.

Modes: ``create`` refuses an existing path; ``force`` replaces it; ``resume`` continues
it (after checking that the request matches the file). A new file is built under a
temporary name and moved into place whole, so the path only ever holds a whole old file
or a valid new one: with ``create`` (and ``resume``) at once, with ``force`` when its
first episode is committed (or when the writer closes without an error): a forced
collection that fails before it has recorded anything leaves the old file as it was.

Merging worker shards is in :mod:`cildrive.data.shards`; synthetic episodes and the
writer benchmark in :mod:`cildrive.data.synthetic`.
"""

from __future__ import annotations

import enum
import logging
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import hdf5plugin  # noqa: F401  (registers the LZ4/Zstd/Blosc filters with HDF5)
import numpy as np

from cildrive.core.errors import DatasetError
from cildrive.core.io import canonical_json, to_jsonable
from cildrive.core.provenance import code_version
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.data.format import (
    DEFAULT_COMPRESSION,
    EPISODE_DTYPE,
    FIELD_BY_NAME,
    FORMAT_NAME,
    FRAME_FIELDS,
    FRAME_RATE_HZ,
    INPUT_FIELDS,
    MAX_SPAWN_KEY,
    OUTCOME_NAMES,
    SCALAR_CHUNK_ROWS,
    SCALAR_COMPRESSION,
    SCENE_DTYPE,
    SCENE_NAME_BYTES,
    SCHEMA_VERSION,
    STEER_NORM_WHEEL_DEG,
    EpisodeBuffer,
    EpisodeData,
    compression_options,
    describe_values,
    first_difference,
    parse_outcome,
    row_crc32,
    value_problem,
)
from cildrive.data.reader import Dataset, lock_file
from cildrive.sim.scene_io import scene_text_digest, scene_to_yaml

log = logging.getLogger(__name__)

RESUME_KEYS = ("configs", "seeds")  # metadata that must match for --resume and merging


class WriteMode(enum.StrEnum):
    CREATE = "create"  # the path must not exist
    FORCE = "force"  # replace whatever is at the path (when the new file is in place)
    RESUME = "resume"  # continue the file at the path (or create it if there is none)


def _scene_yaml(scene: Any) -> tuple[str, str]:
    """(name, YAML text) of a Scene, or of ``(name, text)`` already serialised.

    The text's :func:`~cildrive.sim.scene_io.scene_text_digest` is the scene's stored
    SHA-256; for a Scene that is :func:`~cildrive.sim.scene_io.scene_digest`, which
    evaluation recomputes (``docs/dataset.md``, "Episode identity").
    """
    if isinstance(scene, tuple):
        return scene
    return scene.name, scene_to_yaml(scene)


def _tmp_path(path: Path, tag: str = "tmp") -> Path:
    return path.with_name(f".{path.name}.{tag}-{os.getpid()}")


def _move_no_clobber(tmp: Path, path: Path, reason: str) -> None:
    """Rename ``tmp`` to ``path`` unless ``path`` exists (atomically where links work)."""
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise DatasetError(reason, file=str(path)) from None
    except OSError:  # a file system without hard links: check, then rename
        if path.exists():
            raise DatasetError(reason, file=str(path)) from None
        os.replace(tmp, path)
        return
    os.unlink(tmp)


class DatasetWriter:
    """Appends finished episodes to a dataset file; see the module docstring.

    ``metadata`` is the caller's: at least ``configs`` (name -> dict) and ``seeds``;
    anything JSON-able may be added (``command_line`` defaults to ``sys.argv``).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        metadata: Mapping[str, Any],
        image_shape: Sequence[int] = (120, 360, 3),
        mode: WriteMode | str = WriteMode.CREATE,
        scenes: Iterable[Any] = (),
        compression: str = DEFAULT_COMPRESSION,
        durable: bool = False,
    ):
        self.path = Path(path)
        self.mode = WriteMode(mode)
        self.image_shape = tuple(int(v) for v in image_shape)
        if len(self.image_shape) != 3 or self.image_shape[2] != 3 or min(self.image_shape) < 1:
            raise DatasetError(f"image_shape must be (H, W, 3), got {self.image_shape}",
                               file=str(self.path), key="image_shape")
        try:
            meta = to_jsonable(dict(metadata))
        except TypeError as exc:
            raise DatasetError(str(exc), file=str(self.path), key="metadata") from None
        meta.setdefault("command_line", " ".join(sys.argv))
        self.metadata: dict[str, Any] = meta
        self.durable = durable
        self._f: h5py.File | None = None
        self._fd: int | None = None
        # force: the new file waits under this name, the old one's lock held, until the
        # first episode is committed (see the module docstring)
        self._pending: Path | None = None
        self._old_lock: int | None = None
        if not self.path.parent.is_dir():
            raise DatasetError(f"the folder {self.path.parent} does not exist", file=str(path))
        exists = self.path.exists() or self.path.is_symlink()
        if self.mode is WriteMode.CREATE and exists:
            raise DatasetError("exists; pass --force to replace it or --resume to continue it",
                               file=str(self.path))
        self._old_lock = lock_file(self.path) if exists and self.path.is_file() else None
        try:
            if self.mode is WriteMode.RESUME and exists:
                self._resume(list(scenes), compression)
            else:
                self._create(compression, list(scenes), replace=exists,
                             defer=self.mode is WriteMode.FORCE and exists)
            # held until close(): one writer per file (the lock follows a renamed file)
            self._fd = lock_file(self._pending or self.path)
        except BaseException:
            self._abandon()
            raise
        if self._pending is None:
            self._release_old_lock()

    # ------------------------------------------------------------------ creating
    def _create(self, compression: str, scenes: list[Any], *, replace: bool,
                file_attrs: Mapping[str, Any] | None = None,
                fill: Any = None, defer: bool = False) -> None:
        """Build the file under a temporary name, start SWMR, move it into place.

        ``defer``: leave it under the temporary name (``_pending``) for :meth:`_publish`.
        """
        tmp = _tmp_path(self.path)
        image_opts = compression_options(compression)
        f = h5py.File(tmp, "w", libver="latest")
        try:
            attrs = dict(file_attrs) if file_attrs else {
                "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                "code_version": code_version(), "command_line": self.metadata["command_line"],
                "history": [],
            }
            attrs.update({
                "image_shape": list(self.image_shape), "purpose_order": list(PURPOSE_ORDER),
                "outcome_names": list(OUTCOME_NAMES), "frame_rate_hz": FRAME_RATE_HZ,
                "steer_norm_wheel_deg": STEER_NORM_WHEEL_DEG, "compression": compression,
            })
            f.attrs["format"] = FORMAT_NAME
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["metadata_json"] = canonical_json(self.metadata)
            f.attrs["file_json"] = canonical_json(attrs)
            self.file_attrs = attrs
            g = f.create_group("frames")
            for fld in FRAME_FIELDS:
                shape = self.image_shape if fld.name == "image" else fld.shape
                chunks = (1, *shape) if fld.name == "image" else (SCALAR_CHUNK_ROWS,)
                opts = image_opts if fld.name == "image" else SCALAR_COMPRESSION
                ds = g.create_dataset(fld.name, shape=(0, *shape), maxshape=(None, *shape),
                                      dtype=fld.dtype, chunks=chunks, **opts)
                ds.attrs["unit"], ds.attrs["doc"] = fld.unit, fld.doc
            f.create_dataset("episodes", shape=(0,), maxshape=(None,), dtype=EPISODE_DTYPE,
                             chunks=(256,))
            s = f.create_group("scenes")
            s.create_dataset("table", shape=(0,), maxshape=(None,), dtype=SCENE_DTYPE,
                             chunks=(64,))
            s.create_dataset("yaml_bytes", shape=(0,), maxshape=(None,), dtype="u1",
                             chunks=(1 << 16,), **SCALAR_COMPRESSION)
            self._f = f
            self._reset_counters()
            if fill is not None:
                fill(self)  # resume: copy the committed part before readers may look
            for sc in scenes:
                self.add_scene(sc)
            f.swmr_mode = True
            f.flush()
            if defer:
                self._pending = tmp
            elif replace:
                try:
                    os.replace(tmp, self.path)
                except OSError as exc:
                    raise DatasetError(f"cannot replace it: {exc.strerror}",
                                       file=str(self.path)) from None
            else:
                _move_no_clobber(tmp, self.path, "exists; pass --force to replace it or "
                                 "--resume to continue it")
        except BaseException:
            f.close()
            self._f = None
            tmp.unlink(missing_ok=True)
            raise

    def _reset_counters(self) -> None:
        f = self._f
        assert f is not None
        self._ds = {fld.name: f[f"frames/{fld.name}"] for fld in FRAME_FIELDS}
        self._episodes = f["episodes"]
        self._scene_table = f["scenes/table"]
        self._scene_bytes = f["scenes/yaml_bytes"]
        self.num_episodes = self._episodes.shape[0]
        self.num_frames = self._ds["image"].shape[0]
        rows = self._episodes[()]
        self._runs = {int(r) for r in rows["run_id"]}
        table = self._scene_table[()]
        self._scene_index = {bytes(r["sha256"]).decode(): i for i, r in enumerate(table)}
        self._scene_names = [bytes(r["name"]).decode() for r in table]
        self._scene_size = self._scene_bytes.shape[0]

    # ------------------------------------------------------------------ resuming
    def _resume(self, scenes: list[Any], compression: str) -> None:
        file = str(self.path)
        with Dataset(self.path, lock_held=True) as old:
            if old.image_shape != self.image_shape:
                raise DatasetError(f"cannot resume: the file's images are {old.image_shape}, "
                                   f"the request's {self.image_shape}", file=file,
                                   key="image_shape")
            for key in RESUME_KEYS:
                diff = first_difference(old.metadata.get(key), self.metadata.get(key), key)
                if diff:
                    raise DatasetError(f"cannot resume, the request differs: {diff}", file=file,
                                       key=key)
            for i, sc in enumerate(scenes):
                name, text = _scene_yaml(sc)
                sha = scene_text_digest(text)
                if i < old.num_scenes and old.scene_sha256(i) != sha:
                    raise DatasetError(f"cannot resume: scene {i} is {old.scene_names[i]!r} in "
                                       f"the file but {name!r} (or a different version of it) "
                                       f"in the request", file=file, key=f"scenes[{i}]")
            if old.attrs.get("compression") != compression:
                log.info("%s: resuming with the file's compression %r", file,
                         old.attrs.get("compression"))
            compression = old.attrs["compression"]
            attrs = dict(old.attrs)
            attrs["history"] = [*attrs.get("history", []), {
                "resumed_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                "command_line": self.metadata["command_line"], "code_version": code_version(),
                "episodes_kept": old.num_episodes, "was_clean": old.clean,
            }]
            self.metadata = {**old.metadata,
                             **{k: self.metadata[k] for k in RESUME_KEYS if k in self.metadata}}
            self.metadata["command_line"] = old.metadata.get("command_line")
            # Never reopen the file for writing: HDF5 refuses that for a killed SWMR
            # writer's file (its consistency flags are set), and between opening and
            # SWMR mode nothing orders HDF5's writes. Copy the committed part into a new
            # file (compressed chunks as they are), which replaces the old one atomically.
            log.info("%s: resuming: copying its %d committed episodes into a new file",
                     file, old.num_episodes)
            self._create(compression, scenes, replace=True, file_attrs=attrs,
                         fill=lambda w: w._copy_from(old, range(old.num_episodes),
                                                     scenes_first=True))

    def completed_runs(self) -> frozenset[int]:
        """Run ids already in the file: a resumed collection skips these."""
        return frozenset(self._runs)

    # ------------------------------------------------------------------ scenes
    def add_scene(self, scene: Any) -> int:
        """Store a scene once (a Scene, or ``(name, yaml_text)``); returns its index."""
        f = self._open_file()
        name, text = _scene_yaml(scene)
        raw = text.encode("utf-8")
        sha = scene_text_digest(text)
        if sha in self._scene_index:
            return self._scene_index[sha]
        if len(name.encode()) > SCENE_NAME_BYTES:
            raise DatasetError(f"scene name longer than {SCENE_NAME_BYTES} bytes: {name[:40]}...",
                               file=str(self.path), key="scenes")
        off, i = self._scene_size, len(self._scene_names)
        self._scene_bytes.resize(off + len(raw), axis=0)
        self._scene_bytes[off:] = np.frombuffer(raw, np.uint8)
        self._scene_bytes.flush()
        self._scene_table.resize(i + 1, axis=0)
        self._scene_table[i] = np.array((off, len(raw), name.encode(), sha.encode()),
                                        SCENE_DTYPE)
        self._scene_table.flush()
        del f
        self._scene_size += len(raw)
        self._scene_index[sha] = i
        self._scene_names.append(name)
        return i

    @property
    def scene_names(self) -> list[str]:
        return list(self._scene_names)

    # ------------------------------------------------------------------ episodes
    def write_episode(self, episode: EpisodeData) -> int:
        """Append one finished episode and commit it; returns its episode index."""
        frames = self._checked_frames(episode)
        return self._append(frames, episode)

    def _checked_frames(self, ep: EpisodeData) -> dict[str, np.ndarray]:
        file = str(self.path)
        missing = set(INPUT_FIELDS) - set(ep.frames)
        extra = set(ep.frames) - set(INPUT_FIELDS)
        if missing or extra:
            raise DatasetError(f"episode fields: missing {sorted(missing)}, unknown "
                               f"{sorted(extra)}", file=file, key="frames")
        n = ep.length
        if n < 1:
            raise DatasetError("an episode needs at least one frame", file=file, key="frames")
        img = ep.frames["image"]
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 \
                or img.shape != (n, *self.image_shape):
            raise DatasetError(f"image must be uint8 {(n, *self.image_shape)}, got "
                               f"{getattr(img, 'dtype', type(img))} {np.shape(img)}",
                               file=file, key="frames/image")
        out = {"image": img}
        for name in INPUT_FIELDS[1:]:
            arr = np.asarray(ep.frames[name])
            if arr.shape != (n,):
                raise DatasetError(f"expected shape ({n},), got {arr.shape}", file=file,
                                   key=f"frames/{name}")
            self._check_values(name, arr)
            try:
                with np.errstate(over="ignore", invalid="ignore"):  # checked just below
                    stored = arr.astype(FIELD_BY_NAME[name].dtype)
            except (TypeError, ValueError):
                raise DatasetError(f"{arr.dtype} values are not {FIELD_BY_NAME[name].dtype}",
                                   file=file, key=f"frames/{name}") from None
            self._check_values(name, stored)  # as stored too: no wrap-around, no overflow
            out[name] = stored
        norm = out["steer_label_wheel_deg"].astype(np.float64) / STEER_NORM_WHEEL_DEG
        out["steer_label_norm"] = np.clip(norm, -1.0, 1.0).astype(np.float32)
        return out

    def _check_values(self, name: str, values: np.ndarray) -> None:
        if values.dtype.kind not in "biuf":
            raise DatasetError(f"{values.dtype} values are not numbers", file=str(self.path),
                               key=f"frames/{name}")
        problem = value_problem(name, values)
        if problem is not None:
            at, what = describe_values(values, *problem)
            raise DatasetError(f"frame {at}: {what}", file=str(self.path), key=f"frames/{name}")

    def _row(self, ep: EpisodeData, start: int, length: int, scene_index: int) -> np.ndarray:
        file = str(self.path)
        if not 0 <= scene_index < len(self._scene_names):
            raise DatasetError(f"scene_index {scene_index} is not a stored scene (add it with "
                               f"add_scene first)", file=file, key="scene_index")
        if int(ep.run_id) in self._runs:
            raise DatasetError(f"run {ep.run_id} is already in the file", file=file,
                               key="run_id")
        key = [int(k) for k in ep.spawn_key]
        if len(key) > MAX_SPAWN_KEY or min(key, default=0) < 0:
            raise DatasetError(f"at most {MAX_SPAWN_KEY} non-negative entries, got {key}",
                               file=file, key="spawn_key")
        if not 0 <= int(ep.seed_entropy) < 2**64:
            raise DatasetError("must fit in 64 bits unsigned", file=file, key="seed_entropy")
        row = np.zeros((), EPISODE_DTYPE)
        row["start"], row["length"], row["run_id"] = start, length, int(ep.run_id)
        row["scene_index"], row["outcome"] = scene_index, parse_outcome(ep.outcome)
        row["noise"], row["route_length_m"] = bool(ep.noise), float(ep.route_length_m)
        row["seed_entropy"] = int(ep.seed_entropy)
        row["spawn_key"] = key + [-1] * (MAX_SPAWN_KEY - len(key))
        row["row_crc32"] = row_crc32(row)
        return row

    def _append(self, frames: Mapping[str, np.ndarray], ep: EpisodeData,
                raw_images: Sequence[tuple[int, bytes]] | None = None) -> int:
        self._open_file()
        n0, e = self.num_frames, self.num_episodes
        length = len(frames["steer_label_wheel_deg"])
        row = self._row(ep, n0, length, int(ep.scene_index))
        cols = dict(frames)
        cols["episode_index"] = np.full(length, e, np.int32)
        cols["frame_index"] = np.arange(length, dtype=np.int32)
        try:
            for name, ds in self._ds.items():
                ds.resize(n0 + length, axis=0)
                if name == "image" and raw_images is not None:
                    for k, (mask, data) in enumerate(raw_images):
                        ds.id.write_direct_chunk((n0 + k, 0, 0, 0), data, mask)
                else:
                    ds[n0:] = cols[name]
            for ds in self._ds.values():
                ds.flush()
            self._sync()
            self._episodes.resize(e + 1, axis=0)  # the commit: one row, written last
            self._episodes[e] = row
            self._episodes.flush()
            self._sync()
        except BaseException:
            self._rollback(n0, e)
            raise
        self.num_frames, self.num_episodes = n0 + length, e + 1
        self._runs.add(int(ep.run_id))
        self._publish()
        return e

    def _publish(self) -> None:
        """Move a forced replacement into place (once it holds an episode, or at close)."""
        if self._pending is None:
            return
        try:
            os.replace(self._pending, self.path)
        except OSError as exc:
            raise DatasetError(f"cannot replace it: {exc.strerror}", file=str(self.path)
                               ) from None
        self._pending = None
        self._release_old_lock()

    def _release_old_lock(self) -> None:
        if self._old_lock is not None:
            os.close(self._old_lock)
            self._old_lock = None

    def _abandon(self) -> None:
        """Close after a failure: a forced replacement not yet in place is dropped."""
        pending, self._pending = self._pending, None
        self.close()
        if pending is not None:
            pending.unlink(missing_ok=True)
            log.info("%s: kept the old file (the replacement failed before its first "
                     "episode)", self.path)

    def _rollback(self, frames: int, episodes: int) -> None:
        try:
            for ds in self._ds.values():
                ds.resize(frames, axis=0)
            self._episodes.resize(episodes, axis=0)
        except Exception:  # the reader ignores the tail anyway
            log.warning("%s: could not drop a partly written episode", self.path)

    def _sync(self) -> None:
        if self.durable and self._fd is not None:  # survive power loss, not only a kill
            os.fsync(self._fd)

    # ------------------------------------------------------------------ copying
    def _copy_from(self, src: Dataset, episodes: Iterable[int], *,
                   scenes_first: bool = False) -> None:
        """Append episodes of another dataset, copying compressed image chunks as they are."""
        if src.missing_fields:
            names = ", ".join(f"frames/{n}" for n in sorted(src.missing_fields))
            raise DatasetError(f"cannot copy (resume or merge) its episodes: it was written "
                               f"by an older cildrive, without {names}; collect it again",
                               file=str(src.path), key=f"frames/{min(src.missing_fields)}")
        if scenes_first:
            for i in range(src.num_scenes):
                self.add_scene((src.scene_names[i], src.scene_yaml(i)))
        scene_map: dict[int, int] = {}
        raw = self._same_image_pipeline(src)
        for e in episodes:
            row = src.episode(e)
            si = row["scene_index"]
            if si not in scene_map:
                scene_map[si] = self.add_scene((src.scene_names[si], src.scene_yaml(si)))
            frames = src.frames(e, [n for n in INPUT_FIELDS if n != "image"] if raw else None)
            chunks = None
            if raw:
                dsid = src._file["frames/image"].id
                chunks = [dsid.read_direct_chunk((i, 0, 0, 0))
                          for i in range(row["start"], row["start"] + row["length"])]
            frames["crashed"] = frames["crashed"].astype(np.uint8)
            frames["steer_label_norm"] = src.frames(e, ["steer_label_norm"])["steer_label_norm"]
            ep = EpisodeData(run_id=row["run_id"], scene_index=scene_map[si],
                             outcome=row["outcome"], route_length_m=row["route_length_m"],
                             noise=row["noise"], seed_entropy=row["seed_entropy"],
                             spawn_key=row["spawn_key"], frames=frames)
            self._append(frames, ep, raw_images=chunks)

    def _same_image_pipeline(self, src: Dataset) -> bool:
        a, b = src._file["frames/image"], self._ds["image"]
        return a.chunks == b.chunks and a.chunks[0] == 1 and \
            a.id.get_create_plist().get_nfilters() == b.id.get_create_plist().get_nfilters() \
            and src.attrs.get("compression") == self.file_attrs.get("compression")

    # ------------------------------------------------------------------ closing
    def _open_file(self) -> h5py.File:
        if self._f is None:
            raise DatasetError("the writer is closed", file=str(self.path))
        return self._f

    def close(self) -> None:
        """Close the file; a forced replacement still waiting goes into place now."""
        try:
            if self._f is not None:
                self._f.close()
                self._f = None
            self._publish()
        finally:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None
            self._release_old_lock()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self._abandon()


class RolloutRecorder:
    """Records the closed-loop harness's runs: pass ``on_step`` and ``on_episode_end``.

    ``run_episodes(..., on_step=rec.on_step, on_episode_end=rec.on_episode_end)`` hands
    it each step of each run; a run's frames are buffered until it ends, then written.
    Runs end out of order in a batch, so finished runs wait until every lower run id of
    ``run_ids`` is written: the file is then in run order whatever the batch size, and
    merged worker shards equal a single worker's file. Runs not in ``run_ids`` (already
    in a resumed file) are ignored. ``close()`` writes what still waits.
    """

    PENDING_WARN = 64  # finished runs waiting for a slower one before we say so

    def __init__(self, writer: DatasetWriter, *, scene_index: int, run_ids: Iterable[int]):
        self.writer, self.scene_index = writer, scene_index
        self._order = sorted(set(run_ids))
        self._wanted = frozenset(self._order)
        self._next = 0
        self._buffers: dict[int, EpisodeBuffer] = {}
        self._pending: dict[int, EpisodeData] = {}

    def on_step(self, run_id: int, step: Mapping[str, Any]) -> None:
        if run_id not in self._wanted:
            return
        pose = step["pose"]
        self._buffers.setdefault(run_id, EpisodeBuffer()).add(
            image=step["image"], steer_label_wheel_deg=step["steer_label_wheel_deg"],
            purpose=step["purpose"], speed_mps=step["speed_mps"], pose_x_m=pose[0],
            pose_y_m=pose[1], pose_yaw_rad=pose[2],
            applied_steer_wheel_deg=step["steer_applied_wheel_deg"],
            applied_target_speed_mps=step["target_speed_mps"],
            target_speed_label_mps=step["target_speed_label_mps"], crashed=step["crashed"],
            time_s=step["time_s"])

    def on_episode_end(self, run_id: int, result: Any) -> None:
        """``result``: the harness's EpisodeResult (outcome, route_length_m, noisy, seed)."""
        if run_id not in self._wanted:
            return
        buf = self._buffers.pop(run_id)
        self._pending[run_id] = buf.finish(
            run_id=run_id, scene_index=self.scene_index, outcome=result.outcome,
            route_length_m=result.route_length_m, noise=result.noisy,
            # The spawn key is the harness's own run id: a collection over several scenes
            # hands this recorder global ids (scene offset added) as ``run_id``.
            seed_entropy=result.seed, spawn_key=(int(getattr(result, "run_id", run_id)),))
        self._drain()
        if len(self._pending) > self.PENDING_WARN:
            log.warning("%d finished runs wait for run %s", len(self._pending),
                        self._order[self._next])

    def _drain(self, everything: bool = False) -> None:
        while self._next < len(self._order):
            r = self._order[self._next]
            if r not in self._pending:
                if not everything:
                    return
            else:
                self.writer.write_episode(self._pending.pop(r))
            self._next += 1

    def close(self) -> None:
        """Write the finished runs still waiting (in run order)."""
        self._drain(everything=True)
