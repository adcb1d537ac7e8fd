"""One tiny run through the real CLI: collect, train one short epoch, evaluate, DAgger."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cildrive.cli.main import main
from cildrive.data.reader import open_dataset
from support import tiny_set_args

pytestmark = pytest.mark.slow


def test_collect_train_evaluate_dagger(tmp_path: Path) -> None:
    from cildrive.sim.scene_io import dump_scene
    from cildrive.sim.testing import junction

    scene = str(dump_scene(junction(), tmp_path / "junction.yaml"))
    data = tmp_path / "expert.h5"
    assert main(["collect", "--scene", scene, "--episodes", "3", "--seed", "0", "--out",
                 str(data), "--route-length", "30", "--width", "96", "--height", "32",
                 "--noise-probability", "1", "--no-progress"]) == 0
    with open_dataset(data) as ds:
        assert ds.num_episodes == 3
        assert all(ds.episode(i)["noise"] for i in range(3))

    run = tmp_path / "run"
    assert main(["train", "--data", str(data), "--config", "cpu", *tiny_set_args(),
                 "--out", str(run), "--no-progress"]) == 0
    assert (run / "best.pt").is_file() and (run / "metrics.csv").is_file()

    out = tmp_path / "eval"
    assert main(["evaluate", "--checkpoint", str(run / "best.pt"), "--scene", scene,
                 "--runs", "2", "--seed", "3", "--route-length", "30", "--out", str(out),
                 "--no-progress"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["runs"] == 2 and len(report["per_run"]) == 2
    assert report["successes"] + report["crashes"] + report["timeouts"] == 2
    assert (out / "report.md").is_file()

    # DAgger: the policy drives, the expert labels; the labels differ from what was driven
    dagger = tmp_path / "dagger.h5"
    assert main(["collect", "--scene", scene, "--episodes", "2", "--seed", "1", "--out",
                 str(dagger), "--checkpoint", str(run / "best.pt"), "--route-length", "30",
                 "--width", "96", "--height", "32", "--no-progress"]) == 0
    with open_dataset(dagger) as ds:
        label = ds.field("steer_label_wheel_deg")
        driven = ds.field("applied_steer_wheel_deg")
        assert ds.num_episodes == 2
        assert abs(label - driven).max() > 1.0  # an expert-driven file has them equal
        assert ds.metadata["learner"]["checkpoint"] == str(run / "best.pt")


def test_dagger_needs_matching_camera(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      tiny_run: Path) -> None:
    code = main(["collect", "--scene", "narrow_track", "--episodes", "1", "--seed", "0",
                 "--out", str(tmp_path / "x.h5"), "--checkpoint", str(tiny_run / "best.pt"),
                 "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--height 32 --width 96" in err and err.count("\n") == 1
    assert not (tmp_path / "x.h5").exists()


def test_evaluate_decode_override(tmp_path: Path, tiny_run: Path) -> None:
    from cildrive.sim.scene_io import dump_scene
    from cildrive.sim.testing import junction

    scene = str(dump_scene(junction(), tmp_path / "junction.yaml"))
    out = tmp_path / "eval"
    assert main(["evaluate", "--checkpoint", str(tiny_run / "best.pt"), "--scene", scene,
                 "--runs", "1", "--seed", "0", "--route-length", "20", "--decode", "argmax",
                 "--out", str(out), "--no-progress"]) == 0
    assert json.loads((out / "report.json").read_text())["checkpoint"]["decode"] == "argmax"
    assert main(["evaluate", "--driver", "expert", "--scene", scene, "--decode", "argmax",
                 "--out", str(tmp_path / "x")]) == 2
