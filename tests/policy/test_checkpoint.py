"""Checkpoints: save then load gives the same network, plain ``weights_only`` loading, and
clear errors for files of another format version or no checkpoint at all."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cildrive.cli.main import main
from cildrive.core.errors import CheckpointError
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.data.reader import Dataset
from cildrive.policy.bins import SteeringBins
from cildrive.policy.checkpoint import (
    FORMAT_VERSION,
    load_checkpoint,
    model_from_checkpoint,
    save_checkpoint,
)
from cildrive.policy.config import Resize
from cildrive.policy.network import BranchedPolicy
from cildrive.policy.predictor import load_predictor
from cildrive.policy.preprocess import resize_images
from cildrive.training.config import load_config
from support import TINY_SET


def frames(path: Path, n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    with Dataset(path) as ds:
        f = ds.frames(0)
    return f["image"][:n], f["purpose"][:n].astype(np.int64)


TOLERANCE = {"fp32": {}, "bf16": {"rtol": 1.6e-2, "atol": 1e-2}}
"""How close the predictor and the plain network agree in each precision: in bf16 the
folded batch norms round differently from the unfolded ones (about 3e-3 in a logit)."""


def in_precision(run: Path, dst: Path, precision: str, *, drop_resize: bool = False) -> Path:
    """A copy of a run's checkpoint that runs in ``precision`` (optionally saved as before
    ``model.resize`` existed), so that a check does not depend on this CPU's bf16 support."""
    ck = torch.load(run / "best.pt", weights_only=True)
    ck["config"]["train"]["precision"] = precision
    if drop_resize:
        del ck["config"]["model"]["resize"]  # as every checkpoint before the key was
    torch.save(ck, dst)
    return dst


def test_save_then_load_gives_identical_outputs(tmp_path: Path) -> None:
    cfg = load_config("cpu", [*TINY_SET, "model.branching=networks"])
    torch.manual_seed(3)
    model = BranchedPolicy(cfg.model).eval()
    bins = SteeringBins()
    path = save_checkpoint(tmp_path / "c.pt", {"config": cfg.to_dict(), "epoch": 1,
                                               "model": model.state_dict(),
                                               "steering_bins": bins.to_dict()})
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]  # no temporary file left
    loaded, cfg2, bins2 = model_from_checkpoint(load_checkpoint(path))
    assert cfg2 == cfg.model and bins2 == bins and not loaded.training
    x = torch.randint(0, 256, (4, 3, 16, 48), dtype=torch.uint8)
    branch = torch.tensor([0, 1, 2, 3])
    with torch.no_grad():
        assert torch.equal(model(x, branch)["logits"], loaded(x, branch)["logits"])
    for key, value in model.state_dict().items():
        assert torch.equal(value, loaded.state_dict()[key]), key


def test_a_trained_checkpoint_loads_with_weights_only_and_describes_itself(
        tiny_run: Path) -> None:
    ck = torch.load(tiny_run / "last.pt", map_location="cpu", weights_only=True)
    assert ck["format"] == "cildrive-checkpoint" and ck["format_version"] == FORMAT_VERSION
    assert ck["purpose_order"] == list(PURPOSE_ORDER)
    assert ck["branch_of_purpose"] == {name: i for i, name in enumerate(PURPOSE_ORDER)}
    assert ck["steering_bins"] == {"num_classes": 30, "max_steer_wheel_deg": 540.0,
                                   "width_deg": 36.0}
    assert ck["config"] == load_config("cpu", TINY_SET).to_dict()
    assert ck["epoch"] == 1 and ck["camera_hw"] == [32, 96]
    assert set(ck["code_version"]) == {"version", "git_commit", "git_dirty"}
    for key in ("model", "optimizer", "scheduler", "metrics", "history", "best_metric"):
        assert key in ck, key
    assert "val_top1" in ck["metrics"] and len(ck["history"]) == 1
    weights = torch.load(tiny_run / "epoch_001.pt", weights_only=True)
    assert "optimizer" not in weights
    assert all(torch.equal(weights["model"][k], v) for k, v in ck["model"].items())


