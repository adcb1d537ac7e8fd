"""The expert's record on generated scenes: the labels every policy learns from are only as
good as the expert, and generated scenes are where policies are meant to generalise."""

from __future__ import annotations

from pathlib import Path

import pytest

from cildrive.rollout.evaluate import run_evaluation
from cildrive.sim.generator import generate_scene
from cildrive.sim.scene_io import dump_scene


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["parking_lot", "narrow_track"])
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_the_expert_finishes_every_route_on_generated_scenes(tmp_path: Path, kind: str,
                                                             seed: int) -> None:
    path = dump_scene(generate_scene(kind, seed), tmp_path / f"{kind}_{seed}.yaml")
    report = run_evaluation(str(path), runs=8, seed=500, batch_size=8, progress=False).report
    failed = [(r["run_id"], r["outcome"], r["crash"]) for r in report["per_run"]
              if r["outcome"] != "success"]
    assert not failed, f"{kind} seed {seed}: {failed}"
    assert report["route_completion"] == 1.0
