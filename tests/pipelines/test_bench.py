"""``bench eval`` and the memory measurement of ``bench collect`` / ``bench eval``: the
documented keys with values that follow from the request (frames counted exactly), the
slope estimator against closed forms, and the flags through ``main()``."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cildrive.cli.main import main
from cildrive.core.memory import (
    MIB,
    growth_per_1000_frames,
    least_squares_slope,
    memory_report,
    process_rss_bytes,
    tree_rss_bytes,
)
from cildrive.pipelines.bench import collect_episodes_for
from cildrive.pipelines.bench_eval import bench_eval

EVAL_KEYS = {"benchmark", "mode", "checkpoint", "scene", "envs", "camera_hw", "steps",
             "repeats", "warmup", "frames", "decisions", "episodes_ended", "fps", "fps_runs",
             "step_ms", "render_ms_per_step", "inference_ms_per_step", "physics_ms_per_step",
             "other_ms_per_step", "memory", "device", "precision", "threads", "cpus",
             "machine"}
DAGGER_KEYS = {"expert_ms_per_step", "record_ms_per_step", "episodes_written",
               "frames_written", "bytes_per_frame"}
MEMORY_KEYS = {"source", "samples", "frames", "warmup_frames", "start_rss_mib",
               "peak_rss_mib", "end_rss_mib", "growth_mib_per_1000_frames",
               "growth_halves_mib_per_1000_frames", "processes", "processes_fitted"}


# ------------------------------------------------------------------------ the estimator
def test_the_slope_is_exact_on_a_line() -> None:
    frames = np.arange(0, 20_000, 50, dtype=np.float64)
    rss = 300 * MIB + 2048.0 * frames  # 2 KiB per frame
    assert least_squares_slope(frames, rss) == pytest.approx(2048.0, rel=1e-12)
    assert growth_per_1000_frames(frames, rss) == pytest.approx(2048.0 * 1000 / MIB,
                                                                rel=1e-12)
    assert least_squares_slope([5.0], [1.0]) == 0.0  # one point: no slope
    assert least_squares_slope([3.0, 3.0], [1.0, 2.0]) == 0.0  # no spread in x


def test_the_slope_is_about_zero_on_flat_noise() -> None:
    rng = np.random.default_rng(0)
    frames = np.arange(0, 20_000, 50, dtype=np.float64)
    rss = 500 * MIB + rng.normal(0.0, 1.0, frames.size) * MIB  # 1 MiB of jitter
    # the slope's standard deviation here is 1 MiB / (sqrt(400) 20000 / sqrt(12)):
    # 0.009 MiB per 1,000 frames
    assert abs(growth_per_1000_frames(frames, rss)) < 0.04


def test_the_halves_tell_a_leak_from_settling() -> None:
    frames = np.arange(0, 20_000, 100, dtype=np.float64)
    leak = 200 * MIB + 1024.0 * frames  # 1 KiB a frame, all along
    settling = 200 * MIB + np.minimum(frames, 10_000) * 1024.0  # then flat
    halves = memory_report(frames, leak, [1] * frames.size, warmup_frames=0)[
        "growth_halves_mib_per_1000_frames"]
    assert halves == pytest.approx([1000 / 1024] * 2, rel=1e-12)
    halves = memory_report(frames, settling, [1] * frames.size,
                           warmup_frames=0)[
        "growth_halves_mib_per_1000_frames"]
    assert halves[0] == pytest.approx(1000 / 1024, rel=1e-12) and halves[1] == 0.0


def test_the_report_fits_after_the_warmup_only() -> None:
    frames = np.arange(0, 1000, 10, dtype=np.float64)
    rss = np.where(frames < 200, 100 * MIB + frames * MIB, 400 * MIB)  # grows, then flat
    report = memory_report(frames, rss, [1] * 10 + [3] * 90, warmup_frames=200)
    assert set(report) == MEMORY_KEYS
    assert report["growth_mib_per_1000_frames"] == 0.0
    assert report["growth_halves_mib_per_1000_frames"] == [0.0, 0.0]
    assert report["samples"] == 80 and report["frames"] == 790.0
    assert report["start_rss_mib"] == report["end_rss_mib"] == 400.0
    assert report["peak_rss_mib"] == 400.0 and report["processes"] == 3
    assert report["processes_fitted"] == 3


def test_the_report_leaves_out_samples_of_another_process_count() -> None:
    frames = np.arange(0, 1000, 10, dtype=np.float64)
    rss = np.full(frames.size, 900 * MIB)
    processes = np.full(frames.size, 3)
    rss[-10:], processes[-10:] = 300 * MIB, 1  # the workers have ended
    rss[40], processes[40] = 1800 * MIB, 4  # a forked child shows its parent's pages
    report = memory_report(frames, rss, processes, warmup_frames=0)
    assert report["growth_mib_per_1000_frames"] == 0.0 and report["samples"] == 89
    assert report["processes_fitted"] == 3 and report["processes"] == 4
    assert report["peak_rss_mib"] == 1800.0 and report["end_rss_mib"] == 300.0
    with pytest.raises(ValueError, match="1-D"):
        least_squares_slope([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="one length"):
        memory_report(frames, rss, [1], warmup_frames=0)


def test_the_tree_holds_the_children() -> None:
    own = process_rss_bytes()
    assert own is not None and own > 10 * MIB  # an interpreter with numpy loaded
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"],
                             stdin=subprocess.PIPE)
    try:
        got = tree_rss_bytes()
        assert got is not None
        total, processes = got
        assert processes >= 2 and total > own * 0.9
        child_rss = process_rss_bytes(child.pid)
        assert child_rss is not None and child_rss > 0
    finally:
        assert child.stdin is not None
        child.stdin.close()
        child.wait(timeout=60)
    assert process_rss_bytes(child.pid) is None  # gone: no number


def test_episodes_for_frames_follow_the_cruise_speed() -> None:
    # 60 m at 15 km/h in 0.1 s steps: at least 144 steps an episode
    assert collect_episodes_for(20_000, 60.0) == math.ceil(20_000 / 144)
    assert collect_episodes_for(144, 60.0) == 1 and collect_episodes_for(145, 60.0) == 2


# --------------------------------------------------------------------------- bench eval
def test_bench_eval_counts_every_decision(tiny_run: Path) -> None:
    r = bench_eval(tiny_run / "best.pt", envs=4, frames=7, repeats=3, warmup=1, memory=True)
    assert set(r) == EVAL_KEYS
    assert r["benchmark"] == "eval" and r["mode"] == "policy" and r["scene"] == "narrow_track"
    assert r["steps"] == 2  # 7 frames rounded up to whole steps of 4 cars
    assert r["frames"] == r["decisions"] == 4 * 2 * 3
    assert r["camera_hw"] == [32, 96] and len(r["fps_runs"]) == 3
    # one timed run is the median of both: fps x ms per step = cars x 1000
    assert r["fps"] * r["step_ms"] == pytest.approx(4 * 1000.0, rel=1e-9)
    for part in ("render", "inference", "physics"):
        assert 0 < r[f"{part}_ms_per_step"] < r["step_ms"]
    assert r["other_ms_per_step"] >= 0
    m = r["memory"]
    assert set(m) == MEMORY_KEYS
    # a sample after every step, from the end of the warm-up to the end
    assert m["samples"] == 2 * 3 + 1 and m["frames"] == 24.0 and m["processes"] >= 1
    assert m["start_rss_mib"] <= m["peak_rss_mib"] and m["end_rss_mib"] <= m["peak_rss_mib"]


def test_bench_eval_dagger_records_while_the_policy_drives(tiny_run: Path) -> None:
    r = bench_eval(tiny_run / "best.pt", envs=3, frames=3, repeats=1, warmup=0,
                   dagger=True, memory=False)
    assert set(r) == EVAL_KEYS | DAGGER_KEYS
    assert r["mode"] == "dagger" and r["memory"] is None
    assert r["frames"] == r["decisions"] == 3
    assert r["expert_ms_per_step"] > 0 and r["record_ms_per_step"] > 0
    assert r["episodes_written"] >= 0 and r["frames_written"] >= 0
    if r["frames_written"]:
        assert r["bytes_per_frame"] > 0


def test_bench_eval_refuses_bad_counts(tiny_run: Path) -> None:
    from cildrive.core.errors import ConfigError

    with pytest.raises(ConfigError, match="--warmup"):
        bench_eval(tiny_run / "best.pt", warmup=-1)


# ------------------------------------------------------------------------------ the CLI
def _run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_bench_eval_through_the_cli(tiny_run: Path, capsys: pytest.CaptureFixture[str]
                                    ) -> None:
    ck = str(tiny_run / "best.pt")
    base = ["bench", "eval", "--checkpoint", ck, "--envs", "2", "--frames", "2",
            "--repeats", "1", "--warmup", "0"]
    code, out, _ = _run(capsys, [*base, "--json", "--memory", "--seed", "3"])
    assert code == 0
    r = json.loads(out)
    assert r["frames"] == r["decisions"] == 2 and r["envs"] == 2
    assert r["memory"]["samples"] == 2 and r["memory"]["frames"] == 2.0  # before, after
    code, out, _ = _run(capsys, base)
    assert code == 0 and "frames/s (2 cars, 96x32" in out and "inference" in out
    code, out, err = _run(capsys, [*base, "--threads", "0"])
    assert code == 2 and out == "" and err.count("\n") == 1 and "--threads" in err
    code, out, err = _run(capsys, ["bench", "eval", "--checkpoint", str(tiny_run / "no.pt")])
    assert code == 2 and "no.pt" in err and err.count("\n") == 1
    code, out, err = _run(capsys, [*base, "--frames", "0"])
    assert code == 2 and "--frames" in err


@pytest.mark.slow
def test_bench_collect_memory_through_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, ["bench", "collect", "--frames", "60", "--route-length", "15",
                                 "--repeats", "1", "--memory", "--json"])
    assert code == 0
    r = json.loads(out)
    assert r["episodes"] == collect_episodes_for(60, 15.0) and r["frames"] >= 60
    m = r["memory"]
    assert set(m) == MEMORY_KEYS | {"frames_axis"} and m["samples"] >= 2
    assert m["processes"] >= 1 and m["peak_rss_mib"] >= m["start_rss_mib"] > 10
    code, out, _ = _run(capsys, ["bench", "collect", "--episodes", "1", "--route-length",
                                 "15", "--repeats", "1", "--json"])
    assert code == 0 and json.loads(out)["memory"] is None  # off unless asked or long
