"""A valid small dataset, mutated at random with h5py, is read or refused cleanly.

Every mutation (NaN, huge or out-of-range values and codes, a deleted dataset or
attribute, another dtype, a file cut at any byte, duplicated or overwritten episode rows,
broken metadata JSON, flipped bytes) must end in success or a
:class:`~cildrive.core.errors.CildriveError`: through the reader, training's frame
loading and ``cildrive data inspect`` (exit 2, one line on stderr). Never another
exception, never a hang. ``CILDRIVE_FUZZ=long`` runs many more examples.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cildrive.cli.main import main
from cildrive.core.errors import CildriveError
from cildrive.data.format import EPISODE_DTYPE, FRAME_FIELDS, row_crc32
from cildrive.data.reader import open_dataset
from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter
from cildrive.training.frames import load_frames

LONG = os.environ.get("CILDRIVE_FUZZ") == "long"
EXAMPLES = 1000 if LONG else 30
SECONDS_PER_EXAMPLE = 60  # a bound on a hang, not a speed assertion
SHAPE = (8, 16, 3)

SCALARS = [f.name for f in FRAME_FIELDS if f.name != "image"]
DATASETS = ["episodes", "scenes/table", "scenes/yaml_bytes",
            *(f"frames/{f.name}" for f in FRAME_FIELDS)]
ATTRIBUTES = ["format", "schema_version", "metadata_json", "file_json"]
FILE_JSON_KEYS = ["image_shape", "purpose_order", "frame_rate_hz", "compression", "history",
                  "outcome_names"]
VALUES = st.sampled_from([np.nan, np.inf, -np.inf, 1e30, -1e30, 2**40, -(2**40), 127, -128,
                          255, 7, 4, 3, -1, 0, 1, 541.0, -600.0, 0.5])
JUNK = st.one_of(st.sampled_from([None, True, -1, 0, 1.5, "x", [], {}, [1, 2], [8, 16],
                                  [8, 16, 3, 1], [0, 16, 3], ["follow"], "lz4", "nan"]),
                 st.text(max_size=8), st.integers(-10, 10**6))


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The valid dataset every example starts from (3 episodes, 21 frames of 8 x 16)."""
    path = tmp_path_factory.mktemp("fuzz") / "template.h5"
    with DatasetWriter(path, metadata={"configs": {"a": 1}, "seeds": {"seed": 3}},
                       image_shape=SHAPE, scenes=[("s", "name: s\n")]) as w:
        for r in range(3):
            w.write_episode(synthetic_episode(r, 6 + r, SHAPE))
    return path


# ------------------------------------------------------------------------------ mutations
def _cast(value: Any, dtype: np.dtype) -> Any:
    with np.errstate(all="ignore"):
        return np.asarray(value).astype(dtype)


def set_values(f: h5py.File, d: st.DataObject) -> None:
    ds = f[f"frames/{d.draw(st.sampled_from(SCALARS))}"]
    if ds.shape[0]:
        i = d.draw(st.integers(0, ds.shape[0] - 1))
        ds[i] = _cast(d.draw(VALUES), ds.dtype)


def set_row(f: h5py.File, d: st.DataObject) -> None:
    rows = f["episodes"]
    if not rows.shape[0]:
        return
    i = d.draw(st.integers(0, rows.shape[0] - 1))
    row = rows[i]
    name = d.draw(st.sampled_from([n for n in EPISODE_DTYPE.names if n != "spawn_key"]))
    row[name] = _cast(d.draw(VALUES), EPISODE_DTYPE[name])
    if d.draw(st.booleans()):  # a deliberate edit re-seals the checksum
        row["row_crc32"] = row_crc32(np.asarray(row, EPISODE_DTYPE))
    rows[i] = row


def copy_rows(f: h5py.File, d: st.DataObject) -> None:
    rows = f["episodes"]
    n = rows.shape[0]
    if not n:
        return
    i = d.draw(st.integers(0, n - 1))
    if d.draw(st.booleans()):
        rows[d.draw(st.integers(0, n - 1))] = rows[i]  # overwrite one with another
    else:
        rows.resize(n + 1, axis=0)  # append a duplicate
        rows[n] = rows[i]


def delete(f: h5py.File, d: st.DataObject) -> None:
    if d.draw(st.booleans()):
        name = d.draw(st.sampled_from(DATASETS))
        if name in f:
            del f[name]
    else:
        name = d.draw(st.sampled_from(ATTRIBUTES))
        if name in f.attrs:
            del f.attrs[name]


