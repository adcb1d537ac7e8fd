"""The README's first command, in its quick form, through the real command line."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from cildrive.cli.main import main
from cildrive.pipelines.demo import FULL, QUICK
from cildrive.policy.checkpoint import load_checkpoint

SCENES = ("narrow_track", "parking_lot", "generated_parking_lot_7")


@pytest.mark.slow
def test_cildrive_demo_quick_writes_its_report_json_and_every_evaluation(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--quick", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    record = json.loads((out / "demo.json").read_text())
    assert set(record["evaluations"]) == set(SCENES)
    for name in record["written"]:
        assert Path(name).exists(), name
        assert name in printed  # every file written is named to the user
    ck = load_checkpoint(record["checkpoint"])
    assert ck["epoch"] >= 1 and ck["config"]["name"] == QUICK.config == FULL.config
    md = (out / "report.md").read_text()
    for scene in SCENES:
        evals = record["evaluations"][scene]
        for who in ("policy", "expert"):
            rep = json.loads((out / "eval" / scene / who / "report.json").read_text())
            assert rep["runs"] == QUICK.eval_runs == evals[who]["runs"]
            assert rep["crashes"] == evals[who]["crashes"]
            assert rep["driver"] == who and rep["seed"] == QUICK.eval_seed
            assert (out / "eval" / scene / who / "trajectories.png").stat().st_size > 0
            assert f"eval/{scene}/{who}/report.md" in md
        # the expert's row: the demo's evaluation routes are driven without a crash
        assert evals["expert"]["crashes"] == 0
        row = re.search(rf"^\| {scene} \| (\d+) / (\d+) \| ([0-9.]+) \| ([0-9.]+) \|", md, re.M)
        assert row, scene
        runs_p, crashes_p = evals["policy"]["runs"], evals["policy"]["crashes"]
        assert float(row.group(3)) == pytest.approx(100.0 * crashes_p / runs_p, abs=0.05)
        assert float(row.group(4)) == 0.0
