"""Operating-system and usage errors through the real command line: one line on stderr and
exit status 2, never a traceback; a closed stdout ends the command quietly (status 141)."""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

import cildrive
import cildrive.cli.main as cli_main
from cildrive.cli.main import main
from cildrive.core.errors import ConfigError
from cildrive.core.io import temp_path_for

SRC = str(Path(cildrive.__file__).resolve().parents[1])
SIGPIPE_STATUS = 141  # 128 + SIGPIPE, what a shell reports for `... | head`


def run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """main(argv) in this process: exit status, stdout, stderr (argparse exits)."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def run_cli(args: list[str], **kwargs: object) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (SRC, os.environ.get("PYTHONPATH")) if p)}
    return subprocess.run([sys.executable, "-m", "cildrive", *args], env=env, text=True,
                          stderr=subprocess.PIPE, check=False, **kwargs)  # type: ignore[call-overload]


def assert_one_line(err: str, *fragments: str) -> None:
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)


# ----------------------------------------------------------------------------- seeds, usage
@pytest.mark.parametrize("argv", [
    ["collect", "--scene", "narrow_track", "--episodes", "1", "--seed", "-1", "--out", "x.h5"],
    ["evaluate", "--scene", "narrow_track", "--seed", "-1", "--out", "ev"],
    ["drive", "--scene", "narrow_track", "--seed", "-1", "-o", "x.gif"],
    ["data", "inspect", "missing.h5", "--montage", "m.png", "--seed", "-1"],
])
def test_negative_seed_is_one_usage_line(argv: list[str], tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_main(argv, capsys)
    assert code == 2
    assert_one_line(err, "argument --seed", "must be >= 0, got -1")
    assert not list(tmp_path.iterdir())  # refused before anything was written


def test_negative_seed_scene_generate(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_main(["scene", "generate", "--kind", "parking_lot", "--seed", "-1",
                             "-o", str(tmp_path / "lot.yaml")], capsys)
    assert code == 2
    assert_one_line(err, "--seed", "must be >= 0")


def test_negative_train_seed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_main(["train", "--data", str(tmp_path / "none.h5"), "--out",
                             str(tmp_path / "run"), "--set", "train.seed=-1"], capsys)
    assert code == 2
    assert_one_line(err, "train.seed", ">= 0")


def test_a_usage_error_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_main(["collect", "--episodes", "many"], capsys)
    assert code == 2
    assert_one_line(err, "cildrive collect: error: argument --episodes", "--help")


def test_config_error_while_parsing_is_one_line(monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    def config_file(text: str) -> str:
        raise ConfigError(f"{text}: not a config")

    build = cli_main.build_parser

    def parser_with_a_typed_option() -> argparse.ArgumentParser:
        p = build()
        p.add_argument("--probe", type=config_file)
        return p

    monkeypatch.setattr(cli_main, "build_parser", parser_with_a_typed_option)
    code, _, err = run_main(["--probe", "cfg.yaml", "scene", "list"], capsys)
    assert code == 2
    assert_one_line(err, "cildrive: error: cfg.yaml: not a config")


def test_config_file_not_utf8(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "collect.yaml"
    bad.write_bytes("workers: 1  # caf\u00e9\n".encode("latin-1"))
    code, _, err = run_main(["collect", "--config", str(bad), "--print-config"], capsys)
    assert code == 2
    assert_one_line(err, str(bad), "UTF-8")


# --------------------------------------------------------------------- operating-system errors
def test_user_path_names_the_destination_of_a_temporary_file(tmp_path: Path) -> None:
    from cildrive.cli.common import user_path

    dest = tmp_path / "scene.yaml"
    assert user_path(str(temp_path_for(dest))) == str(dest)
    assert user_path(str(tmp_path / ".data.h5.tmp-123")) == str(tmp_path / "data.h5")
    assert user_path(str(tmp_path / "plain.h5")) == str(tmp_path / "plain.h5")


@pytest.mark.parametrize(("number", "filename", "reason"), [
    # HDF5's own way: an errno, no file name, a long message on several lines
    (errno.ENOSPC, None, "disk full; free space and run again with --resume"),
    (errno.EDQUOT, None, "disk quota exceeded; free space and run again with --resume"),
    (errno.EROFS, None, "read-only file system"),
    (errno.EACCES, "TEMP", "permission denied"),
    (errno.ENOENT, "TEMP", "no such file or directory"),
    (errno.EIO, "TEMP", "input/output error"),
])
def test_os_error_while_collecting_is_one_line(number: int, filename: str | None,
                                               reason: str, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "data.h5"
    name = str(tmp_path / ".data.h5.tmp-4242") if filename == "TEMP" else None

    def collect(_request: object) -> None:
        raise OSError(number, f"Can't write data (file write failed: time = now\n, "
                              f"errno = {number})", name)

    monkeypatch.setattr("cildrive.rollout.collect.collect", collect)
    code, _, err = run_main(["collect", "--scene", "narrow_track", "--episodes", "1",
                             "--seed", "0", "--out", str(out), "--no-progress"], capsys)
    assert code == 2
    assert_one_line(err, f"cildrive: error: {out}: {reason}")


def test_full_disk_without_resume_says_free_space(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    def evaluate(*_args: object, **_kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device",
                      str(temp_path_for(tmp_path / "ev" / "report.json")))

    monkeypatch.setattr("cildrive.pipelines.evaluate.evaluate", evaluate)
    code, _, err = run_main(["evaluate", "--scene", "narrow_track", "--out",
                             str(tmp_path / "ev"), "--no-progress"], capsys)
    assert code == 2
    assert_one_line(err, f"{tmp_path / 'ev' / 'report.json'}: disk full; free space and "
                         f"run again\n")


def test_missing_output_folder_is_one_line(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "no" / "such" / "map.png"
    code, _, err = run_main(["scene", "show", "narrow_track", "-o", str(out)], capsys)
    assert code == 2
    assert_one_line(err, str(out))
    assert not (tmp_path / "no").exists()


def test_unwritable_output_folder_is_refused_before_work(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    access = os.access
    # root writes anywhere, so the folder's permission is played by os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: (
        Path(p) != tmp_path and access(p, mode, **kw)))
    monkeypatch.setattr("cildrive.pipelines.drive.drive", lambda *a, **k: pytest.fail(
        "drove before checking the output folder"))
    out = tmp_path / "run.gif"
    code, _, err = run_main(["drive", "--scene", "narrow_track", "-o", str(out)], capsys)
    assert code == 2
    assert_one_line(err, f"{out}: cannot write in the folder {tmp_path}")


def test_a_broken_pipe_that_is_not_stdout_is_one_line(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    def collect(_request: object) -> None:
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")  # a worker's pipe, say

    monkeypatch.setattr("cildrive.rollout.collect.collect", collect)
    out = tmp_path / "data.h5"
    code, _, err = run_main(["collect", "--scene", "narrow_track", "--episodes", "1",
                             "--seed", "0", "--out", str(out), "--no-progress"], capsys)
    assert code == 2
    assert_one_line(err, "cildrive: error: broken pipe")


def test_an_os_error_of_reading_does_not_blame_the_output(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    def collect(_request: object) -> None:  # h5py's way with a corrupt file: no errno
        raise OSError("Unable to synchronously open file (file signature not found)\nmore")

    monkeypatch.setattr("cildrive.rollout.collect.collect", collect)
    out = tmp_path / "data.h5"
    code, _, err = run_main(["collect", "--scene", "narrow_track", "--episodes", "1",
                             "--seed", "0", "--out", str(out), "--no-progress"], capsys)
    assert code == 2
    assert_one_line(err, "cildrive: error: Unable to synchronously open file (file "
                         "signature not found)\n")


# ------------------------------------------------------------------------------ closed stdout
@pytest.mark.parametrize("args", [["scene", "schema"], ["scene", "list"],
                                  pytest.param(["collect", "--print-config"],
                                               marks=pytest.mark.slow),  # imports torch
                                  ["data", "inspect", "DATA"]])
def test_closed_stdout_ends_quietly(args: list[str], tiny_dataset: Path) -> None:
    """As ``cildrive ... | head -1`` once head has gone: no message, status 141."""
    args = [str(tiny_dataset) if a == "DATA" else a for a in args]
    read, write = os.pipe()
    os.close(read)
    try:
        proc = run_cli(args, stdout=write)
    finally:
        os.close(write)
    assert proc.stderr == ""
    assert proc.returncode == SIGPIPE_STATUS


# ------------------------------------------------------------------ a real small file system
@contextlib.contextmanager
def tmpfs(folder: Path, options: str) -> Iterator[Path]:
    """A tmpfs mounted on ``folder`` (root only; skips where mounting is not allowed)."""
    folder.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                             capture_output=True, check=False)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)


COLLECT = ["collect", "--scene", "narrow_track", "--episodes", "8", "--seed", "0",
           "--route-length", "100", "--width", "96", "--height", "32", "--no-progress"]


@pytest.mark.slow
def test_full_disk_is_one_line_and_resumable(tmp_path: Path) -> None:
    from cildrive.data.reader import open_dataset

    with tmpfs(tmp_path / "small", "size=1m") as small:
        out = small / "data.h5"
        proc = run_cli([*COLLECT, "--out", str(out)], stdout=subprocess.PIPE)
        assert proc.returncode == 2
        assert_one_line(proc.stderr, f"{out}: disk full; free space and run again with "
                                     f"--resume")
        subprocess.run(["mount", "-o", "remount,size=64m", str(small)], check=True)
        proc = run_cli([*COLLECT, "--out", str(out), "--resume"], stdout=subprocess.PIPE)
        assert proc.returncode == 0, proc.stderr
        with open_dataset(out) as ds:
            assert ds.num_episodes == 8


@pytest.mark.slow
def test_read_only_folder_is_one_line(tmp_path: Path) -> None:
    with tmpfs(tmp_path / "ro", "ro,size=1m") as ro:
        out = ro / "data.h5"
        proc = run_cli([*COLLECT, "--out", str(out)], stdout=subprocess.PIPE)
        assert proc.returncode == 2
        assert_one_line(proc.stderr, f"{out}: read-only file system")
        proc = run_cli(["scene", "export", "narrow_track", "-o", str(ro / "s.yaml")],
                       stdout=subprocess.PIPE)
        assert proc.returncode == 2
        assert_one_line(proc.stderr, f"{ro / 's.yaml'}: cannot write in the folder {ro}")
