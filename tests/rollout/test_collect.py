"""``cildrive collect`` end to end: determinism (whatever the batch size or number of
workers), workers dying with their parent, SIGKILL then --resume."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cildrive.cli.main import main
from cildrive.core.errors import DatasetError
from cildrive.data.reader import Dataset
from cildrive.rollout.collect import _die_with_parent
from support import VOLATILE_FILE_KEYS, assert_same_storage

SMALL = ["--width", "96", "--height", "32", "--route-length", "25", "--no-progress"]


def collect(out: Path, *extra: str, episodes: int = 3, scenes=("narrow_track",)) -> int:  # type: ignore[no-untyped-def]
    args = ["collect", "--episodes", str(episodes), "--seed", "5", "--out", str(out), *SMALL]
    for s in scenes:
        args += ["--scene", s]
    return main([*args, *extra])


def same_frames(a: Path, b: Path) -> bool:
    with Dataset(a) as da, Dataset(b) as db:
        if da.num_episodes != db.num_episodes:
            return False
        for e in range(da.num_episodes):
            fa, fb = da.frames(e), db.frames(e)
            if set(fa) != set(fb) or not all(np.array_equal(fa[k], fb[k]) for k in fa):
                return False
        return bool(np.array_equal(da.episodes["run_id"], db.episodes["run_id"]))


@pytest.mark.slow
def test_collect_records_labelled_frames(tmp_path: Path) -> None:
    out = tmp_path / "a.h5"
    assert collect(out, scenes=("narrow_track", "parking_lot"), episodes=2) == 0
    with Dataset(out) as ds:
        assert ds.num_episodes == 4
        assert list(ds.episodes["run_id"]) == [0, 1, 2, 3]
        assert list(ds.episodes["scene_index"]) == [0, 0, 1, 1]
        f = ds.frames(2)
        assert f["image"].shape[1:] == (32, 96, 3) and f["image"].dtype == np.uint8
        assert f["image"].std() > 5.0  # rendered, not blank
        assert np.all(np.abs(f["steer_label_wheel_deg"]) <= 540.0)
        # No noise: the car executed exactly the expert's steering.
        assert np.allclose(f["applied_steer_wheel_deg"], f["steer_label_wheel_deg"])
        assert ds.scene(1).name == "parking_lot"


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Six runs of narrow_track, seed 5, one process, all six cars in one batch (the
    default batch size is 8). Read it, never write."""
    out = tmp_path_factory.mktemp("collect_ref") / "ref.h5"
    assert collect(out, episodes=6) == 0
    return out


@pytest.mark.parametrize("extra", [
    ["--batch-size", "1"],  # one car at a time
    ["--batch-size", "4"],  # a batch of 4, then one of 2
    pytest.param(["--workers", "2"], marks=pytest.mark.slow),  # two processes of 3 runs
], ids=["batch1", "batch4", "workers2"])
@pytest.mark.slow
def test_batch_size_and_workers_change_no_stored_byte(
        reference: Path, tmp_path: Path, extra: list[str]) -> None:
    """The whole file but the time of creation and the command line (VOLATILE_FILE_KEYS):
    root attributes, the episode table (every column), every dataset's dtype, shape,
    chunk layout, filters and attributes, and the stored bytes of every chunk."""
    out = tmp_path / "b.h5"
    assert collect(out, *extra, episodes=6) == 0
    assert VOLATILE_FILE_KEYS == {"created_utc", "command_line"}
    assert_same_storage(reference, out)
    with Dataset(reference) as ds:  # what the bytes hold: six runs, in run-id order
        assert [int(r) for r in ds.episodes["run_id"]] == list(range(6))
        assert int(ds.episodes["length"].min()) > 10


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:  # ended meanwhile
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            found.append(int(entry.name))
    return found


def _cmdline(pid: int) -> str:
    """The command line of ``pid`` (first 200 characters), or '?' once it has ended."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:200]
    except OSError:
        return "?"


def _running(pid: int) -> bool:
    """``pid`` exists and is not a zombie (an orphan's zombie waits for init to reap it)."""
    try:
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) != "Z"
    except OSError:
        return False