@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_the_predictor_is_the_network_on_resized_frames(
        tiny_run: Path, tiny_dataset: Path, tmp_path: Path, precision: str) -> None:
    path = in_precision(tiny_run, tmp_path / "ck.pt", precision)
    pred = load_predictor(path)
    assert pred.camera_hw == (32, 96) and pred.input_hw == (16, 48)
    images, purposes = frames(tiny_dataset)
    model, cfg, bins = model_from_checkpoint(load_checkpoint(path))
    # the predictor runs in the checkpoint's precision, so the reference does too
    assert (pred.dtype == torch.bfloat16) == (precision == "bf16")
    with torch.no_grad(), torch.autocast("cpu", dtype=pred.dtype or torch.float32,
                                         enabled=pred.dtype is not None):
        logits = model(resize_images(images, 16, 48, cfg.resize),
                       torch.as_tensor(purposes))["logits"]
    assert cfg.resize == Resize.UINT8  # a new checkpoint records the config's default
    # the predictor runs the network with its batch norms folded into the convolutions
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in pred.model.modules())
    own = pred.logits(images, purposes)
    torch.testing.assert_close(own, logits.float(), **TOLERANCE[precision])
    angles = pred.predict(images, purposes)
    np.testing.assert_allclose(angles, bins.decode(own, cfg.decode).numpy(), atol=1e-4)


def test_a_checkpoint_saved_before_model_resize_keeps_the_float_resize(
        tiny_run: Path, tiny_dataset: Path, tmp_path: Path) -> None:
    old = load_predictor(in_precision(tiny_run, tmp_path / "old.pt", "fp32", drop_resize=True))
    new = load_predictor(in_precision(tiny_run, tmp_path / "new.pt", "fp32"))
    assert old.model_config.resize == Resize.FLOAT and new.model_config.resize == Resize.UINT8
    images, purposes = frames(tiny_dataset)
    model, cfg, _ = model_from_checkpoint(load_checkpoint(tmp_path / "old.pt"))
    assert cfg.resize == Resize.FLOAT
    with torch.no_grad():
        on_float = model(resize_images(images, 16, 48, "float"),
                         torch.as_tensor(purposes))["logits"]
    torch.testing.assert_close(old.logits(images, purposes), on_float)
    # the two resizes give other logits, so the check above could fail
    with pytest.raises(AssertionError):
        torch.testing.assert_close(new.logits(images, purposes), on_float)


def rewrite(src: Path, dst: Path, **changes: object) -> Path:
    ck = torch.load(src, weights_only=True)
    ck.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del ck[key]
    torch.save(ck, dst)
    return dst


