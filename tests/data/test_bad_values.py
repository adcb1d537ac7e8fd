"""Datasets are checked for values, not only for structure: a bad code, a NaN label, a label
beyond full lock or a truncated file is one DatasetError naming the file, episode and field."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from cildrive.cli.main import main
from cildrive.core.errors import DatasetError
from cildrive.core.units import FULL_LOCK_WHEEL_DEG
from cildrive.data.format import EPISODE_DTYPE, row_crc32
from cildrive.data.reader import open_dataset
from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter
from cildrive.training.frames import load_frames

SHAPE = (16, 32, 3)
META = {"configs": {}, "seeds": {"seed": 1}}
LENGTH = 12  # frames per episode


def write(path: Path, episodes: int = 3) -> Path:
    with DatasetWriter(path, metadata=META, image_shape=SHAPE,
                       scenes=[("s", "name: s\n")]) as w:
        for r in range(episodes):
            w.write_episode(synthetic_episode(r, LENGTH, SHAPE))
    return path


def set_frame(path: Path, field: str, index: int, value: float) -> None:
    with h5py.File(path, "r+") as f:
        f[f"frames/{field}"][index] = value


def set_row(path: Path, episode: int, field: str, value: float) -> None:
    """Change one field of an episode row and re-seal its checksum (a deliberate edit)."""
    with h5py.File(path, "r+") as f:
        row = f["episodes"][episode]
        row[field] = value
        row["row_crc32"] = row_crc32(np.asarray(row, EPISODE_DTYPE))
        f["episodes"][episode] = row


def read_all(path: Path) -> None:
    with open_dataset(path) as ds:
        for e in range(ds.num_episodes):
            ds.frames(e)
            ds.episode(e)


def inspect(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    capsys.readouterr()
    code = main(["data", "inspect", str(path)])
    return code, capsys.readouterr().err


@pytest.mark.parametrize(("field", "value", "reason"), [
    ("purpose", 7, "7 is not a driving-purpose code (0..3)"),
    ("purpose", -1, "-1 is not a driving-purpose code"),
    ("steer_label_wheel_deg", np.nan, "nan is NaN or infinite"),
    ("steer_label_wheel_deg", 10 * FULL_LOCK_WHEEL_DEG, "5400 is beyond full lock (+-540 deg)"),
    ("speed_mps", np.inf, "inf is NaN or infinite"),
    ("crashed", 3, "3 is not 0 or 1"),
    ("episode_index", 0, "0 does not match the episodes table"),
    ("frame_index", 99, "99 does not match the episodes table"),
])
def test_a_bad_frame_value_is_one_line_naming_file_episode_and_field(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], field: str, value: float,
        reason: str) -> None:
    path = write(tmp_path / "d.h5")
    at = LENGTH + 5  # episode 1, frame 5
    set_frame(path, field, at, value)
    where = f"{path}: frames/{field}: episode 1, frame 5: {reason}"
    with pytest.raises(DatasetError) as err:
        read_all(path)
    assert str(err.value).startswith(where)
    code, text = inspect(path, capsys)
    if field in ("purpose", "steer_label_wheel_deg", "speed_mps", "crashed"):  # inspect's
        assert code == 2 and text.startswith(f"cildrive: error: {where}")
        assert text.count("\n") == 1
    if field in ("purpose", "steer_label_wheel_deg", "speed_mps", "episode_index"):  # training's
        with pytest.raises(DatasetError, match=f"frames/{field}: episode 1, frame 5"):
            load_frames([path], (8, 16), progress=False)


@pytest.mark.parametrize(("field", "value", "reason"), [
    ("outcome", 7, "7 is not an outcome code (0 success, 1 crash, 2 timeout, "
                   "3 route_deviation)"),
    ("outcome", -1, "-1 is not an outcome code"),
    ("noise", 2, "2 is not 0 or 1"),
    ("route_length_m", np.nan, "nan is not a finite length >= 0"),
])
def test_a_bad_episode_row_is_refused_on_opening(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], field: str, value: float,
        reason: str) -> None:
    path = write(tmp_path / "d.h5")
    set_row(path, 1, field, value)
    with pytest.raises(DatasetError, match=rf"d.h5: episodes\[1\]\.{field}: "):
        open_dataset(path)
    code, text = inspect(path, capsys)
    assert code == 2 and reason in text and text.count("\n") == 1


def test_labels_at_full_lock_are_valid(tmp_path: Path) -> None:
    path = write(tmp_path / "d.h5")
    set_frame(path, "steer_label_wheel_deg", 3, -FULL_LOCK_WHEEL_DEG)
    set_frame(path, "steer_label_wheel_deg", 4, FULL_LOCK_WHEEL_DEG)
    read_all(path)


def test_the_writer_refuses_what_the_reader_would(tmp_path: Path) -> None:
    ep = synthetic_episode(0, LENGTH, SHAPE)
    with DatasetWriter(tmp_path / "d.h5", metadata=META, image_shape=SHAPE,
                       scenes=[("s", "name: s\n")]) as w:
        for field, value, reason in (("purpose", 256, "256 is not a driving-purpose code"),
                                     ("speed_mps", 1e300, "is NaN or infinite"),
                                     ("steer_label_wheel_deg", np.nan, "NaN")):
            frames = dict(ep.frames)
            frames[field] = np.asarray(frames[field], np.float64).copy()
            frames[field][2] = value  # 256 wraps to 0 as int8, 1e300 to inf as float32
            bad = type(ep)(**{**ep.__dict__, "frames": frames})
            with pytest.raises(DatasetError, match=f"frames/{field}: frame 2: .*{reason}"):
                w.write_episode(bad)


def test_file_attributes_of_the_wrong_type_are_named(tmp_path: Path) -> None:
    path = write(tmp_path / "d.h5")
    with h5py.File(path, "r+") as f:
        f.attrs["metadata_json"] = "[1, 2]"
    with pytest.raises(DatasetError, match=r"d\.h5: metadata_json: must be a JSON object"):
        open_dataset(path)
    path = write(tmp_path / "e.h5")
    with h5py.File(path, "r+") as f:
        f.attrs["file_json"] = '{"image_shape": [16, 32, 3]}'
    with pytest.raises(DatasetError, match=r"e\.h5: file_json\.purpose_order: None is not"):
        open_dataset(path)


@pytest.mark.parametrize("keep", [100, 2000, 0.5])
def test_a_truncated_file_is_reported_as_truncated(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], keep: float) -> None:
    good = write(tmp_path / "good.h5").read_bytes()
    path = tmp_path / "cut.h5"
    n = int(keep * len(good)) if isinstance(keep, float) else keep
    path.write_bytes(good[:n])
    with pytest.raises(DatasetError) as err:
        open_dataset(path)
    assert f"is truncated ({n} of its {len(good)} bytes are there)" in str(err.value)
    assert "another process" not in str(err.value)  # HDF5's "superblock" is no "lock"
    code, text = inspect(path, capsys)
    assert code == 2 and "is truncated" in text and text.count("\n") == 1
