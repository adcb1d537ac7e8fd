"""Ensembles: ``cildrive ensemble`` composes checkpoints of one network config into one
file whose predictor averages the members' probabilities; members that differ, and uses
that need one network, are refused by name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from cildrive.cli.main import main
from cildrive.core.errors import CheckpointError
from cildrive.core.io import file_sha256
from cildrive.pipelines.ensemble import build_ensemble, compose
from cildrive.policy.bins import SteeringBins
from cildrive.policy.checkpoint import (
    branch_index,
    load_checkpoint,
    model_from_checkpoint,
    save_checkpoint,
)
from cildrive.policy.network import BranchedPolicy
from cildrive.policy.predictor import load_predictor
from cildrive.policy.preprocess import resize_images
from cildrive.training.config import load_config
from support import TINY_SET

SETTINGS = [*TINY_SET, "model.backbone=cil_cnn_s", "train.precision=fp32"]


def member(path: Path, seed: int, *extra: str, provenance: str | None = None) -> Path:
    """A checkpoint of an untrained network of the tiny config, weights drawn from ``seed``."""
    cfg = load_config("cpu", [*SETTINGS, *extra])
    torch.manual_seed(seed)
    model = BranchedPolicy(cfg.model).eval()
    state = {"config": cfg.to_dict(), "epoch": 1, "model": model.state_dict(),
             "steering_bins": SteeringBins().to_dict(), "camera_hw": [120, 360]}
    if provenance is not None:
        state["data_provenance"] = {"schema": "cildrive.data-provenance/1", "unknown": [],
                                    "datasets": [{"path": provenance,
                                                  "episodes_sha256": provenance * 8,
                                                  "num_episodes": 1, "unidentified": 0,
                                                  "episodes": []}]}
    return save_checkpoint(path, state)


def images(n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(5)
    return (rng.integers(0, 256, (n, 120, 360, 3), dtype=np.uint8),
            np.arange(n, dtype=np.int64) % 4)


def plain_probs(path: Path, imgs: np.ndarray, purposes: np.ndarray) -> torch.Tensor:
    """Softmax of one member's own network, unfolded, in PyTorch's default memory order."""
    ck = load_checkpoint(path)
    model, cfg, _ = model_from_checkpoint(ck)
    x = resize_images(imgs, cfg.input_height, cfg.input_width, cfg.resize)
    with torch.inference_mode():
        return model(x, branch_index(ck)[torch.as_tensor(purposes)])["logits"].softmax(-1)


def test_the_ensemble_averages_its_members_probabilities(tmp_path: Path) -> None:
    a, b, c = (member(tmp_path / f"{n}.pt", s) for n, s in (("a", 1), ("b", 2), ("c", 3)))
    assert main(["ensemble", str(a), str(b), str(c), "-o", str(tmp_path / "e.pt")]) == 0
    ens = load_predictor(tmp_path / "e.pt")
    imgs, purposes = images()
    mean = sum(plain_probs(p, imgs, purposes) for p in (a, b, c)) / 3
    got = ens.logits(imgs, purposes).softmax(-1)
    torch.testing.assert_close(got, mean, rtol=1e-4, atol=1e-5)
    angles = ens.predict(imgs, purposes)
    assert ens.info["ensemble_members"] == 3
    # argmax decoding of the mean: each angle is the centre of the most probable mean class
    expected = ens.bins.decode(mean.log(), ens.decode).numpy()
    np.testing.assert_allclose(angles, expected)


def test_an_ensemble_of_one_network_twice_drives_as_that_network(tmp_path: Path) -> None:
    a = member(tmp_path / "a.pt", 1)
    build_ensemble([str(a), str(a)], tmp_path / "e.pt")
    imgs, purposes = images()
    np.testing.assert_array_equal(load_predictor(tmp_path / "e.pt").predict(imgs, purposes),
                                  load_predictor(a).predict(imgs, purposes))


def test_the_file_records_its_members_and_merges_their_provenance(tmp_path: Path) -> None:
    a = member(tmp_path / "a.pt", 1, provenance="1")
    b = member(tmp_path / "b.pt", 2, provenance="2")
    build_ensemble([str(a), str(b)], tmp_path / "e.pt")
    ck = load_checkpoint(tmp_path / "e.pt")
    assert [m["source"] for m in ck["ensemble"]["members"]] == [str(a), str(b)]
    assert [m["sha256"] for m in ck["ensemble"]["members"]] == [file_sha256(a), file_sha256(b)]
    assert ck["ensemble"]["combine"] == "mean_probability"
    assert [d["path"] for d in ck["data_provenance"]["datasets"]] == ["1", "2"]
    assert torch.load(tmp_path / "e.pt", weights_only=True)["format"] == "cildrive-checkpoint"


def test_the_same_members_give_the_same_bytes(tmp_path: Path) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2)
    build_ensemble([str(a), str(b)], tmp_path / "e1.pt")
    build_ensemble([str(a), str(b)], tmp_path / "other_name.pt")
    assert file_sha256(tmp_path / "e1.pt") == file_sha256(tmp_path / "other_name.pt")


@pytest.mark.parametrize(("extra", "key"), [
    (("model.input_width=96",), "config.model.input_width"),
    (("model.num_classes=20",), "config.model.num_classes"),
])
def test_members_of_other_network_configs_are_refused_by_key(
        tmp_path: Path, extra: tuple[str, ...], key: str) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2, *extra)
    with pytest.raises(CheckpointError) as err:
        compose([str(a), str(b)])
    assert str(err.value).startswith(f"{b}: {key}: ")


def test_a_member_of_another_camera_is_refused(tmp_path: Path) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2)
    ck = torch.load(b, weights_only=True)
    ck["camera_hw"] = [240, 720]
    torch.save(ck, b)
    with pytest.raises(CheckpointError, match=r"b\.pt: camera_hw: differs"):
        compose([str(a), str(b)])


def test_dropout_may_differ_between_members(tmp_path: Path) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2, "model.dropout=0.1")
    assert compose([str(a), str(b)])["ensemble"]["combine"] == "mean_probability"


def test_bad_requests_exit_with_one_line_and_keep_the_existing_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2)
    out = tmp_path / "e.pt"
    out.write_bytes(b"keep me")
    assert main(["ensemble", str(a), str(b), "-o", str(out)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert out.read_bytes() == b"keep me"
    assert main(["ensemble", str(a), "-o", str(tmp_path / "one.pt")]) == 2
    assert "needs at least two checkpoints" in capsys.readouterr().err
    assert main(["ensemble", str(a), str(tmp_path / "nope.pt"), "-o",
                 str(tmp_path / "n.pt")]) == 2
    assert "nope.pt: no such file" in capsys.readouterr().err
    assert not (tmp_path / "one.pt").exists() and not (tmp_path / "n.pt").exists()
    assert main(["ensemble", str(a), str(b), "-o", str(out), "--force"]) == 0
    assert load_checkpoint(out)["ensemble"]["members"][1]["source"] == str(b)


def test_an_ensemble_is_not_a_member_nor_a_start_for_training_nor_exported(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2)
    e = tmp_path / "e.pt"
    build_ensemble([str(a), str(b)], e)
    with pytest.raises(CheckpointError, match=r"e\.pt: ensemble: an ensemble of 2 networks"):
        compose([str(e), str(a)])
    from cildrive.training.train import _init_weights
    with pytest.raises(CheckpointError, match=r"train\.init_from takes one network"):
        _init_weights(BranchedPolicy(load_config("cpu", SETTINGS).model), str(e))
    assert main(["export", "--checkpoint", str(e), "--onnx", str(tmp_path / "e.onnx")]) == 2
    assert "the ONNX export takes one network" in capsys.readouterr().err
    assert not (tmp_path / "e.onnx").exists()


@pytest.mark.parametrize(("edit", "key"), [
    (lambda ens: ens.update(combine="median"), "ensemble.combine"),
    (lambda ens: ens.update(models=[]), "ensemble.models"),
    (lambda ens: ens["models"][0].update(bad=3), "ensemble.models[0]"),
    (lambda ens: ens.update(members="a,b"), "ensemble.members"),
])
def test_a_damaged_ensemble_key_is_refused_on_load(tmp_path: Path, edit, key: str) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2)
    e = tmp_path / "e.pt"
    build_ensemble([str(a), str(b)], e)
    ck = torch.load(e, weights_only=True)
    edit(ck["ensemble"])
    torch.save(ck, e)
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(e)
    assert str(err.value).startswith(f"{e}: {key}: ")


def test_weights_of_another_shape_in_a_member_are_refused(tmp_path: Path) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2)
    e = tmp_path / "e.pt"
    build_ensemble([str(a), str(b)], e)
    ck = torch.load(e, weights_only=True)
    name = next(iter(ck["ensemble"]["models"][0]))
    ck["ensemble"]["models"][0][name] = torch.zeros(1)
    torch.save(ck, e)
    with pytest.raises(CheckpointError, match=r"ensemble\.models\[0\]: member 2's weights"):
        load_predictor(e)


def _report(path: Path, checkpoint: Path) -> Path:
    rows = [{"split": "trained", "driver": "policy", "runs": 4, "success_pct": 75.0,
             "crashes_per_100": 25.0, "route_deviations_per_100": 0.0,
             "timeouts_per_100": 0.0, "driving_score": 80.0, "command_accuracy": 1.0,
             "route_completion": 0.9, "per_scene": []},
            {"split": "trained", "driver": "expert", "runs": 4, "success_pct": 100.0}]
    path.write_text(json.dumps({"schema": "cildrive.benchmark/1", "rows": rows,
                                "checkpoint": {"path": str(checkpoint),
                                               "sha256": file_sha256(checkpoint)}}))
    return path


def test_benchmark_rows_are_stored_only_for_the_ensemble_they_measured(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A made-up report here: what is tested is the check that binds rows to weights."""
    a, b, c = (member(tmp_path / f"{n}.pt", s) for n, s in (("a", 1), ("b", 2), ("c", 3)))
    e = tmp_path / "e.pt"
    build_ensemble([str(a), str(b)], e)
    report = _report(tmp_path / "report.json", e)
    out = tmp_path / "e_rows.pt"
    assert main(["ensemble", str(a), str(c), "-o", str(out), "--benchmark", str(report)]) == 2
    assert "does not hold these members' networks" in capsys.readouterr().err
    assert not out.exists()
    assert main(["ensemble", str(a), str(b), "-o", str(out), "--benchmark", str(report)]) == 0
    ck = load_checkpoint(out)
    assert ck.get("recipe") is None  # these members carry no recipe to store rows in
    e.write_bytes(e.read_bytes() + b"x")  # the measured file changed after its benchmark
    assert main(["ensemble", str(a), str(b), "-o", str(out), "--force",
                 "--benchmark", str(report)]) == 2
    assert "checkpoint.sha256" in capsys.readouterr().err


def test_rows_go_into_the_first_members_recipe(tmp_path: Path) -> None:
    a, b = member(tmp_path / "a.pt", 1), member(tmp_path / "b.pt", 2)
    ck = torch.load(a, weights_only=True)
    ck["recipe"] = {"name": "generalist", "plan": {"scenes": 3}, "benchmark": [{"old": 1}]}
    torch.save(ck, a)
    e = tmp_path / "e.pt"
    build_ensemble([str(a), str(b)], e)
    assert load_checkpoint(e)["recipe"]["benchmark"] is None  # the member's rows are not its
    report = _report(tmp_path / "report.json", e)
    out = tmp_path / "e_rows.pt"
    assert main(["ensemble", str(a), str(b), "-o", str(out), "--benchmark", str(report)]) == 0
    recipe = load_checkpoint(out)["recipe"]
    assert [r["driver"] for r in recipe["benchmark"]] == ["policy"]
    assert recipe["benchmark"][0]["success_pct"] == 75.0
    assert recipe["ensemble_of"] == [str(a), str(b)] and recipe["plan"] == {"scenes": 3}
