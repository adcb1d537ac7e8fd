"""No leakage by construction: episodes know their identity (scene content, seed, run),
checkpoints know the episodes they were trained on, and ``evaluate`` says (or, with
``--strict``, refuses) when a run would drive one of them again.

Uses the session's tiny dataset (3 expert episodes of the junction scene at seed 0) and
the one-epoch run trained on it (``tests/conftest.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from cildrive.cli.main import main
from cildrive.data.provenance import (
    PROVENANCE_SCHEMA,
    check_provenance,
    compact_ranges,
    format_ranges,
    merge_provenance,
)
from cildrive.data.reader import open_dataset
from cildrive.policy.checkpoint import load_checkpoint, read_provenance, save_checkpoint
from cildrive.rollout.collect import CollectRequest, collect
from cildrive.rollout.leakage import LeakageError, assess, check_runs
from cildrive.rollout.settings import (
    COLLECTION_SEEDS,
    DEFAULT_EVALUATION_SEED,
    EVALUATION_SEEDS,
    EvaluationConfig,
)
from cildrive.sim.scene_io import dump_scene, load_scene, scene_digest
from cildrive.sim.testing import junction
from cildrive.training.config import load_config
from cildrive.training.train import train
from support import TINY_SET

FAST = ["--route-length", "10", "--batch-size", "4", "--no-progress"]  # a few steps a run


def _scene_file(dataset: Path) -> Path:
    return dataset.parent / "junction.yaml"  # where conftest's tiny_dataset dumped it


def _evaluate(tmp: Path, checkpoint: Path, scene: Path, *extra: str, runs: int = 1) -> int:
    return main(["evaluate", "--checkpoint", str(checkpoint), "--scene", str(scene),
                 "--out", str(tmp), "--runs", str(runs), *FAST, *extra])


# ------------------------------------------------------------------------------ pieces
def test_ranges_are_compact_and_exact() -> None:
    assert compact_ranges([5, 0, 1, 2, 2, 9, 10]) == [[0, 2], [5, 5], [9, 10]]
    assert compact_ranges([]) == []
    assert format_ranges([11, 0, 1, 2, 15]) == "0-2, 11, 15"


def test_default_seed_ranges_are_disjoint() -> None:
    assert COLLECTION_SEEDS.stop <= EVALUATION_SEEDS.start
    assert EvaluationConfig().seed == DEFAULT_EVALUATION_SEED in EVALUATION_SEEDS
    from cildrive.pipelines.demo import FULL, QUICK

    for plan in (FULL, QUICK):  # the demo records at 0 and 0 + k, evaluates elsewhere
        collected = range(plan.collect_seed, plan.collect_seed + plan.dagger_rounds + 1)
        assert all(s in COLLECTION_SEEDS for s in collected)
        assert plan.eval_seed in EVALUATION_SEEDS


def test_the_stored_scene_hash_is_the_scenes_digest(tiny_dataset: Path,
                                                    tmp_path: Path) -> None:
    scene = load_scene(_scene_file(tiny_dataset))
    with open_dataset(tiny_dataset) as ds:
        assert ds.scene_sha256(0) == scene_digest(scene) == scene_digest(ds.scene(0))
        assert {ds.episode(e)["seed_entropy"] for e in range(3)} == {0}
        assert [ds.episode(e)["spawn_key"] for e in range(3)] == [(0,), (1,), (2,)]
    # a built-in scene hashes alike by name and as a dumped file
    dumped = dump_scene(load_scene("narrow_track"), tmp_path / "track.yaml")
    assert scene_digest(load_scene(dumped)) == scene_digest(load_scene("narrow_track"))


def test_a_checkpoint_carries_its_datas_provenance(tiny_dataset: Path, tiny_run: Path) -> None:
    prov = read_provenance(tiny_run / "best.pt")
    assert prov is not None and check_provenance(prov) is prov
    assert prov["schema"] == PROVENANCE_SCHEMA and prov["unknown"] == []
    [source] = prov["datasets"]
    assert source["path"] == str(tiny_dataset) and source["num_episodes"] == 3
    assert source["episodes"] == [{
        "scene": "junction", "scene_sha256": scene_digest(load_scene(_scene_file(tiny_dataset))),
        "seed_entropy": 0, "runs": [[0, 2]]}]
    report = json.loads((tiny_run / "data_report.json").read_text())
    assert report["data_provenance"] == prov
    assert source["episodes_sha256"] == report["sources"][0]["episodes_sha256"]
    # it loads as the house promises: plain values only
    torch.load(tiny_run / "last.pt", weights_only=True)


def test_check_runs_matches_scene_content_seed_and_run(tiny_dataset: Path,
                                                       tiny_run: Path) -> None:
    prov = read_provenance(tiny_run / "best.pt")
    scene = load_scene(_scene_file(tiny_dataset))
    assert check_runs(prov, scene, 0, range(100)) == [0, 1, 2]
    assert check_runs(prov, scene, 0, [2, 3, 7]) == [2]
    assert check_runs(prov, scene, 1, range(100)) == []
    assert check_runs(prov, scene, DEFAULT_EVALUATION_SEED, range(100)) == []
    # the same name, other content: not the same episodes
    moved = junction(width_m=6.5)
    assert moved.name == scene.name and scene_digest(moved) != scene_digest(scene)
    assert check_runs(prov, moved, 0, range(100)) == []
    assert check_runs(None, scene, 0, range(100)) == []
    unknown = assess(None, scene, 0, range(3), source="old.pt")
    assert not unknown.checked and unknown.to_json()["repeated_runs"] == []
    with pytest.raises(LeakageError, match=r"old\.pt records no training-data provenance"):
        unknown.enforce(strict=True)
    unknown.enforce(strict=False)


# ------------------------------------------------------------------------------ evaluate
@pytest.mark.slow
def test_evaluate_at_the_collection_seed_warns_and_strict_refuses(
        tiny_dataset: Path, tiny_run: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    ck, scene = tiny_run / "best.pt", _scene_file(tiny_dataset)
    assert _evaluate(tmp_path / "leaky", ck, scene, "--seed", "0", runs=4) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    sha = scene_digest(load_scene(scene))[:8]
    assert err == [f"warning: 3 of 4 runs repeat training episodes of {ck} (scene junction "
                   f"sha256 {sha}.., seed 0, runs 0-2); pick another --seed"]
    report = json.loads((tmp_path / "leaky" / "report.json").read_text())
    assert report["leakage"]["checked"] is True
    assert report["leakage"]["repeated_runs"] == [0, 1, 2]
    assert "runs 0-2" in report["leakage"]["note"]

    assert _evaluate(tmp_path / "strict", ck, scene, "--seed", "0", "--strict", runs=4) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cildrive: error: evaluate --strict: 3 of 4 runs repeat ")
    assert "\n" not in err and not (tmp_path / "strict").exists()


@pytest.mark.slow  # one more policy evaluation; check_runs covers the rule unmarked
def test_evaluate_at_the_default_seed_is_clean_and_strict_lets_it_run(
        tiny_dataset: Path, tiny_run: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    ck, scene = tiny_run / "best.pt", _scene_file(tiny_dataset)
    assert _evaluate(tmp_path / "clean", ck, scene, "--strict") == 0
    assert "warning" not in capsys.readouterr().err
    report = json.loads((tmp_path / "clean" / "report.json").read_text())
    assert report["seed"] == DEFAULT_EVALUATION_SEED
    assert report["leakage"]["checked"] is True and report["leakage"]["repeated_runs"] == []


@pytest.mark.slow
def test_an_old_checkpoint_without_provenance_loads_and_says_unknown(
        tiny_dataset: Path, tiny_run: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    ck = load_checkpoint(tiny_run / "best.pt")
    del ck["data_provenance"]
    old = save_checkpoint(tmp_path / "old.pt", ck)
    assert read_provenance(old) is None
    scene = _scene_file(tiny_dataset)
    assert _evaluate(tmp_path / "ev", old, scene, "--seed", "0") == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith(f"note: {old} records no training-data "
                                               f"provenance") and "unknown" in err[0]
    leakage = json.loads((tmp_path / "ev" / "report.json").read_text())["leakage"]
    assert leakage["checked"] is False and leakage["repeated_runs"] == []
    assert _evaluate(tmp_path / "strict", old, scene, "--strict") == 2
    assert "no training-data provenance" in capsys.readouterr().err
    assert not (tmp_path / "strict").exists()


def test_the_expert_is_not_checked_and_never_refused(tmp_path: Path) -> None:
    assert main(["evaluate", "--scene", "narrow_track", "--out", str(tmp_path / "e"),
                 "--seed", "0", "--strict", "--runs", "2", *FAST]) == 0
    leakage = json.loads((tmp_path / "e" / "report.json").read_text())["leakage"]
    assert leakage == {"checked": False, "repeated_runs": [],
                       "note": "the expert is not trained on recorded data"}


# ------------------------------------------------------------------------------ DAgger
@pytest.mark.slow  # a policy-driven collection and a training run: ~40 s on two cores
def test_a_dagger_round_records_identity_and_inherits_provenance(
        tiny_dataset: Path, tiny_run: Path, tmp_path: Path) -> None:
    scene = _scene_file(tiny_dataset)
    dagger = tmp_path / "dagger1.h5"
    collect(CollectRequest(scenes=(str(scene),), episodes=2, seed=5, out=str(dagger),
                           route_length_m=10.0, width=96, height=32, progress=False,
                           checkpoint=str(tiny_run / "best.pt")))
    with open_dataset(dagger) as ds:  # the learner drove: the same identity is recorded
        assert ds.scene_sha256(0) == scene_digest(load_scene(scene))
        assert [(ds.episode(e)["seed_entropy"], ds.episode(e)["spawn_key"])
                for e in range(2)] == [(5, (0,)), (5, (1,))]
    cfg = load_config("cpu", [*TINY_SET, f"train.init_from={tiny_run / 'best.pt'}"])
    result = train([dagger, tiny_dataset], cfg, tmp_path / "round1", progress=False,
                   say=lambda _line: None)
    prov = read_provenance(result.best_checkpoint)
    assert prov is not None and prov["unknown"] == []
    assert [d["path"] for d in prov["datasets"]] == [str(tiny_dataset), str(dagger)]
    sc = load_scene(scene)
    assert check_runs(prov, sc, 0, range(10)) == [0, 1, 2]  # round 0's data
    assert check_runs(prov, sc, 5, range(10)) == [0, 1]  # this round's


def test_merging_keeps_earlier_rounds_and_notes_unknown_data() -> None:
    own = {"path": "b.h5", "episodes_sha256": "b" * 64, "num_episodes": 1, "unidentified": 0,
           "episodes": [{"scene": "s", "scene_sha256": "c" * 64, "seed_entropy": 3,
                         "runs": [[0, 0]]}]}
    round1 = merge_provenance([dict(own, path="a.h5", episodes_sha256="a" * 64)])
    round2 = merge_provenance([own], [round1], ["r1.pt"])  # trained on b.h5 only
    assert [d["path"] for d in round2["datasets"]] == ["a.h5", "b.h5"]
    merged = merge_provenance([own], [None], ["old.pt"])
    assert merged["unknown"] == ["old.pt"] and merged["datasets"] == [own]
    assert merge_provenance([own], [merged])["unknown"] == ["old.pt"]  # carried on
    assert len(merge_provenance([own], [merged])["datasets"]) == 1  # listed once