def change_dtype(f: h5py.File, d: st.DataObject) -> None:
    name = d.draw(st.sampled_from(DATASETS))
    if name not in f:
        return
    old = f[name][()]
    dtype = d.draw(st.sampled_from(["f8", "i1", "u1", "i8", "S4"]))
    del f[name]
    flat = old if old.dtype.names is None else np.zeros(len(old))
    f.create_dataset(name, data=_cast(flat, np.dtype(dtype)))


def shorten(f: h5py.File, d: st.DataObject) -> None:
    ds = f[f"frames/{d.draw(st.sampled_from(SCALARS))}"]
    if ds.maxshape[0] is None and ds.shape[0]:
        ds.resize(d.draw(st.integers(0, ds.shape[0] - 1)), axis=0)


def break_json(f: h5py.File, d: st.DataObject) -> None:
    key = d.draw(st.sampled_from(["metadata_json", "file_json"]))
    how = d.draw(st.sampled_from(["text", "type", "entry"]))
    if how == "text":
        f.attrs[key] = d.draw(st.text(max_size=20))
    elif how == "type":
        f.attrs[key] = json.dumps(d.draw(JUNK))
    else:
        value = json.loads(f.attrs[key]) if key in f.attrs else {}
        if isinstance(value, dict):
            value[d.draw(st.sampled_from(FILE_JSON_KEYS))] = d.draw(JUNK)
        f.attrs[key] = json.dumps(value)


def set_attr(f: h5py.File, d: st.DataObject) -> None:
    f.attrs[d.draw(st.sampled_from(["format", "schema_version"]))] = d.draw(
        st.one_of(st.integers(-5, 5), st.text(max_size=10), st.just(np.array([1, 2]))))


H5_MUTATIONS = [set_values, set_row, copy_rows, delete, change_dtype, shorten, break_json,
                set_attr]


def mutate_bytes(raw: bytes, d: st.DataObject) -> bytes:
    if len(raw) < 2:
        return raw
    if d.draw(st.booleans()):  # cut at any byte
        return raw[:d.draw(st.integers(0, len(raw) - 1))]
    b = bytearray(raw)
    for _ in range(d.draw(st.integers(1, 8))):
        b[d.draw(st.integers(0, len(b) - 1))] = d.draw(st.integers(0, 255))
    return bytes(b)


# ------------------------------------------------------------------------------ the checks
@contextlib.contextmanager
def time_limit(seconds: int) -> Iterator[None]:
    def hang(*_args: object) -> None:
        raise TimeoutError(f"an example ran over {seconds} s")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def read_everything(path: Path) -> None:
    with open_dataset(path) as ds:
        for e in range(ds.num_episodes):
            ds.frames(e)
            ds.episode(e)
        for i in range(ds.num_scenes):
            ds.scene_yaml(i)
        ds.images(list(range(ds.num_frames)))


def clean(call: Any, *args: Any) -> None:
    """``call`` succeeds or raises CildriveError; anything else fails the test."""
    try:
        call(*args)
    except CildriveError as exc:
        assert "\n" not in str(exc), str(exc)


def inspect_cli(path: Path) -> None:
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(["data", "inspect", str(path), "--json"])
    assert code in (0, 2), code
    if code == 2:
        text = err.getvalue()
        assert text.count("\n") == 1 and text.startswith("cildrive: error: "), text
        assert len(text) < 1000, text


@pytest.mark.skipif(not hasattr(signal, "SIGALRM"), reason="needs SIGALRM")
@settings(max_examples=EXAMPLES, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(d=st.data())
def test_a_mutated_dataset_is_read_or_refused_cleanly(template: Path,
                                                      d: st.DataObject) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "d.h5"
        path.write_bytes(template.read_bytes())
        for _ in range(d.draw(st.integers(1, 3), label="mutations")):
            if d.draw(st.integers(0, 9), label="kind") == 0:
                path.write_bytes(mutate_bytes(path.read_bytes(), d))
                continue
            mutation = d.draw(st.sampled_from(H5_MUTATIONS), label="mutation")
            try:
                with h5py.File(path, "r+") as f:
                    mutation(f, d)
            except (OSError, RuntimeError, KeyError, ValueError, TypeError):
                pass  # a file an earlier mutation broke too badly to edit: read it as is
        with time_limit(SECONDS_PER_EXAMPLE):
            clean(read_everything, path)
            clean(lambda: load_frames([path], (4, 8), progress=False))
            inspect_cli(path)
