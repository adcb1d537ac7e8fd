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

from cildrive.core.errors import DatasetError
from cildrive.policy.checkpoint import load_checkpoint
from cildrive.training.config import load_config
from cildrive.training.frames import load_frames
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
