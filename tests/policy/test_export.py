"""ONNX export: onnxruntime gives PyTorch's probabilities (within 1e-4 in fp32) for every
purpose, at any batch size, with the metadata a runtime needs; never over a file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch

import cildrive.policy.export as export_module
from cildrive.cli.main import main
from cildrive.core.errors import CheckpointError, CildriveError
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.data.reader import Dataset
from cildrive.policy.bins import SteeringBins
from cildrive.policy.checkpoint import load_checkpoint, save_checkpoint
from cildrive.policy.export import PROB_TOLERANCE, export_onnx, read_metadata
from cildrive.policy.network import BranchedPolicy
from cildrive.policy.predictor import load_predictor
from cildrive.policy.preprocess import resize_images
from cildrive.training.config import Decode, load_config
from support import TINY_SET

TOLERANCE = 1e-4  # the documented parity bound on probabilities, fp32


def camera_frames(path: Path, n: int) -> np.ndarray:
    with Dataset(path) as ds:
        return ds.frames(1)["image"][:n]


def rewrite_config(src: Path, dst: Path, *overrides: str) -> Path:
    """A copy of checkpoint ``src`` whose stored config has ``overrides``."""
    ck = torch.load(src, weights_only=True)
    ck["config"] = load_config(ck["config"], list(overrides)).to_dict()
    torch.save(ck, dst)
    return dst


def test_the_tolerance_is_the_documented_one() -> None:
    assert PROB_TOLERANCE == TOLERANCE


def test_onnxruntime_matches_the_predictor_on_camera_frames(tiny_run: Path, tiny_dataset: Path,
                                                            tmp_path: Path) -> None:
    path = tmp_path / "policy.onnx"
    info = export_onnx(tiny_run / "best.pt", path)
    assert info["path"] == str(path) and path.stat().st_size == info["bytes"]
    assert info["opset"] == 17 and info["checked"] is True
    assert info["max_abs_prob_diff"] <= TOLERANCE and info["argmax_agreement"] == 1.0
    assert info["inputs"] == {"image": ["batch", 3, 16, 48], "purpose": ["batch"]}
    assert info["outputs"] == {"probs": ["batch", 30]}

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    ins = {i.name: i for i in session.get_inputs()}
    assert list(ins) == ["image", "purpose"]
    assert ins["image"].type == "tensor(float)" and ins["image"].shape[1:] == [3, 16, 48]
    assert isinstance(ins["image"].shape[0], str)  # the batch axis is dynamic
    assert ins["purpose"].type == "tensor(int64)"
    assert [o.name for o in session.get_outputs()] == ["probs"]

    # The documented runtime recipe: resize the camera frame, cast, feed the purpose. The
    # ONNX model is the fp32 network: compare with the predictor of an fp32 config.
    fp32 = rewrite_config(tiny_run / "best.pt", tmp_path / "fp32.pt", "train.precision=fp32")
    pred = load_predictor(fp32, decode=Decode.ARGMAX)
    assert pred.dtype is None
    for n in (1, 7):  # batch sizes other than the exported example's
        images = camera_frames(tiny_dataset, n)
        purposes = np.arange(n, dtype=np.int64) % len(PURPOSE_ORDER)
        x = resize_images(images, 16, 48).numpy().astype(np.float32)
        probs = session.run(["probs"], {"image": x, "purpose": purposes})[0]
        assert probs.shape == (n, 30) and probs.dtype == np.float32
        np.testing.assert_allclose(probs.sum(-1), 1.0, atol=1e-5)
        ref = torch.softmax(pred.logits(images, purposes), -1).numpy()
        assert np.abs(probs - ref).max() <= TOLERANCE
        centers = np.asarray(read_metadata(path)["steering_centers_deg"])
        np.testing.assert_array_equal(centers[probs.argmax(-1)],
                                      pred.predict(images, purposes))


def test_the_onnx_model_is_the_network_in_fp32_whatever_the_training_precision(
        tiny_run: Path, tiny_dataset: Path, tmp_path: Path) -> None:
    bf16 = rewrite_config(tiny_run / "best.pt", tmp_path / "bf16.pt", "train.precision=bf16")
    export_onnx(bf16, tmp_path / "m.onnx")
    pred = load_predictor(bf16)
    assert pred.dtype == torch.bfloat16
    images = camera_frames(tiny_dataset, 6)
    purposes = np.arange(6, dtype=np.int64) % 4
    session = ort.InferenceSession(str(tmp_path / "m.onnx"), providers=["CPUExecutionProvider"])
    x = resize_images(images, 16, 48)
    got = session.run(["probs"], {"image": x.float().numpy(), "purpose": purposes})[0]
    model = BranchedPolicy(pred.model_config)
    model.load_state_dict(load_checkpoint(bf16)["model"])  # (the predictor's is folded)
    with torch.no_grad():
        ref = torch.softmax(model.eval()(x, torch.as_tensor(purposes))["logits"], -1)
    assert np.abs(got - ref.numpy()).max() <= TOLERANCE
    # the bf16 predictor rounds: close to the fp32 probabilities, not equal
    bf = torch.softmax(pred.logits(images, purposes), -1).numpy()
    assert 0 < np.abs(got - bf).max() < 0.05


def test_the_metadata_describes_the_model(tiny_run: Path, tmp_path: Path) -> None:
    path = tmp_path / "policy.onnx"
    export_onnx(tiny_run / "best.pt", path, check=False)
    meta = read_metadata(path)
    assert set(meta) == set(export_module.METADATA_KEYS)
    assert meta["cildrive.format"] == "cildrive-onnx-policy"
    assert meta["purpose_order"] == list(PURPOSE_ORDER)
    assert meta["branch_of_purpose"] == {p: i for i, p in enumerate(PURPOSE_ORDER)}
    assert (meta["input_height"], meta["input_width"]) == (16, 48)
    assert meta["steering_bins"] == SteeringBins().to_dict()
    assert meta["steering_centers_deg"] == SteeringBins().centers_deg.tolist()
    assert meta["config.name"] == "cpu" and meta["decode"] == "argmax"
    assert load_config(meta["config"]) == load_config("cpu", TINY_SET)
    assert meta["camera_hw"] == [32, 96] and meta["inputs"] == ["image", "purpose"]
    assert meta["checkpoint.epoch"] == 1 and "git_commit" in meta["checkpoint.code_version"]


def test_networks_branching_with_speed_input_exports_a_speed_input(tmp_path: Path) -> None:
    cfg = load_config("cpu", [*TINY_SET, "model.branching=networks", "model.speed_input=true"])
    torch.manual_seed(1)
    model = BranchedPolicy(cfg.model).eval()
    ck = save_checkpoint(tmp_path / "c.pt", {"config": cfg.to_dict(), "model": model.state_dict(),
                                             "steering_bins": SteeringBins().to_dict()})
    info = export_onnx(ck, tmp_path / "m.onnx")
    assert info["inputs"]["speed"] == ["batch"]
    assert info["max_abs_prob_diff"] <= TOLERANCE and info["argmax_agreement"] == 1.0
    session = ort.InferenceSession(str(tmp_path / "m.onnx"),
                                   providers=["CPUExecutionProvider"])
    x = torch.randint(0, 256, (4, 3, 16, 48), dtype=torch.uint8)
    purpose, speed = torch.tensor([3, 2, 1, 0]), torch.tensor([0.0, 2.0, 4.0, 6.0])
    got = session.run(None, {"image": x.float().numpy(), "purpose": purpose.numpy(),
                             "speed": speed.numpy()})[0]
    with torch.no_grad():
        ref = torch.softmax(model(x, purpose, speed)["logits"], -1).numpy()
    assert np.abs(got - ref).max() <= TOLERANCE
    fast = session.run(None, {"image": x.float().numpy(), "purpose": purpose.numpy(),
                              "speed": (speed + 3.0).numpy()})[0]
    assert np.abs(fast - got).max() > 1e-4  # the speed does reach the output


def test_an_existing_file_is_kept_without_force(tiny_run: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "policy.onnx"
    path.write_bytes(b"precious")
    with pytest.raises(CildriveError, match="exists; pass --force"):
        export_onnx(tiny_run / "best.pt", path)
    assert main(["export", "--checkpoint", str(tiny_run / "best.pt"), "--onnx", str(path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert path.read_bytes() == b"precious"
    assert main(["export", "--checkpoint", str(tiny_run / "best.pt"), "--onnx", str(path),
                 "--force"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"wrote {path} (opset 17); onnxruntime vs PyTorch: max |prob diff|")
    assert "argmax agreement 100.0 %" in out
    assert path.read_bytes()[:8] != b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.onnx"]


def test_bad_checkpoints_and_failed_checks_write_nothing(tiny_run: Path, tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"junk")
    with pytest.raises(CheckpointError, match=r"junk\.pt: not a readable checkpoint"):
        export_onnx(junk, tmp_path / "a.onnx")
    monkeypatch.setattr(export_module, "PROB_TOLERANCE", -1.0)  # no export can pass
    with pytest.raises(CheckpointError, match=r"disagrees with PyTorch.*nothing written"):
        export_onnx(tiny_run / "best.pt", tmp_path / "b.onnx")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.pt"]


def test_the_checkpoints_branch_mapping_is_built_in(tiny_run: Path, tiny_dataset: Path,
                                                    tmp_path: Path) -> None:
    ck = torch.load(tiny_run / "best.pt", weights_only=True)
    ck["config"] = load_config(ck["config"], ["train.precision=fp32"]).to_dict()
    ck["branch_of_purpose"] = {"follow": 3, "straight": 2, "left": 1, "right": 0}
    torch.save(ck, tmp_path / "perm.pt")
    export_onnx(tmp_path / "perm.pt", tmp_path / "perm.onnx")
    assert read_metadata(tmp_path / "perm.onnx")["branch_of_purpose"] == ck["branch_of_purpose"]
    images = camera_frames(tiny_dataset, 4)
    purposes = np.arange(4, dtype=np.int64)
    x = resize_images(images, 16, 48)
    session = ort.InferenceSession(str(tmp_path / "perm.onnx"),
                                   providers=["CPUExecutionProvider"])
    got = session.run(["probs"], {"image": x.float().numpy(), "purpose": purposes})[0]
    model = BranchedPolicy(load_config(ck["config"]).model)
    model.load_state_dict(ck["model"])
    with torch.no_grad():
        every = torch.softmax(model.eval().forward_all(x), -1).numpy()
    assert np.abs(got - every[np.arange(4), [3, 2, 1, 0]]).max() <= TOLERANCE
    assert np.abs(got - every[np.arange(4), [0, 1, 2, 3]]).max() > 1e-3  # mapping matters
    ref = torch.softmax(load_predictor(tmp_path / "perm.pt").logits(images, purposes), -1)
    assert np.abs(got - ref.numpy()).max() <= TOLERANCE