@pytest.mark.slow  # a CLI subprocess that spawns two workers
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux's /proc")
def test_workers_die_with_a_sigkilled_parent(tmp_path: Path) -> None:
    out = tmp_path / "a.h5"
    cmd = [sys.executable, "-m", "cildrive.cli", "collect", "--scene", "narrow_track",
           "--episodes", "8", "--seed", "5", "--out", str(out), "--workers", "2",
           "--batch-size", "1", *SMALL]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: list[int] = []
    try:
        assert _wait_for_episodes(proc, out, 1), "no episode arrived"  # workers running
        kids = _children(proc.pid)
        what = {k: _cmdline(k) for k in kids}  # named in the failure message below
        assert len(kids) >= 2  # two workers (and multiprocessing's resource tracker)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and any(_running(k) for k in kids):
            time.sleep(0.1)
        alive = [k for k in kids if _running(k)]
        assert alive == [], f"children outlived their parent: {[what[k] for k in alive]}"
        with Dataset(out) as ds:
            assert 1 <= ds.num_episodes < 8  # killed mid-run
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for k in kids:  # leave nothing behind when the assertion above failed
            if _running(k):
                os.kill(k, signal.SIGKILL)


def test_a_worker_orphaned_before_it_starts_ends_at_once() -> None:
    """The window PR_SET_PDEATHSIG cannot cover: the parent dies while a spawned worker
    is still importing. The worker then finds another parent and exits at once."""
    pid = os.fork()
    if pid == 0:  # the child: told its parent is one it does not have
        try:
            _die_with_parent(os.getppid() + 1)
        finally:
            os._exit(0)  # only reached if _die_with_parent returned
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 1
    pid = os.fork()
    if pid == 0:  # its true parent: it goes on
        try:
            _die_with_parent(os.getppid())
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0


def test_existing_output_is_kept_without_force(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "a.h5"
    out.write_bytes(b"precious")
    assert collect(out) == 2
    assert "exists" in capsys.readouterr().err
    assert out.read_bytes() == b"precious"


@pytest.fixture(scope="module")
def one_episode(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A good one-episode collection, recorded once; tests copy it (never write it)."""
    out = tmp_path_factory.mktemp("collect_one") / "a.h5"
    assert collect(out, episodes=1) == 0
    return out


@pytest.mark.parametrize(("extra", "reason"), [
    (["--seed", "-1"], "--seed: must be >= 0, got -1"),
    (["--scene", "no_such_scene.yaml"], "no_such_scene"),
    (["--checkpoint", "no_such.pt"], "no_such.pt"),
])
def test_a_failed_force_leaves_the_old_dataset_as_it_was(
        one_episode: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        extra: list[str], reason: str) -> None:
    out = tmp_path / "a.h5"
    shutil.copyfile(one_episode, out)
    before = out.read_bytes()
    capsys.readouterr()
    assert collect(out, "--force", *extra, episodes=1) == 2
    err = capsys.readouterr().err
    assert reason in err and err.count("\n") == 1, err
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]


def test_a_force_that_fails_while_driving_keeps_the_old_dataset(
        one_episode: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from cildrive.rollout import collect as collect_module

    out = tmp_path / "a.h5"
    shutil.copyfile(one_episode, out)
    before = out.read_bytes()

    def fail(*_args: object, **_kw: object) -> None:
        raise RuntimeError("the renderer died")

    monkeypatch.setattr(collect_module, "run_episodes", fail)
    with pytest.raises(RuntimeError, match="the renderer died"):
        collect(out, "--force", episodes=1)
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]


def _wait_for_episodes(proc: subprocess.Popen[bytes], out: Path, n: int,
                       timeout_s: float = 120.0) -> bool:
    """Wait until ``out`` holds ``n`` committed episodes (True), or ``proc`` ended or the
    time ran out (False)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        try:
            with Dataset(out) as ds:
                if ds.num_episodes >= n:
                    return True
        except DatasetError:  # not created yet (the writer moves it into place whole), or
            pass  # read in the middle of a commit: the collector is still writing; poll again
    return False


@pytest.mark.slow
def test_sigkill_then_resume_equals_an_uninterrupted_run(reference: Path,
                                                          tmp_path: Path) -> None:
    out = tmp_path / "killed.h5"
    cmd = [sys.executable, "-m", "cildrive.cli", "collect", "--scene", "narrow_track",
           "--episodes", "6", "--seed", "5", "--out", str(out), "--batch-size", "1", *SMALL]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert _wait_for_episodes(proc, out, 1), "no episode arrived"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    with Dataset(out) as ds:
        kept = ds.num_episodes
    assert 1 <= kept < 6  # killed in the middle, one car at a time
    assert collect(out, "--resume", "--batch-size", "3", episodes=6) == 0
    assert same_frames(reference, out)
