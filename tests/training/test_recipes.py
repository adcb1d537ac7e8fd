"""What the demo's recipe relies on: sqrt purpose balance, augmentation bounds, the memory
limit, fine-tuning from a checkpoint (train.init_from) on several --data files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import torch

from cildrive.core.errors import ConfigError, DatasetError
from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter
from cildrive.policy.checkpoint import load_checkpoint
from cildrive.training.config import load_config
from cildrive.training.frames import load_frames, seconds_to_crash
from cildrive.training.train import _augment, epoch_order, train
from support import TINY_SET


def test_sqrt_balance_draws_purposes_in_proportion_to_the_root_of_their_counts() -> None:
    counts = {0: 900, 1: 100, 2: 400}  # follow, straight, left; no right turns
    purpose = np.concatenate([np.full(n, p) for p, n in counts.items()])
    frames: Any = SimpleNamespace(purpose=purpose)
    cfg = load_config("cpu", ["data.samples_per_epoch=60000"])
    assert cfg.data.balance.value == "sqrt"
    drawn = purpose[epoch_order(frames, np.arange(purpose.size), cfg, epoch=0)]
    share = np.bincount(drawn, minlength=4) / drawn.size
    want = np.sqrt([900, 100, 400, 0]) / np.sqrt([900, 100, 400]).sum()  # 1/2, 1/6, 1/3, 0
    np.testing.assert_allclose(share, want, atol=0.01)
    again = epoch_order(frames, np.arange(purpose.size), cfg, epoch=0)
    np.testing.assert_array_equal(again, epoch_order(frames, np.arange(purpose.size), cfg, 0))


def test_crash_weight_draws_the_last_seconds_before_a_crash_that_much_more_often() -> None:
    n = 1000
    purpose = np.zeros(n, dtype=np.int64)  # one purpose: the weights alone decide
    to_crash = np.full(n, np.inf, dtype=np.float32)
    to_crash[:50] = np.linspace(0.0, 2.9, 50)  # inside the 3 s window
    to_crash[50:100] = np.linspace(3.1, 8.0, 50)  # a crashed episode's earlier frames
    frames: Any = SimpleNamespace(purpose=purpose, to_crash_s=to_crash)
    base = load_config("cpu", ["data.samples_per_epoch=200000"])
    plain = epoch_order(frames, np.arange(n), base, epoch=0)
    cfg = load_config("cpu", ["data.samples_per_epoch=200000", "data.crash_weight=10"])
    drawn = epoch_order(frames, np.arange(n), cfg, epoch=0)
    window = np.mean(drawn < 50)
    np.testing.assert_allclose(window, 500 / (500 + 950), atol=0.01)  # 50 x 10 of 1,450
    np.testing.assert_allclose(np.mean(plain < 50), 0.05, atol=0.005)
    np.testing.assert_allclose(np.mean((drawn >= 50) & (drawn < 100)), 50 / 1450, atol=0.005)
    # weight 1 draws exactly as before the key existed, even without the crash times
    np.testing.assert_array_equal(
        plain, epoch_order(SimpleNamespace(purpose=purpose), np.arange(n), base, epoch=0))
    # with balance none too: a permutation without the key, weighted draws with it
    none = load_config("cpu", ["data.balance=none", "data.crash_weight=10"])
    drawn = epoch_order(frames, np.arange(n), none, epoch=0)
    assert drawn.size == n and np.mean(drawn < 50) > 0.2


def test_seconds_to_crash_counts_back_from_each_crashed_episodes_crash_frame() -> None:
    episode = np.array([0, 0, 0, 1, 1, 1, 2, 2])
    time_s = np.array([0.0, 0.1, 0.2, 0.0, 0.1, 0.2, 0.0, 0.1])
    crashed = np.array([0, 0, 0, 0, 0, 1, 0, 1], dtype=np.uint8)
    got = seconds_to_crash(episode, time_s, crashed)
    np.testing.assert_allclose(got, [np.inf] * 3 + [0.2, 0.1, 0.0, 0.1, 0.0], atol=1e-6)


def test_load_frames_gives_each_frame_its_time_to_its_episodes_crash(tmp_path: Path) -> None:
    path = tmp_path / "crashes.h5"
    with DatasetWriter(path, metadata={"configs": {}, "seeds": {}}, image_shape=(32, 96, 3),
                       scenes=[("s", "name: s\n")]) as w:
        for r in range(4):  # synthetic runs 1 (and 4, 7, ..) end in a crash on their last frame
            w.write_episode(synthetic_episode(r, 40, (32, 96, 3)))
    frames = load_frames([path], (16, 48), progress=False)
    assert frames.to_crash_s is not None
    crashed = frames.episode == 1
    np.testing.assert_allclose(frames.to_crash_s[crashed], np.arange(39, -1, -1) / 10,
                               atol=1e-5)
    assert np.isinf(frames.to_crash_s[~crashed]).all()


def test_crash_weight_is_refused_out_of_range_with_its_key() -> None:
    for bad in ("data.crash_weight=0", "data.crash_weight=-1", "data.crash_window_s=0"):
        with pytest.raises(ConfigError, match=bad.split("=")[0]):
            load_config("cpu", [bad])


def test_augmentation_jitters_brightness_and_contrast_within_its_bounds() -> None:
    gen = torch.Generator().manual_seed(0)
    image = torch.full((256, 3, 8, 8), 128, dtype=torch.uint8)
    image[:, :, :4] = 64  # some contrast to scale
    out = _augment(image, gen).float()
    mean_shift = out.mean(dim=(1, 2, 3)) - image.float().mean(dim=(1, 2, 3))
    assert mean_shift.abs().max() <= 20.5 and mean_shift.std() > 5  # bias in +-20
    spread = (out[:, :, 4:].mean(dim=(1, 2, 3)) - out[:, :, :4].mean(dim=(1, 2, 3))) / 64
    assert spread.min() >= 0.74 and spread.max() <= 1.26 and spread.std() > 0.05  # gain 1+-0.25
    assert out.shape == image.shape  # no geometric change: the label stays true


def test_the_memory_limit_refuses_before_loading(tiny_dataset: Path) -> None:
    with pytest.raises(DatasetError, match="GB in memory"):
        load_frames([tiny_dataset], (120, 360), max_memory_gb=1e-4, progress=False)


@pytest.mark.slow  # two training runs
def test_init_from_fine_tunes_on_several_data_files(tiny_dataset: Path, tiny_run: Path,
                                                    tmp_path: Path) -> None:
    second = tmp_path / "second.h5"
    shutil.copyfile(tiny_dataset, second)
    start = tiny_run / "best.pt"
    out = tmp_path / "tuned"
    cfg = load_config("cpu", (*TINY_SET, f"train.init_from={start}", "optim.lr=1e-9"))
    train([tiny_dataset, second], cfg, out, progress=False, say=lambda _line: None)
    report = json.loads((out / "data_report.json").read_text())
    assert [Path(s["path"]).name for s in report["sources"]] == ["tiny.h5", "second.h5"]
    one = json.loads((tiny_run / "data_report.json").read_text())
    assert report["frames"] == 2 * one["frames"]
    tuned, init = load_checkpoint(out / "last.pt")["model"], load_checkpoint(start)["model"]
    # a learning rate of 1e-9 keeps the weights where init_from put them (batch-norm
    # statistics are no weights: they follow the data whatever the learning rate) ...
    weights = [k for k in init if init[k].is_floating_point() and "running_" not in k]
    drift = max(float((tuned[k].float() - init[k].float()).abs().max()) for k in weights)
    assert drift < 1e-4
    # ... which is not where a fresh network of the same seed starts (best.pt is that
    # start after one epoch at 2e-3: some 1e-2 away, a hundred times the drift bound)
    fresh = tmp_path / "fresh"
    train([tiny_dataset], load_config("cpu", (*TINY_SET, "optim.lr=1e-9")), fresh,
          progress=False, say=lambda _line: None)
    other = load_checkpoint(fresh / "last.pt")["model"]
    assert max(float((other[k].float() - init[k].float()).abs().max()) for k in weights) > 1e-3
