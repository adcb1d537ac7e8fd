"""A collection killed with SIGKILL leaves a file with exactly its finished episodes.

A real child process writes synthetic episodes in a loop and is killed (by the parent,
or by itself at a chosen step of the commit protocol); the file must then open with the
reader and hold every committed episode, intact, and nothing else. Resuming it must give
the same arrays as a collection that was never interrupted.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cildrive.core.errors import DatasetError
from cildrive.data.format import INPUT_FIELDS, parse_outcome
from cildrive.data.reader import Dataset
from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter

SHAPE = (32, 96, 3)
META = {"configs": {"sim": {"dt": 0.1}}, "seeds": {"seed": 11}}
RUNS = 12

CHILD = textwrap.dedent("""
    import os, signal, sys
    import h5py
    from cildrive.data.synthetic import synthetic_episode
    from cildrive.data.writer import DatasetWriter

    path, kill_run, kill_at = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    SHAPE, META, RUNS = (32, 96, 3), {META!r}, {RUNS}
    state = {{"run": -1, "resizes": 0, "syncs": 0}}

    def die(point):
        if state["run"] == kill_run and kill_at == point:
            os.kill(os.getpid(), signal.SIGKILL)

    resize, setitem = h5py.Dataset.resize, h5py.Dataset.__setitem__
    def patched_resize(self, *a, **k):
        resize(self, *a, **k)
        if self.name == "/episodes":
            die("row-resized")
        else:
            state["resizes"] += 1
            if state["resizes"] == 3:
                die("frames-partial")  # two frame datasets grown and written, one grown
    def patched_setitem(self, key, value):
        setitem(self, key, value)
        if self.name == "/episodes":
            die("row-written")  # the row is in HDF5's cache, not flushed
    h5py.Dataset.resize, h5py.Dataset.__setitem__ = patched_resize, patched_setitem
    sync = DatasetWriter._sync
    def patched_sync(self):
        sync(self)
        state["syncs"] += 1
        die("frames-flushed" if state["syncs"] == 1 else "committed")
    DatasetWriter._sync = patched_sync

    with DatasetWriter(path, metadata=META, image_shape=SHAPE, scenes=[("s", "name: s\\n")],
                       mode="resume") as w:
        done = w.completed_runs()
        for r in range(RUNS):
            if r in done:
                continue
            ep = synthetic_episode(r, 20 + 7 * (r % 5), SHAPE)
            state.update(run=r, resizes=0, syncs=0)
            print("begin", r, flush=True)
            w.write_episode(ep)
            print("done", r, flush=True)
