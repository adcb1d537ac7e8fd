"""Training refuses bad requests before it touches the run folder: unusable or duplicated
data, another dataset on --resume, a config that is not YAML; a failed run leaves nothing."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from cildrive.cli.main import main
from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter
from cildrive.training import train as train_module
from support import tiny_set_args


def cli_train(data: list[Path], out: Path, *extra: str) -> int:
    return main(["train", "--data", *map(str, data), "--config", "cpu", *tiny_set_args(),
                 "--out", str(out), "--no-progress", *extra])


def files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def nan_labels(src: Path, dst: Path) -> Path:
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        f["frames/steer_label_wheel_deg"][5] = np.nan
    return dst


def test_the_same_file_twice_is_refused(tiny_dataset: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    link = tmp_path / "again.h5"
    link.symlink_to(tiny_dataset)
    out = tmp_path / "run"
    for twice in ([tiny_dataset, tiny_dataset], [tiny_dataset, link]):
        assert cli_train(twice, out) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "given twice to --data" in err, err
        assert str(tiny_dataset) in err
        assert not out.exists()


def test_force_with_unusable_data_keeps_the_old_run(tiny_run: Path, tiny_dataset: Path,
                                                    tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    shutil.copytree(tiny_run, out)
    before = files(out)
    bad = nan_labels(tiny_dataset, tmp_path / "bad.h5")
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not a dataset")
    for data in (bad, junk, tmp_path / "missing.h5"):
        assert cli_train([data], out, "--force") == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(data) in err, err
        assert files(out) == before  # nothing deleted before the data was found unusable


def test_a_failed_run_leaves_no_folder(tiny_dataset: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    bad = nan_labels(tiny_dataset, tmp_path / "bad.h5")
    out = tmp_path / "run"
    assert cli_train([bad], out) == 2
    assert "frames/steer_label_wheel_deg: episode 0, frame 5" in capsys.readouterr().err
    assert not out.exists()

    def fail(*_args: object, **_kw: object) -> None:
        raise MemoryError("out of memory in epoch 1")

    monkeypatch.setattr(train_module, "_run_epoch", fail)
    with pytest.raises(MemoryError):
        cli_train([tiny_dataset], out)
    assert not out.exists()  # it wrote data_report.json and config.yaml, then removed them
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("the user's")
    with pytest.raises(MemoryError):
        cli_train([tiny_dataset], mine)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]  # the user's file stays


def test_resume_with_other_data_is_refused(tiny_run: Path, tiny_dataset: Path,
                                           tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    shutil.copytree(tiny_run, out)
    before = files(out)
    other = tmp_path / "other.h5"
    with DatasetWriter(other, metadata={"configs": {}, "seeds": {}}, image_shape=(32, 96, 3),
                       scenes=[("s", "name: s\n")]) as w:
        for r in range(3):
            w.write_episode(synthetic_episode(r, 40, (32, 96, 3)))
    for data in ([other], [tiny_dataset, other]):
        assert main(["train", "--data", *map(str, data), "--out", str(out), "--resume",
                     "--epochs", "2", "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--resume: the run in" in err, err
        assert f"started with {tiny_dataset}" in err and str(other) in err
        assert files(out) == before
    moved = tmp_path / "moved.h5"  # the same data under another name is the same data
    shutil.copy(tiny_dataset, moved)
    assert main(["train", "--data", str(moved), "--out", str(out), "--resume",
                 "--epochs", "2", "--no-progress"]) == 0


def test_a_config_that_is_not_yaml_is_one_line(tiny_dataset: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("optim:\n  lr: [1, 2\n  epochs: 3\n")
    out = tmp_path / "run"
    assert main(["train", "--data", str(tiny_dataset), "--config", str(bad), "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "bad.yaml: not valid YAML at line 3, column 9: expected ',' or ']'" in err
    assert not out.exists()
