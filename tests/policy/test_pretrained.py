"""The shipped checkpoint ``pretrained:generalist``: found offline, loadable by every
command that takes ``--checkpoint``, small, and carrying its recipe and benchmark rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cildrive.core.errors import CheckpointError
from cildrive.policy.checkpoint import (
    PRETRAINED_DIR,
    load_checkpoint,
    resolve_checkpoint,
    shipped_checkpoints,
)
from cildrive.rollout.drivers import load_policy
from cildrive.sim.camera import CameraConfig, Renderer
from cildrive.sim.scene_io import load_scene


def test_the_generalist_is_shipped_small_and_documented_inside() -> None:
    assert "generalist" in shipped_checkpoints()
    path = resolve_checkpoint("pretrained:generalist")
    assert path == PRETRAINED_DIR / "generalist.pt"
    assert path.stat().st_size < 8 * 2**20  # a few MB
    ck = load_checkpoint("pretrained:generalist")
    assert "optimizer" not in ck
    recipe = ck["recipe"]
    assert recipe["name"] == "generalist" and recipe["plan"]["scenes"] >= 1
    assert recipe["stages"]["collect_expert"]["generator_seeds"]["parking_lot"][0] == 0
    assert ck["data_provenance"] is not None
    # an ensemble: each member's own recipe and data seeds ride along
    members = ck["ensemble"]["members"] if "ensemble" in ck else []
    for m in members:
        assert m["recipe"]["name"] == "generalist"
        assert m["recipe"]["stages"]["collect_expert"]["generator_seeds"]["parking_lot"][0] == 0
    seeds = [m["recipe"]["plan"]["collect_seed"] for m in members]
    assert len(set(seeds)) == len(seeds)  # members differ in their data, not only in weights
    assert len(ck["data_provenance"]["datasets"]) >= 2 * len(members)


def test_the_generalist_steers_back_towards_the_road() -> None:
    """From a start of the narrow track turned 0.25 rad off the road's heading to the
    left, it steers right; turned as much to the right, it steers left."""
    predictor = load_policy("pretrained:generalist")
    h, w = (int(v) for v in predictor.camera_hw)
    scene = load_scene("narrow_track", need_starts=True)
    pose = scene.starts[0].pose.as_array()
    turn = np.array([0.0, 0.0, 0.25])
    poses = np.stack([pose + turn, pose - turn])
    with Renderer(scene, CameraConfig(width=w, height=h), max_batch=2) as renderer:
        images = renderer.render(poses)
    follow = np.zeros(2, np.int64)  # DrivingPurpose.FOLLOW
    left_turned, right_turned = predictor.predict(images, follow)
    assert left_turned < -36.0 and right_turned > 36.0, (left_turned, right_turned)


def test_an_unknown_shipped_name_lists_the_shipped_ones() -> None:
    with pytest.raises(CheckpointError) as err:
        load_checkpoint("pretrained:nope")
    assert str(err.value).startswith("pretrained:nope: no shipped checkpoint of that name; "
                                     "shipped: pretrained:generalist")


def _doc_rows(text: str, heading: str) -> dict[str, list[str]]:
    """The first Markdown table after ``heading``: its first cell -> its cells."""
    rest = text.split(heading, 1)[1]
    rows: dict[str, list[str]] = {}
    for line in rest.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if not set(cells[0]) <= {"-"}:
                rows[cells[0]] = cells
        elif rows:
            break
    return rows


def test_the_docs_quote_the_benchmark_rows_the_checkpoint_carries() -> None:
    """docs/generalization.md's and the README's tables of the shipped checkpoint are the
    rows its recipe recorded: re-shipping without updating them fails here."""
    rows = {r["split"]: r for r in load_checkpoint("pretrained:generalist")["recipe"]["benchmark"]}
    root = Path(__file__).resolve().parents[2]
    doc = _doc_rows((root / "docs" / "generalization.md").read_text(),
                    "### The benchmark row of `pretrained:generalist`")
    assert set(rows) <= set(doc)
    for split, r in rows.items():
        cells = doc[split]
        assert int(cells[1]) == r["runs"], split
        assert cells[2] == f"{r['success_pct']:.1f}", split
        assert cells[3] == f"{r['crashes_per_100']:.1f}", split
        assert cells[4] == f"{r['route_deviations_per_100']:.1f}", split
        assert cells[5] == f"{100 * r['command_accuracy']:.1f} %", split
        assert cells[6] == f"{r['driving_score']:.1f}", split
    readme = _doc_rows((root / "README.md").read_text(), "## Driving where it never trained")
    assert readme["unseen generated layouts"][1] == f"{rows['unseen-layout']['success_pct']:.1f} %"
    assert readme["built-in layouts in unseen dressings"][1] == \
        f"{rows['unseen-appearance']['success_pct']:.1f} %"
