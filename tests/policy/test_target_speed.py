"""Learned speed (issue 13): the expert's target-speed label in the dataset, a per-branch
target-speed head trained from it, the predictor's speed output, the runtime that follows
it, the ONNX output, and the refusals around files written before the label existed."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import ClassVar

import h5py
import numpy as np
import onnxruntime as ort
import pytest
import torch

from cildrive.cli.main import main
from cildrive.core.errors import ConfigError, DatasetError
from cildrive.data.format import ADDED_FIELDS, EpisodeData
from cildrive.data.reader import open_dataset
from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter
from cildrive.expert.driver import ExpertConfig, ExpertDriver
from cildrive.expert.speed import KMH
from cildrive.policy.checkpoint import load_checkpoint
from cildrive.policy.export import export_onnx
from cildrive.policy.network import BranchedPolicy
from cildrive.policy.predictor import load_predictor
from cildrive.policy.runtime import PolicyDriver, RuntimeConfig
from cildrive.rollout.harness import evaluation_sim_config, run_episodes
from cildrive.sim.builtin import narrow_track
from cildrive.sim.scene import Agent, AgentKind, Scene
from cildrive.sim.testing import corridor
from cildrive.training.config import load_config
from cildrive.training.train import target_speed_loss, train
from support import TINY_SET

SHAPE = (32, 96, 3)
META = {"configs": {"sim": {"control_dt_s": 0.1}}, "seeds": {"seed": 3},
        "command_line": "test"}
CRUISE = 15 * KMH


# ---------------------------------------------------------------------------- the label
def _crossing() -> Scene:
    ped = Agent(id="ped", kind=AgentKind.PEDESTRIAN, path=((30.0, -6.0), (30.0, 6.0)),
                speeds_mps=(1.3,), start_within_m=16.0, length_m=0.45, width_m=0.6,
                height_m=1.75, colour=(0.1, 0.2, 0.6))
    return dataclasses.replace(corridor(length_m=80.0), agents=(ped,))


class Creeping:
    """A DAgger-style driver: the expert labels (``act``), the car drives straight at a
    constant 1.2 m/s whatever the expert says (``execute``)."""

    def __init__(self, expert: ExpertDriver):
        self.expert = expert

    def reset(self, slot, plan, rng):  # type: ignore[no-untyped-def]
        self.expert.reset(slot, plan, rng)

    def act(self, obs, batch):  # type: ignore[no-untyped-def]
        return self.expert.act(obs, batch)

    def execute(self, obs, label):  # type: ignore[no-untyped-def]
        return np.column_stack([label[:, 0], np.full(len(label), 1.2)])


def test_the_label_is_the_experts_clean_target_speed_also_where_another_driver_drives(
        ) -> None:
    cfg = dataclasses.replace(evaluation_sim_config(render=False), route_length_m=60.0)
    steps: list[dict] = []  # type: ignore[type-arg]
    run_episodes(_crossing(), lambda sc, c: ExpertDriver(sc, c.vehicle, ExpertConfig()),
                 runs=1, seed=0, sim_config=cfg, progress=False,
                 on_step=lambda r, st: steps.append(st))
    label = np.array([s["target_speed_label_mps"] for s in steps])
    applied = np.array([s["target_speed_mps"] for s in steps])
    np.testing.assert_array_equal(label, applied)  # the expert drives: label = executed
    assert label.min() == 0.0 and label.max() == pytest.approx(CRUISE, abs=1e-6)  # stop, go

    steps.clear()
    run_episodes(_crossing(), lambda sc, c: Creeping(ExpertDriver(sc, c.vehicle)),
                 runs=1, seed=0, sim_config=cfg, progress=False,
                 on_step=lambda r, st: steps.append(st))
    label = np.array([s["target_speed_label_mps"] for s in steps])
    applied = np.array([s["target_speed_mps"] for s in steps])
    np.testing.assert_array_equal(applied, 1.2)
    # the expert's answer: cruise on the open road, and (under the 3.7 m/s its speed rule
    # gives for a start's steering) slower for the pedestrian the creeping car nears
    assert label.max() == pytest.approx(CRUISE, abs=1e-6) and label.min() < 2.5


# ---------------------------------------------------------------- files without the label
def _write(path: Path, n: int = 3) -> Path:
    with DatasetWriter(path, metadata=META, image_shape=SHAPE, scenes=[narrow_track()]) as w:
        for r in range(n):
            w.write_episode(synthetic_episode(r, 12, SHAPE))
    return path


def _drop_label(path: Path) -> Path:
    """The file as a cildrive from before the label would have written it."""
    with h5py.File(path, "a") as f:
        del f["frames/target_speed_label_mps"]
    return path


def test_a_file_written_before_the_label_opens_and_refuses_only_the_label(
        tmp_path: Path) -> None:
    assert ADDED_FIELDS == {"target_speed_label_mps"}
    old = _drop_label(_write(tmp_path / "old.h5"))
    with open_dataset(old) as ds:
        assert not ds.has_field("target_speed_label_mps") and ds.has_field("speed_mps")
        assert len(ds.field("speed_mps")) == ds.num_frames == 36
        assert "target_speed_label_mps" not in ds.frames(0)  # the rest reads as before
        with pytest.raises(DatasetError) as err:
            ds.field("target_speed_label_mps")
    text = str(err.value)
    assert str(old) in text and "frames/target_speed_label_mps" in text
    assert "collect it again" in text and "\n" not in text
    # training a target-speed head on it stops before any image is read ...
    with pytest.raises(DatasetError, match="target_speed_label_mps"):
        train([old], load_config("cpu", (*TINY_SET, "model.target_speed=true")),
              tmp_path / "run", progress=False, say=lambda _line: None)
    assert not (tmp_path / "run").exists()
    # ... and a resume would lose the label for good: refused, and the file is untouched
    before = old.read_bytes()
    with pytest.raises(DatasetError, match="older cildrive"):
        DatasetWriter(old, metadata=META, image_shape=SHAPE, scenes=[narrow_track()],
                      mode="resume").close()
    assert old.read_bytes() == before


def test_a_negative_target_speed_label_is_refused(tmp_path: Path) -> None:
    ep = synthetic_episode(0, 10, SHAPE)
    frames = dict(ep.frames)
    frames["target_speed_label_mps"] = np.full(10, -1.0)
    bad = EpisodeData(**{**{f.name: getattr(ep, f.name) for f in dataclasses.fields(ep)},
                         "frames": frames})
    with DatasetWriter(tmp_path / "d.h5", metadata=META, image_shape=SHAPE,
                       scenes=[narrow_track()]) as w, \
            pytest.raises(DatasetError, match="negative target speed"):
        w.write_episode(bad)


# ------------------------------------------------------------------------- the network
def _stop_dataset(path: Path, episodes: int = 24, length: int = 30) -> Path:
    """Frames whose target speed is 0 where a red block stands in the image and cruise
    speed otherwise (steering labels as usual): what a head must learn to stop."""
    rng = np.random.default_rng(5)
    with DatasetWriter(path, metadata=META, image_shape=SHAPE, scenes=[narrow_track()]) as w:
        for r in range(episodes):
            ep = synthetic_episode(r, length, SHAPE)
            frames = dict(ep.frames)
            images = frames["image"].copy() // 2
            block = rng.random(length) < 0.5
            images[block, 8:24, 36:60] = (255, 0, 0)
            frames["image"] = images
            frames["target_speed_label_mps"] = np.where(block, 0.0, CRUISE)
            w.write_episode(EpisodeData(**{**{f.name: getattr(ep, f.name)
                                              for f in dataclasses.fields(ep)},
                                           "frames": frames}))
    return path


TARGET = (*TINY_SET, "model.target_speed=true", "optim.epochs=3", "model.dropout=0.0",
          "data.augment=false", "optim.lr=3e-3", "data.val_fraction=0.25")


@pytest.mark.slow  # trains for a few seconds, then drives
def test_a_target_speed_head_learns_to_stop_and_the_runtime_follows_it(
        tmp_path: Path) -> None:
    data = _stop_dataset(tmp_path / "stop.h5")
    out = tmp_path / "run"
    result = train([data], load_config("cpu", TARGET), out, progress=False,
                   say=lambda _line: None)
    row = result.history[-1]
    assert row["val_yield_frames"] > 50
    # a constant guess is off by half the cruise speed on average: the head learned more
    assert row["val_target_speed_mae_mps"] < 0.25 * CRUISE
    assert row["val_yield_recall"] >= 0.9
    ck = load_checkpoint(out / "best.pt")
    assert ck["config"]["model"]["target_speed"]
    assert any(".target." in k for k in ck["model"])

    pred = load_predictor(out / "best.pt")
    assert pred.has_target_speed and pred.info["target_speed"] is True
    with open_dataset(data) as ds:
        idx = list(range(0, ds.num_frames, 7))
        images, purposes = ds.images(idx), ds.field("purpose")[idx]
        label = ds.field("target_speed_label_mps")[idx]
    angles, speeds = pred.predict_controls(images, purposes)
    assert speeds is not None and speeds.shape == angles.shape == (len(idx),)
    np.testing.assert_array_equal(angles, pred.predict(images, purposes))
    assert np.mean((speeds < 1.0) == (label < 1.0)) >= 0.9

    driver = PolicyDriver(pred, control_dt_s=0.1)
    assert driver.learned_speed
    obs = {"image": images, "purpose": purposes, "speed": np.zeros((len(idx), 1))}
    actions = driver.act(obs)
    rule = RuntimeConfig().speed_rule().target(actions[:, 0])
    stop = speeds < RuntimeConfig().stop_below_mps
    np.testing.assert_array_equal(actions[stop, 1], 0.0)
    np.testing.assert_allclose(actions[~stop, 1], np.minimum(speeds, rule)[~stop])
    ruled = PolicyDriver(pred, RuntimeConfig(speed_source="rule"), control_dt_s=0.1)
    assert not ruled.learned_speed
    np.testing.assert_allclose(ruled.act(obs)[:, 1], rule)

    # the ONNX model carries the speed output, checked against PyTorch
    onnx = tmp_path / "p.onnx"
    info = export_onnx(out / "best.pt", onnx)
    assert info["outputs"] == {"probs": ["batch", 30], "target_speed": ["batch"]}
    assert info["max_abs_speed_diff_mps"] <= 1e-3
    session = ort.InferenceSession(str(onnx), providers=["CPUExecutionProvider"])
    assert [o.name for o in session.get_outputs()] == ["probs", "target_speed"]


def test_each_sample_gets_its_own_branchs_target_speed_in_both_branchings() -> None:
    for branching in ("heads", "networks"):
        cfg = load_config("cpu", (*TINY_SET, "model.target_speed=true",
                                  f"model.branching={branching}")).model
        torch.manual_seed(0)
        model = BranchedPolicy(cfg).eval()
        image = torch.randint(0, 256, (8, 3, 16, 48)).float()
        branch = torch.tensor([0, 1, 2, 3, 3, 2, 1, 0])
        out = model(image, branch)
        _, every = model.forward_all_outputs(image)
        assert every is not None and every.shape == (8, 4)
        torch.testing.assert_close(out["target_speed"], every[torch.arange(8), branch])
        assert len(set(every[0].tolist())) == 4  # four distinct branches


def test_the_target_speed_loss_reaches_only_the_samples_own_branch() -> None:
    cfg = load_config("cpu", (*TINY_SET, "model.target_speed=true", "model.dropout=0.0")).model
    model = BranchedPolicy(cfg)
    image = torch.randint(0, 256, (4, 3, 16, 48)).float()
    out = model(image, torch.full((4,), 2))
    target_speed_loss(out["target_speed"], torch.zeros(4), yield_weight=10.0).backward()
    heads = model.networks[0].head_list
    grads = [h.target.parameters().__next__().grad for h in heads if h.target is not None]
    assert grads[2] is not None and grads[2].abs().sum() > 0
    assert all(g is None or g.abs().sum() == 0 for i, g in enumerate(grads) if i != 2)


# ------------------------------------------------------------------------- the runtime
class Fixed:
    """A fake predictor with a target-speed head: fixed angles and speeds."""

    camera_hw = (6, 9)
    info: ClassVar[dict] = {"fake": True}
    has_target_speed = True

    def __init__(self, speeds: list[float]):
        self.speeds = np.asarray(speeds, dtype=np.float64)

    def predict(self, images, purposes, speeds_mps):  # type: ignore[no-untyped-def]
        raise AssertionError("the runtime must take both outputs from one call")

    def predict_controls(self, images, purposes, speeds_mps):  # type: ignore[no-untyped-def]
        return np.zeros(len(images)), self.speeds


def _obs(n: int) -> dict[str, np.ndarray]:
    return {"image": np.zeros((n, 6, 9, 3), np.uint8), "purpose": np.zeros(n, np.int64),
            "speed": np.zeros((n, 1))}


def test_the_runtime_stops_below_the_threshold_and_never_exceeds_the_rule() -> None:
    driver = PolicyDriver(Fixed([0.2, 0.6, 3.0, 9.0, -1.0]), control_dt_s=0.1)
    np.testing.assert_allclose(driver.act(_obs(5))[:, 1], [0.0, 0.6, 3.0, CRUISE, 0.0])
    np.testing.assert_allclose(driver.last_predicted_speed_mps, [0.2, 0.6, 3.0, 9.0, 0.0])


def test_speed_source_learned_needs_a_head_and_bad_values_are_named() -> None:
    class Plain:
        camera_hw = (6, 9)
        info: ClassVar[dict] = {}

        def predict(self, images, purposes, speeds_mps):  # type: ignore[no-untyped-def]
            return np.zeros(len(images))

    with pytest.raises(ConfigError, match=r"runtime\.speed_source: 'learned' needs"):
        PolicyDriver(Plain(), RuntimeConfig(speed_source="learned"), control_dt_s=0.1)
    auto = PolicyDriver(Plain(), control_dt_s=0.1)
    assert not auto.learned_speed
    np.testing.assert_allclose(auto.act(_obs(2))[:, 1], CRUISE)  # the paper's rule
    with pytest.raises(ConfigError, match=r"runtime\.speed_source: must be one of"):
        RuntimeConfig(speed_source="fast")
    with pytest.raises(ConfigError, match=r"runtime\.stop_below_mps"):
        RuntimeConfig(stop_below_mps=-1.0)


def test_the_cli_refuses_speed_source_without_a_checkpoint(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code = main(["evaluate", "--scene", "narrow_track", "--speed-source", "rule",
                 "--out", str(tmp_path / "e")])
    assert code != 0
    assert "--speed-source applies to a learned policy" in capsys.readouterr().err