""").format(META=META, RUNS=RUNS)


def _child(tmp_path: Path) -> Path:
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    return script


def _env() -> dict[str, str]:
    src = str(Path(__file__).resolve().parents[2] / "src")
    return {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _run_child(script: Path, path: Path, kill_run: int = -1, kill_at: str = "") -> int:
    proc = subprocess.run([sys.executable, str(script), str(path), str(kill_run), kill_at],
                          env=_env(), capture_output=True, text=True, timeout=120)
    return proc.returncode


def _assert_runs_intact(path: Path, runs: list[int]) -> None:
    with Dataset(path) as ds:
        assert [int(r) for r in ds.episodes["run_id"]] == runs
        for e, r in enumerate(runs):
            want = synthetic_episode(r, 20 + 7 * (r % 5), SHAPE)
            got = ds.frames(e)
            for name in INPUT_FIELDS:
                np.testing.assert_array_equal(
                    got[name], np.asarray(want.frames[name]).astype(got[name].dtype), name)
            assert (got["episode_index"] == e).all()
            assert ds.episode(e)["outcome"] == parse_outcome(want.outcome).label


def _reference(tmp_path: Path) -> Path:
    ref = tmp_path / "reference.h5"
    with DatasetWriter(ref, metadata=META, image_shape=SHAPE,
                       scenes=[("s", "name: s\n")]) as w:
        for r in range(RUNS):
            w.write_episode(synthetic_episode(r, 20 + 7 * (r % 5), SHAPE))
    return ref


def _assert_same_arrays(a: Path, b: Path) -> None:
    with Dataset(a) as da, Dataset(b) as db:
        assert da.num_frames == db.num_frames
        np.testing.assert_array_equal(da.episodes, db.episodes)
        for name in [*INPUT_FIELDS, "steer_label_norm", "episode_index", "frame_index"]:
            np.testing.assert_array_equal(da.field(name), db.field(name), name)
        assert da.scene_yaml(0) == db.scene_yaml(0)


@pytest.mark.parametrize(("kill_at", "committed"), [
    ("frames-partial", 5), ("frames-flushed", 5), ("row-resized", 5), ("row-written", 5),
    ("committed", 6),
])
@pytest.mark.slow
def test_sigkill_at_each_commit_step_keeps_exactly_the_finished_episodes(
        tmp_path: Path, kill_at: str, committed: int) -> None:
    script, path = _child(tmp_path), tmp_path / "data.h5"
    assert _run_child(script, path, kill_run=5, kill_at=kill_at) == -signal.SIGKILL
    with Dataset(path) as ds:
        assert not ds.clean  # the writer never closed it
    _assert_runs_intact(path, list(range(committed)))
    # resuming drops the partial episode and ends where an uninterrupted run ends
    assert _run_child(script, path) == 0
    with Dataset(path) as ds:
        assert ds.clean
        assert ds.attrs["history"][-1]["episodes_kept"] == committed
    _assert_same_arrays(path, _reference(tmp_path))


@pytest.mark.slow
def test_sigkill_from_outside_at_unplanned_moments(tmp_path: Path) -> None:
    """The parent kills the child as soon as it reads a progress line, then resumes."""
    script, path = _child(tmp_path), tmp_path / "data.h5"
    finished: list[int] = []
    for trigger in ("begin 2", "done 4", "begin 7", "begin 9"):
        proc = subprocess.Popen([sys.executable, str(script), str(path), "-1", ""],
                                env=_env(), stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("done"):
                finished.append(int(line.split()[1]))
            if line.strip() == trigger:
                if trigger.startswith("done"):
                    # a reader may look while the writer is alive (SWMR)
                    with Dataset(path) as live:
                        assert live.num_episodes >= len(finished)
                os.kill(proc.pid, signal.SIGKILL)
                break
        proc.wait()
        proc.stdout.close()
        assert proc.returncode == -signal.SIGKILL
        with Dataset(path) as ds:
            runs = [int(r) for r in ds.episodes["run_id"]]
        # every episode reported finished is there; at most one more slipped in before the kill
        assert runs[:len(finished)] == finished and len(runs) - len(finished) in (0, 1)
        _assert_runs_intact(path, runs)
        finished = runs
    assert _run_child(script, path) == 0
    _assert_same_arrays(path, _reference(tmp_path))


def test_a_second_writer_is_refused_while_the_first_holds_the_file(tmp_path: Path) -> None:
    path = tmp_path / "data.h5"
    with DatasetWriter(path, metadata=META, image_shape=SHAPE,
                       scenes=[("s", "name: s\n")]) as w:
        w.write_episode(synthetic_episode(0, 5, SHAPE))
        with pytest.raises(DatasetError, match=r"data\.h5"):
            DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="resume")
    _assert_runs_intact_len(path, 1)


def _assert_runs_intact_len(path: Path, n: int) -> None:
    with Dataset(path) as ds:
        assert ds.num_episodes == n and ds.clean


def _set_flags(path: Path, flags: int) -> None:
    """Mark a file as HDF5 does for a writer that never closed it."""
    import struct

    from cildrive.data.reader import _lookup3

    raw = bytearray(path.read_bytes()[:48])
    assert struct.unpack_from("<I", raw, 44)[0] == _lookup3(bytes(raw[:44]))  # HDF5's checksum
    raw[11] = flags
    struct.pack_into("<I", raw, 44, _lookup3(bytes(raw[:44])))
    with open(path, "r+b") as f:
        f.write(raw)


def test_stale_write_flags_are_cleared_when_no_writer_is_alive(tmp_path: Path) -> None:
    """HDF5 once left "open for write, not SWMR" on a killed SWMR writer's file."""
    path = _reference(tmp_path)
    _set_flags(path, 0b1)
    with pytest.raises(OSError, match="SWMR"):
        import h5py

        h5py.File(path, "r", swmr=True)
    with Dataset(path) as ds:
        assert not ds.clean
    _assert_runs_intact(path, list(range(RUNS)))
    with Dataset(path) as ds:  # the flags are cleared for good
        assert ds.clean
    _set_flags(path, 0b1)  # and a writer resumes such a file too
    with DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="resume") as w:
        assert w.completed_runs() == set(range(RUNS))
        w.write_episode(synthetic_episode(RUNS, 5, SHAPE))
    with Dataset(path) as ds:
        assert ds.clean and ds.num_episodes == RUNS + 1


def test_stale_flags_are_left_alone_while_a_writer_holds_the_file(tmp_path: Path) -> None:
    path, script = tmp_path / "data.h5", tmp_path / "hold.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        from cildrive.data.synthetic import synthetic_episode
        from cildrive.data.writer import DatasetWriter
        with DatasetWriter({str(path)!r}, metadata={META!r}, image_shape={SHAPE!r},
                           scenes=[("s", "name: s\\n")]) as w:
            w.write_episode(synthetic_episode(0, 5, {SHAPE!r}))
            print("ready", flush=True)
            sys.stdin.readline()  # hold the file until the parent says so
    """))
    proc = subprocess.Popen([sys.executable, str(script)], env=_env(), text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        _set_flags(path, 0b1)
        with pytest.raises(DatasetError, match="another process"):
            Dataset(path)
        assert path.read_bytes()[11] == 0b1  # not touched under a live writer
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        for stream in (proc.stdin, proc.stdout):
            if stream is not None:
                stream.close()
