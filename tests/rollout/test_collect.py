"""``cildrive collect`` end to end: determinism, workers, SIGKILL then --resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cildrive.cli.main import main
from cildrive.data.reader import Dataset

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


def test_same_seed_same_arrays_and_workers_do_not_change_them(tmp_path: Path) -> None:
    assert collect(tmp_path / "a.h5") == 0
    assert collect(tmp_path / "b.h5") == 0
    assert collect(tmp_path / "c.h5", "--workers", "2") == 0
    assert same_frames(tmp_path / "a.h5", tmp_path / "b.h5")
    assert same_frames(tmp_path / "a.h5", tmp_path / "c.h5")


def test_existing_output_is_kept_without_force(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "a.h5"
    out.write_bytes(b"precious")
    assert collect(out) == 2
    assert "exists" in capsys.readouterr().err
    assert out.read_bytes() == b"precious"


@pytest.mark.parametrize(("extra", "reason"), [
    (["--seed", "-1"], "--seed: must be >= 0, got -1"),
    (["--scene", "no_such_scene.yaml"], "no_such_scene"),
    (["--checkpoint", "no_such.pt"], "no_such.pt"),
])
def test_a_failed_force_leaves_the_old_dataset_as_it_was(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str],
        reason: str) -> None:
    out = tmp_path / "a.h5"
    assert collect(out, episodes=1) == 0
    before = out.read_bytes()
    capsys.readouterr()
    assert collect(out, "--force", *extra, episodes=1) == 2
    err = capsys.readouterr().err
    assert reason in err and err.count("\n") == 1, err
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]


def test_a_force_that_fails_while_driving_keeps_the_old_dataset(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from cildrive.rollout import collect as collect_module

    out = tmp_path / "a.h5"
    assert collect(out, episodes=1) == 0
    before = out.read_bytes()

    def fail(*_args: object, **_kw: object) -> None:
        raise RuntimeError("the renderer died")

    monkeypatch.setattr(collect_module, "run_episodes", fail)
    with pytest.raises(RuntimeError, match="the renderer died"):
        collect(out, "--force", episodes=1)
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]


@pytest.mark.slow
def test_sigkill_then_resume_equals_an_uninterrupted_run(tmp_path: Path) -> None:
    ref = tmp_path / "ref.h5"
    assert collect(ref, episodes=6) == 0
    out = tmp_path / "killed.h5"
    cmd = [sys.executable, "-m", "cildrive.cli", "collect", "--scene", "narrow_track",
           "--episodes", "6", "--seed", "5", "--out", str(out), "--batch-size", "1", *SMALL]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            time.sleep(0.2)
            if proc.poll() is not None:
                break
            try:
                with Dataset(out) as ds:
                    if ds.num_episodes >= 1:
                        break
            except Exception:  # not created yet, or being created
                continue
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    with Dataset(out) as ds:
        kept = ds.num_episodes
    assert 1 <= kept < 6  # killed in the middle, one car at a time
    assert collect(out, "--resume", "--batch-size", "3", episodes=6) == 0
    assert same_frames(ref, out)
