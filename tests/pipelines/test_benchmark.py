"""The benchmark: leaderboard numbers from a fake result set (exact driving score, success
%), the report writers, and ``cildrive benchmark`` on a tiny expert run (resume, refusals)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import torch

from cildrive.cli.main import main
from cildrive.pipelines.benchmark import check_leakage
from cildrive.rollout.leaderboard import driving_score, leaderboard_metrics, penalty
from cildrive.rollout.leakage import LeakageError
from cildrive.rollout.suite import CILDRIVE_V1
from cildrive.sim.scene_io import scene_digest
from cildrive.viz.benchmark import benchmark_markdown


def _run(outcome: str, rc: float, distance_m: float = 100.0, crash: Any = None,
         crossings: Any = None) -> dict[str, Any]:
    out = {"outcome": outcome, "route_completion": rc, "distance_m": distance_m,
           "crash": crash}
    if crossings is not None:
        out["crossings"] = crossings
    return out


FAKE = [
    _run("success", 1.0),
    _run("success", 1.0),
    _run("crash", 0.5, crash={"kind": "obstacle", "obstacle_kind": "parked_car"}),
    _run("crash", 0.4, crash={"kind": "edge", "obstacle_kind": None}),
    _run("route_deviation", 0.3),
    _run("timeout", 0.8, distance_m=500.0),
]


def test_penalties_and_driving_score() -> None:
    assert penalty(FAKE[0]) == 1.0 and penalty(FAKE[4]) == 1.0
    assert penalty(FAKE[2]) == 0.60 and penalty(FAKE[3]) == 0.65
    assert penalty(_run("crash", 0.1, crash={"obstacle_kind": "cone"})) == 0.65
    assert driving_score(FAKE[2]) == pytest.approx(0.30)


def test_leaderboard_metrics_of_a_fake_set() -> None:
    m = leaderboard_metrics(FAKE)
    assert m["runs"] == 6 and m["successes"] == 2
    assert m["success_pct"] == pytest.approx(100 * 2 / 6)
    assert m["crashes_per_100"] == pytest.approx(100 * 2 / 6)
    assert m["route_deviations_per_100"] == pytest.approx(100 / 6)
    assert m["timeouts_per_100"] == pytest.approx(100 / 6)
    assert m["route_completion"] == pytest.approx((1 + 1 + 0.5 + 0.4 + 0.3 + 0.8) / 6)
    # DS = 100 * mean(1, 1, 0.5 * 0.60, 0.4 * 0.65, 0.3, 0.8)
    assert m["driving_score"] == pytest.approx(100 * (1 + 1 + 0.30 + 0.26 + 0.3 + 0.8) / 6)
    assert m["distance_km"] == pytest.approx(1.0)
    assert m["infractions"] == 3 and m["infractions_per_km"] == pytest.approx(3.0)
    assert m["command_accuracy"] is None  # no run reports crossings


def test_command_accuracy_from_crossings() -> None:
    runs = [_run("success", 1.0, crossings=[
        {"commanded": "left", "taken": "left", "correct": True},
        {"commanded": "straight", "taken": "right", "correct": False}]),
        _run("success", 1.0, crossings=[
            {"commanded": "left", "taken": "left", "correct": True},
            # the run ended inside this zone: no exit taken, not counted
            {"commanded": "right", "taken": None, "correct": None}])]
    m = leaderboard_metrics(runs)
    assert m["command_accuracy"] == pytest.approx(2 / 3)
    assert m["command_accuracy_by_purpose"] == {
        "left": {"commanded": 2, "correct": 2, "accuracy": 1.0},
        "straight": {"commanded": 1, "correct": 0, "accuracy": 0.0}}


def test_markdown_has_a_row_per_split_and_driver() -> None:
    row = {"split": "trained", "driver": "policy", "scenes": 1, "runs_per_scene": 6,
           "seeds": [1010000], "figure": "figures/trained.png", "wall_time_s": 3.0,
           **leaderboard_metrics(FAKE)}
    row["per_scene"] = [dict(row, scene="narrow_track", seed=1010000)]
    expert = dict(row, driver="expert")
    text = benchmark_markdown({"suite": "cildrive-v1", "suite_version": 1, "comparable": False,
                               "runs_scale": 0.1, "splits": ["trained"],
                               "rows": [row, expert]})
    assert "**Not comparable**" in text
    assert "| trained | policy | 6 | 33.3 | 33.3 | 16.7 | 16.7 | 0.667 | 3.00 | n/a | 61.0 |" \
        in text
    assert "| trained | expert | 6 |" in text
    assert "![trained](figures/trained.png)" in text


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_cli_tiny_expert_benchmark(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "b"
    argv = ["benchmark", "--driver", "expert", "--suite", "cildrive-v1", "--out", str(out),
            "--splits", "trained", "--runs-scale", "0.03", "--no-progress"]
    code, _, err = _cli(argv, capsys)
    assert code == 0, err
    report = json.loads((out / "report.json").read_text())
    assert report["suite"] == "cildrive-v1" and report["comparable"] is False
    (row,) = report["rows"]
    assert (row["split"], row["driver"], row["runs_per_scene"], row["runs"]) == \
        ("trained", "expert", 2, 4)
    assert row["seeds"] == [1010000, 1010001] and row["success_pct"] == 100.0
    assert [s["scene"] for s in row["per_scene"]] == ["narrow_track", "parking_lot"]
    assert (out / "figures" / "trained.png").stat().st_size > 0
    assert "| trained | expert | 4 | 100.0 |" in (out / "report.md").read_text()
    # a finished report is kept
    code, _, err = _cli(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and "report.json: exists" in err
    # an interrupted one continues: the scenes' results are reused, not run again
    cached = out / "results" / "expert" / "trained" / "narrow_track.json"
    before = cached.stat().st_mtime_ns
    (out / "report.json").unlink()
    code, _, err = _cli(argv, capsys)
    assert code == 0, err
    assert cached.stat().st_mtime_ns == before
    # ... but not with other settings
    (out / "report.json").unlink()
    code, _, err = _cli([*argv[:-2], "0.05", "--no-progress"], capsys)
    assert code == 2 and "runs_scale" in err and err.count("\n") == 1


@pytest.mark.parametrize("argv,needle", [
    (["--driver", "expert", "--suite", "v9"], "--suite: unknown suite 'v9'"),
    (["--driver", "expert", "--splits", "trained,nope"], "no split 'nope'"),
    (["--checkpoint", "missing.pt"], "missing.pt"),
    (["--driver", "expert", "--runs-scale", "0"], "--runs-scale"),
    ([], "--checkpoint C or --driver expert"),
])
def test_cli_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                   argv: list[str], needle: str) -> None:
    code, _, err = _cli(["benchmark", *argv, "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "o" / "report.json").exists()


def test_cli_list(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _cli(["benchmark", "--list", "--json"], capsys)
    assert code == 0
    splits = json.loads(out)["cildrive-v1"]["splits"]
    assert [(s["name"], s["runs"]) for s in splits] == [
        ("trained", 140), ("unseen-layout", 140), ("unseen-appearance", 140), ("dense", 140)]


# ---------------------------------------------------------------------------- leakage
def _with_provenance(tiny_run: Path, tmp_path: Path, split_name: str, runs: list[int]) -> Path:
    """The tiny run's checkpoint, claiming training episodes of the first scene of a split
    at that scene's benchmark seed (as if someone had collected at the benchmark's seeds)."""
    split = CILDRIVE_V1.split(split_name)
    recipe = split.scenes[0]
    ck = torch.load(tiny_run / "best.pt", map_location="cpu", weights_only=True)
    prov = ck["data_provenance"]
    prov["datasets"][0]["episodes"].append({
        "scene": recipe.name, "scene_sha256": scene_digest(recipe.build()),
        "seed_entropy": split.scene_seed(0), "runs": [[r, r] for r in runs]})
    out = tmp_path / "leaky.pt"
    torch.save(ck, out)
    return out


@pytest.mark.slow
def test_benchmark_names_runs_that_repeat_training_episodes(tiny_run: Path,
                                                            tmp_path: Path) -> None:
    ck = _with_provenance(tiny_run, tmp_path, "trained", [0, 1, 5])
    split = CILDRIVE_V1.split("trained")
    lines: list[str] = []
    got = check_leakage(ck, [split], 2 / 70, strict=False, warn=lines.append)  # 2 runs a scene
    first = got["trained"][split.scenes[0].name]
    assert first["checked"] is True and first["repeated_runs"] == [0, 1]
    assert got["trained"][split.scenes[1].name]["repeated_runs"] == []
    assert len(lines) == 1 and lines[0].startswith("warning: 2 of 2 runs repeat training")
    assert "seed 1010000, runs 0-1" in lines[0]
    with pytest.raises(LeakageError, match=r"benchmark --strict: split trained, scene "
                                           r"narrow_track: 2 of 2 runs repeat"):
        check_leakage(ck, [split], 2 / 70, strict=True, warn=lines.append)
    # the other split's scenes and seeds are untouched by these episodes
    clean = check_leakage(ck, [CILDRIVE_V1.split("dense")], 0.03, strict=True)
    assert all(v["repeated_runs"] == [] for v in clean["dense"].values())


def test_benchmark_strict_refuses_before_writing(tiny_run: Path, tmp_path: Path) -> None:
    ck = _with_provenance(tiny_run, tmp_path, "trained", [0])
    out = tmp_path / "bench"
    code = main(["benchmark", "--checkpoint", str(ck), "--out", str(out), "--splits",
                 "trained", "--runs-scale", "0.01", "--strict", "--no-progress"])
    assert code == 2 and not out.exists()
