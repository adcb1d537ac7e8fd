"""Evaluation: the metrics of a set of runs, and ``cildrive evaluate`` end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cildrive.cli.main import main
from cildrive.rollout.evaluate import metrics
from cildrive.rollout.harness import EpisodeResult


def result(run_id: int, outcome: str, *, crash: dict | None = None, completion: float = 1.0,
           distance: float = 100.0, lateral: float = 0.1,
           clearance: float | None = 1.0) -> EpisodeResult:
    z = np.zeros(3)
    return EpisodeResult(
        run_id=run_id, seed=0, scene="s", start="start0", outcome=outcome, crash=crash,
        route_length_m=100.0, route_completion=completion, distance_m=distance,
        duration_s=30.0, steps=300, mean_abs_lateral_error_m=lateral,
        max_abs_lateral_error_m=2 * lateral, min_clearance_m=clearance,
        min_edge_clearance_m=0.5 + run_id, noisy=False, noise_events=0,
        trajectory=np.zeros((300, 3)), final_pose=z, purposes=np.zeros(300, dtype=np.int64),
        speed_mps=np.zeros(300), steer_label_wheel_deg=np.zeros(300),
        steer_applied_wheel_deg=np.zeros(300))


def test_metrics_count_and_average() -> None:
    hit = {"kind": "obstacle", "obstacle_id": "p", "obstacle_kind": "pillar", "x": 1.0,
           "y": 2.0, "time_s": 3.0}
    edge = {"kind": "edge", "obstacle_id": None, "obstacle_kind": None, "x": 0.0, "y": 0.0,
            "time_s": 1.0}
    rs = [result(0, "success"), result(1, "success", clearance=0.3),
          result(2, "crash", crash=hit, completion=0.5, distance=50.0, clearance=0.0),
          result(3, "crash", crash=edge, completion=0.25, distance=25.0),
          result(4, "timeout", completion=0.25, distance=25.0)]
    m = metrics(rs)
    assert (m["runs"], m["successes"], m["crashes"], m["timeouts"]) == (5, 2, 2, 1)
    assert m["success_rate"] == 0.4 and m["crash_rate"] == 0.4 and m["timeout_rate"] == 0.2
    assert m["crashes_by_kind"] == {"obstacle": 1, "edge": 1}
    assert m["crashes_by_obstacle_kind"] == {"pillar": 1}
    assert m["route_completion"] == pytest.approx(0.6)
    assert m["distance_km"] == pytest.approx(0.3)
    assert m["km_per_crash"] == pytest.approx(0.15)
    assert m["min_clearance_m"] == 0.0 and m["min_edge_clearance_m"] == 0.5
    assert metrics([result(0, "success", clearance=None)])["min_clearance_m"] is None


@pytest.mark.slow
def test_cli_evaluate_writes_a_report_and_refuses_to_overwrite(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "ev"
    args = ["evaluate", "--driver", "expert", "--scene", "narrow_track", "--runs", "3",
            "--seed", "2", "--out", str(out), "--batch-size", "2", "--route-length", "35",
            "--no-progress"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "3 runs" in printed and f"wrote {out / 'report.json'}" in printed
    report = json.loads((out / "report.json").read_text())
    for key in ("route_deviations", "route_deviation_rate", "command_accuracy",
                "command_accuracy_by_purpose", "command_confusion"):
        assert key in report, key
    assert report["route_deviations"] == 0 and "0 left the route" in printed
    assert all("deviation" in r and "crossings" in r for r in report["per_run"])
    for key in ("runs", "crashes", "crash_rate", "success_rate", "timeouts", "route_completion",
                "mean_abs_lateral_error_m", "min_clearance_m", "per_run", "scene", "driver",
                "code_version", "config", "seed"):
        assert key in report, key
    assert report["runs"] == 3 and len(report["per_run"]) == 3
    assert report["scene"] == "narrow_track" and report["driver"] == "expert"
    # the expert drives 35 m of the narrow track without fault, every time
    assert (report["successes"], report["crashes"], report["timeouts"]) == (3, 0, 0)
    assert [r["outcome"] for r in report["per_run"]] == ["success"] * 3
    assert report["config"]["sim"]["route_length_m"] == 35.0
    assert report["config"]["sim"]["render"] is False  # the expert needs no camera
    assert report["config"]["sim"]["start_lateral_noise_m"] == 0.3
    assert report["code_version"]["version"]
    first = report["per_run"][0]
    assert {"run_id", "seed", "outcome", "crash", "distance_m", "duration_s"} <= set(first)

    before = (out / "report.json").read_bytes()
    assert main(args) == 2  # exists: refused
    assert "--force" in capsys.readouterr().err
    assert (out / "report.json").read_bytes() == before
    assert main([*args, "--force", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["runs"] == 3 and again["report"].endswith("report.json")
    # Same seed, same runs: the per-run results repeat exactly.
    assert json.loads((out / "report.json").read_text())["per_run"] == report["per_run"]


def test_cli_evaluate_reports_bad_input_in_one_line(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["evaluate", "--scene", "no_such_scene", "--runs", "1",
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cildrive: error:") and len(err.splitlines()) == 1
    assert not (tmp_path / "x").exists()
    assert main(["evaluate", "--scene", "narrow_track", "--runs", "0",
                 "--out", str(tmp_path / "y")]) == 2


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["narrow_track", "parking_lot"])
def test_the_expert_is_good_on_the_built_in_scenes(scene: str) -> None:
    """The issue's bar: at least 99 of 100 seeded runs (perturbed starts, random 150 m
    routes) without a crash. Measured: 100 of 100 on both (docs/expert.md)."""
    from cildrive.expert.driver import ExpertDriver
    from cildrive.rollout.harness import evaluation_sim_config, run_episodes

    # all 100 cars in one batch: the results do not depend on the batch size
    # (tests/rollout/test_rollout.py), and 100 at once is about 12 % faster than 16
    results = run_episodes(scene, lambda sc, cfg: ExpertDriver(sc, cfg.vehicle), runs=100,
                           seed=0, sim_config=evaluation_sim_config(render=False),
                           progress=False, batch_size=100)
    m = metrics(results)
    assert m["crashes"] <= 1, [r.crash for r in results if r.crash]
    assert m["timeouts"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["narrow_track_dynamic", "parking_lot_dynamic"])
def test_the_expert_yields_on_the_dynamic_scenes(scene: str) -> None:
    """The issue's bar is 99 of 100 runs without a collision (measured: 100 of 100 on both,
    docs/expert.md); here 16 of them, with stops made and none of them into an agent. The
    least gap is the avoidance margin (0.5 m) less tracking error: in the track the
    expert passes the slow car beside it."""
    from cildrive.expert.driver import ExpertDriver
    from cildrive.rollout.harness import evaluation_sim_config, run_episodes

    results = run_episodes(scene, lambda sc, cfg: ExpertDriver(sc, cfg.vehicle), runs=16,
                           seed=0, sim_config=evaluation_sim_config(render=False),
                           progress=False, batch_size=16)
    m = metrics(results)
    assert m["crashes"] == 0 and m["timeouts"] == 0, [r.crash for r in results if r.crash]
    assert m["stops"] >= 3 and m["min_agent_clearance_m"] > 0.4


# ------------------------------------------------------------------ learned policies
class FakePredictor:
    """A predictor that steers straight and remembers the images it saw."""

    camera_hw = (16, 48)

    def __init__(self) -> None:
        self.info = {"checkpoint": "fake.pt", "epoch": 3}
        self.shapes: set[tuple[int, ...]] = set()
        self.brightness: list[float] = []

    def predict(self, images: np.ndarray, purposes: np.ndarray,
                speeds_mps: np.ndarray) -> np.ndarray:
        self.shapes.add(images.shape[1:])
        self.brightness.append(float(images.mean()))
        return np.zeros(len(images))


def test_a_learned_policy_is_evaluated_with_its_camera_and_reported(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from matplotlib.image import imread

    from cildrive.pipelines.evaluate import evaluate
    from cildrive.policy.runtime import RuntimeConfig
    from cildrive.sim.scene_io import dump_scene
    from cildrive.sim.testing import corridor

    scene = dump_scene(corridor(wall_at_m=15.0), tmp_path / "corridor.yaml")
    pred = FakePredictor()
    report, path = evaluate(str(scene), predictor=pred, runs=3, seed=1, out_dir=tmp_path / "ev",
                            batch_size=2, runtime_config=RuntimeConfig(filter_cutoff_hz=1.0),
                            sim_overrides={"route_length_m": 25.0}, progress=False)
    assert pred.shapes == {(16, 48, 3)} and min(pred.brightness) > 0  # rendered, its size
    assert report["driver"] == "policy" and report["checkpoint"] == pred.info
    assert report["config"]["driver"]["filter_cutoff_hz"] == 1.0
    assert report["config"]["sim"]["render"] is True
    assert report["config"]["sim"]["camera"]["width"] == 48
    # Straight on into the wall across the road, every time.
    assert (report["runs"], report["crashes"], report["crash_rate"]) == (3, 3, 1.0)
    assert {r["crash"]["obstacle_id"] for r in report["per_run"]} == {"wall"}
    assert all(r["seed"] == 1 and r["distance_m"] > 5 and r["duration_s"] > 1
               for r in report["per_run"])
    # the fake policy always answers 0 degrees: the command never moves
    assert report["steering_smoothness"] == 0.0
    assert [r["steering_smoothness"] for r in report["per_run"]] == [0.0] * 3
    saved = json.loads(path.read_text())
    assert saved["files"] == {"markdown": "report.md", "figure": "trajectories.png"}
    md = (path.parent / "report.md").read_text()
    assert "| crashes | 3 (100.0 %; 100.0 per 100 runs) |" in md and "fake.pt" in md
    image = imread(path.parent / "trajectories.png")
    red = (image[..., 0] > 0.8) & (image[..., 1] < 0.25) & (image[..., 2] < 0.25)
    assert red.sum() > 50  # the red trajectories were drawn, not only the map


def test_cli_evaluate_with_a_bad_checkpoint_is_one_line_and_exit_2(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    base = ["evaluate", "--scene", "narrow_track", "--runs", "1", "--no-progress"]
    missing = tmp_path / "nope.pt"
    assert main([*base, "--checkpoint", str(missing), "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"cildrive: error: {missing}: no such file"
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint")
    assert main([*base, "--checkpoint", str(garbage), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cildrive: error: {garbage}: ") and len(err.splitlines()) == 1
    assert main([*base, "--checkpoint", str(garbage), "--driver", "expert",
                 "--out", str(tmp_path / "c")]) == 2
    assert "exclude each other" in capsys.readouterr().err
    assert main([*base, "--filter-cutoff-hz", "1", "--out", str(tmp_path / "d")]) == 2
    assert "--checkpoint" in capsys.readouterr().err
    assert not any((tmp_path / d).exists() for d in "abcd")


def crossed(run_id: int, outcome: str, *pairs: tuple[str, str | None]) -> EpisodeResult:
    """A run with crossings (commanded, taken); taken None: ended inside the zone."""
    r = result(run_id, outcome)
    r.crossings = [{"intersection": f"x{k}", "commanded": c, "taken": t,
                    "correct": None if t is None else t == c}
                   for k, (c, t) in enumerate(pairs)]
    return r


def test_command_accuracy_and_confusion_count_decided_crossings_only() -> None:
    rs = [crossed(0, "success", ("left", "left"), ("straight", "straight")),
          crossed(1, "route_deviation", ("left", "left"), ("right", "straight")),
          crossed(2, "crash", ("straight", None)),
          crossed(3, "timeout")]
    m = metrics(rs)
    assert (m["route_deviations"], m["route_deviation_rate"]) == (1, 0.25)
    assert m["command_accuracy"] == pytest.approx(3 / 4)
    assert m["command_accuracy_by_purpose"] == {
        "straight": {"commanded": 1, "correct": 1, "accuracy": 1.0},
        "left": {"commanded": 2, "correct": 2, "accuracy": 1.0},
        "right": {"commanded": 1, "correct": 0, "accuracy": 0.0}}
    assert m["command_confusion"] == {"straight": {"straight": 1}, "left": {"left": 2},
                                      "right": {"straight": 1}}
    none = metrics([crossed(0, "crash", ("left", None))])
    assert none["command_accuracy"] is None
    assert none["command_accuracy_by_purpose"]["left"] == {"commanded": 0, "correct": 0,
                                                           "accuracy": None}
