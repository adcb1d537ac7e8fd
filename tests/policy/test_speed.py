"""The CILRS options: a speed head trained from the speed labels, and the measured speed as
an input that changes the prediction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cildrive.data.reader import open_dataset
from cildrive.policy.checkpoint import load_checkpoint
from cildrive.policy.predictor import load_predictor
from cildrive.training.config import load_config
from cildrive.training.train import train
from support import TINY_SET

SPEED = (*TINY_SET, "model.speed_input=true", "model.speed_head=true",
         "optim.speed_loss_weight=1.0", "model.dropout=0.0")


@pytest.mark.slow  # trains, then drives
def test_speed_head_and_input_train_and_drive(tiny_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    train([tiny_dataset], load_config("cpu", SPEED), out, progress=False,
          say=lambda _line: None)
    ck = load_checkpoint(out / "best.pt")
    assert ck["config"]["model"]["speed_head"] and ck["config"]["model"]["speed_input"]
    heads = [k for k in ck["model"] if "speed_head" in k]
    assert heads, "the speed head's weights are in the checkpoint"
    # the speed loss trains the head: the same seed without it leaves other weights there
    unweighted = tmp_path / "run0"
    train([tiny_dataset], load_config("cpu", (*SPEED, "optim.speed_loss_weight=0.0")),
          unweighted, progress=False, say=lambda _line: None)
    ck0 = load_checkpoint(unweighted / "best.pt")
    assert any(not torch.equal(ck["model"][k], ck0["model"][k]) for k in heads)
    pred = load_predictor(out / "best.pt")
    with open_dataset(tiny_dataset) as ds:
        images = ds.images(list(range(0, 64, 4)))
        purposes = ds.field("purpose")[:64:4]
    slow = pred.logits(images, purposes, np.full(len(images), 0.5))
    fast = pred.logits(images, purposes, np.full(len(images), 8.0))
    assert not torch.allclose(slow, fast)  # the measured speed reaches the heads
    same = pred.logits(images, purposes, np.full(len(images), 0.5))
    torch.testing.assert_close(slow, same)  # and nothing else varies between calls