def test_another_format_version_is_refused_clearly(tiny_run: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    old = rewrite(tiny_run / "best.pt", tmp_path / "old.pt", format_version=FORMAT_VERSION + 1)
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(old)
    assert err.value.file == str(old) and err.value.key == "format_version"
    assert f"format version {FORMAT_VERSION + 1}" in str(err.value)
    assert f"reads version {FORMAT_VERSION}" in str(err.value)
    onnx = tmp_path / "m.onnx"
    assert main(["export", "--checkpoint", str(old), "--onnx", str(onnx)]) == 2
    line = capsys.readouterr().err
    assert line.count("\n") == 1 and "old.pt: format_version: checkpoint format version" in line
    assert not onnx.exists()


@pytest.mark.parametrize(("changes", "key", "reason"), [
    ({"format": "something-else"}, "format", "not a cildrive checkpoint"),
    ({"model": None}, "model", "missing"),
    ({"purpose_order": ["follow", "left", "right", "reverse"]}, "purpose_order",
     "do not match"),
    ({"config": {"model": {"dropout": 7}}}, "config", "its config is not valid here"),
    ({"config": [1]}, "config", "must be a mapping, got list"),
    ({"model": [1, 2]}, "model", "must be a mapping, got list"),
    ({"model": "weights"}, "model", "must be a mapping, got str"),
    ({"model": {"backbone.w": "x"}}, "model", "not a state dict (entry 'backbone.w' is str"),
    ({"branch_of_purpose": [0, 1, 2, 3]}, "branch_of_purpose", "must be a mapping"),
    ({"branch_of_purpose": {"follow": 0}}, "branch_of_purpose", "do not match"),
    ({"branch_of_purpose": {"follow": -1, "straight": 1, "left": 2, "right": 3}},
     "branch_of_purpose.follow", "branch -1 is not one of the network's branches (an integer "
     "in 0..3)"),
    ({"branch_of_purpose": {"follow": 0, "straight": 1, "left": 2, "right": 4}},
     "branch_of_purpose.right", "branch 4 is not one of the network's branches"),
    ({"branch_of_purpose": {"follow": 0, "straight": "1", "left": 2, "right": 3}},
     "branch_of_purpose.straight", "branch '1' is not one"),
    ({"branch_of_purpose": {"follow": 0, "straight": 1.0, "left": 2, "right": 3}},
     "branch_of_purpose.straight", "branch 1.0 is not one"),
    ({"format_version": str(FORMAT_VERSION)}, "format_version",
     f"format version '{FORMAT_VERSION}' (written by"),
    ({"format_version": float(FORMAT_VERSION)}, "format_version",
     f"format version {float(FORMAT_VERSION)} (written by"),
    ({"format_version": True}, "format_version", "format version True"),
    ({"purpose_order": 5}, "purpose_order", "must be a list of purpose names, got 5"),
    ({"steering_bins": "x"}, "steering_bins", "must be a mapping, got str"),
])
def test_malformed_checkpoints_name_the_file_and_key(tiny_run: Path, tmp_path: Path,
                                                     changes: dict, key: str,  # type: ignore[type-arg]
                                                     reason: str) -> None:
    bad = rewrite(tiny_run / "best.pt", tmp_path / "bad.pt", **changes)
    with pytest.raises(CheckpointError) as err:
        model_from_checkpoint(load_checkpoint(bad), str(bad))
    assert err.value.key == key and reason in str(err.value), str(err.value)
    with pytest.raises(CheckpointError) as err:  # the predictor (evaluate, collect, drive)
        load_predictor(bad)
    assert err.value.file == str(bad) and err.value.key == key
    assert "\n" not in str(err.value)


def test_files_that_are_no_checkpoint(tmp_path: Path) -> None:
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00not a zip")
    with pytest.raises(CheckpointError, match=r"junk\.pt: not a readable checkpoint"):
        load_checkpoint(junk)
    with pytest.raises(CheckpointError, match=r"nothere\.pt: no such file"):
        load_checkpoint(tmp_path / "nothere.pt")
    torch.save({"model": {}}, junk)
    with pytest.raises(CheckpointError, match=r"junk\.pt: format: not a cildrive checkpoint"):
        load_checkpoint(junk)


def test_an_empty_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    empty = tmp_path / "empty.pt"
    empty.touch()
    with pytest.raises(CheckpointError, match=r"empty\.pt: empty file \(0 bytes\)"):
        load_checkpoint(empty)
    assert main(["export", "--checkpoint", str(empty), "--onnx", str(tmp_path / "m.onnx")]) == 2
    line = capsys.readouterr().err
    assert line.count("\n") == 1 and "empty.pt: empty file" in line


def test_an_error_without_text_still_says_what_failed(tmp_path: Path) -> None:
    cut = tmp_path / "cut.pt"
    cut.write_bytes(b"\x80\x02")  # a pickle's first bytes: torch raises EOFError("")
    with pytest.raises(CheckpointError, match=r"cut\.pt: not a readable checkpoint: EOFError"):
        load_checkpoint(cut)
