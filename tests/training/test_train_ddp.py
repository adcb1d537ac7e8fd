"""Distributed data parallel training on the CPU: two processes under torchrun (gloo),
through the real command line, train like one process (run in the test's own) at the same
global batch and write one loadable checkpoint."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter
from cildrive.policy.checkpoint import load_checkpoint, model_from_checkpoint
from cildrive.policy.predictor import load_predictor

pytestmark = pytest.mark.slow  # a 1-process and a 2-process (torchrun) run: about 25 s per case

LR = 2.0e-3  # the cpu config's learning rate
# Comparable by construction: fp32, no augmentation, a constant learning rate, no dropout
# (each rank draws its own masks), plain shuffling and a backbone without BatchNorm
# (timm's test_efficientnet_gn: GroupNorm normalises each image alone, whereas BatchNorm
# under DDP normalises over each process's half of the batch, and test_resnet then ends
# 0.025 apart, more than training moves the weights). Two epochs of 64 frames, 2 steps
# each at the global batch of 32 (16 per process).
SAME_RUN: tuple[str, ...] = (
    "model.backbone=test_efficientnet_gn", "model.input_height=16", "model.input_width=48",
    "model.dropout=0", "optim.batch_size=32", "optim.epochs=2", "optim.warmup_steps=0",
    f"optim.lr={LR}", "optim.schedule=constant", "data.augment=false", "data.balance=none",
    "data.samples_per_epoch=64", "data.val_fraction=0.25", "train.precision=fp32",
    "train.eval_batch_size=64",
)
# Two processes add the gradient in another order (two half sums, then gloo's mean) than
# one process (one sum): float32 rounding, about 1e-7 relative. Adam divides each gradient
# by its own magnitude, so the rounding stays that small relative to a step everywhere
# except where a gradient is itself near Adam's eps (1e-8; GroupNorm makes a conv filter's
# scale nearly free): there a step of up to LR can round to a different fraction of LR.
# Measured after 4 steps: heads at most 8e-6 apart, networks 94 of 428 k weights over
# 1e-5 and at most 3.2e-4. So: every weight within half a step, and all but 0.1 % of the
# weights within 1e-5 (0.5 % of a step), whereas the second epoch alone moves 98 % of the
# weights by more than 1e-5: a wrong split, a missed average or a skipped step fails.
ATOL_ALL = 0.5 * LR  # [weight units] for every weight
ATOL_BULK = 1e-5  # [weight units] for all but FRACTION_OVER of them
FRACTION_OVER = 1e-3


@pytest.fixture(scope="module")
def synthetic_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Four made-up episodes of 40 frames (one for validation), 32 x 96 camera."""
    path = tmp_path_factory.mktemp("ddp_data") / "synthetic.h5"
    with DatasetWriter(path, metadata={"configs": {}, "seeds": {}}, image_shape=(32, 96, 3),
                       scenes=[("s", "name: s\n")]) as w:
        for r in range(4):
            w.write_episode(synthetic_episode(r, 40, (32, 96, 3)))
    return path


def _float_weights(path: Path) -> dict[str, torch.Tensor]:
    state = load_checkpoint(path)["model"]
    return {k: v.float() for k, v in state.items() if v.is_floating_point()}


def _abs_diff(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> torch.Tensor:
    """|a - b| of every weight, flattened into one vector."""
    assert a.keys() == b.keys()
    return torch.cat([(a[k] - b[k]).abs().flatten() for k in a])


def _train_cli(data: Path, sets: tuple[str, ...], out: Path, processes: int) -> str:
    """stdout of ``cildrive train`` on ``processes`` CPU processes (torchrun for 2), one
    thread each."""
    launch = (["-m", "torch.distributed.run", "--standalone", "--nproc_per_node",
               str(processes)] if processes > 1 else [])
    cmd = [sys.executable, *launch, "-m", "cildrive.cli", "train", "--data", str(data),
           "--config", "cpu", *(arg for item in sets for arg in ("--set", item)),
           "--out", str(out), "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "CUDA_VISIBLE_DEVICES": ""}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env,
                          check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def _train_here(data: Path, sets: tuple[str, ...], out: Path) -> str:
    """What ``cildrive train`` prints, for one process run in this one, on one thread
    (the reference: it saves a Python start and an import of torch, about 5 s)."""
    from cildrive.training.config import load_config
    from cildrive.training.train import train

    lines: list[str] = []
    threads = torch.get_num_threads()
    try:
        train([data], load_config("cpu", (*sets, "train.threads=1")), out, progress=False,
              say=lines.append)
    finally:
        torch.set_num_threads(threads)
    return "\n".join(lines)


def _metrics(out: Path) -> list[dict[str, str]]:
    with (out / "metrics.csv").open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("branching", ["heads", "networks"])
def test_two_processes_train_like_one_at_the_same_global_batch(
        synthetic_dataset: Path, tmp_path: Path, branching: str) -> None:
    sets = (*SAME_RUN, f"model.branching={branching}")
    one, two = tmp_path / "one", tmp_path / "two"
    assert "on cpu, precision" in _train_here(synthetic_dataset, sets, one)
    stdout = _train_cli(synthetic_dataset, sets, two, 2)
    assert "x 2 processes" in stdout
    assert stdout.count(f"wrote {two / 'best.pt'}") == 1  # rank 0 alone writes

    ck = load_checkpoint(two / "last.pt")
    _model, cfg, _bins = model_from_checkpoint(ck)
    assert cfg.branching.value == branching and ck["epoch"] == 2
    assert not any(k.startswith("module.") for k in ck["model"])  # the bare network

    # The weights: equal within the tolerances above, while the second epoch alone
    # (2 steps) moves nearly all of them by more, so the tolerance tells a step apart.
    final_one = _float_weights(one / "last.pt")
    diff = _abs_diff(final_one, _float_weights(two / "last.pt"))
    assert float(diff.max()) <= ATOL_ALL, f"max |weight difference| {float(diff.max()):.3g}"
    over = float((diff > ATOL_BULK).double().mean())
    assert over <= FRACTION_OVER, f"{100 * over:.3f} % of the weights differ by > {ATOL_BULK}"
    moved = _abs_diff(final_one, _float_weights(one / "epoch_001.pt"))
    assert float((moved > ATOL_BULK).double().mean()) > 0.9

    # Both ranks' shares count, and rank 0 validates the same network.
    rows_one, rows_two = _metrics(one), _metrics(two)
    assert [int(r["train_frames"]) for r in rows_two] == [64, 64]
    assert [int(r["train_frames"]) for r in rows_one] == [64, 64]
    assert [int(r["step"]) for r in rows_two] == [int(r["step"]) for r in rows_one] == [2, 4]
    np.testing.assert_allclose([float(r["val_loss"]) for r in rows_two],
                               [float(r["val_loss"]) for r in rows_one], rtol=1e-4)

    pred = load_predictor(two / "best.pt")
    images = np.zeros((4, 32, 96, 3), np.uint8)
    angles = pred.predict(images, np.arange(4))
    assert angles.shape == (4,) and np.all(np.abs(angles) <= 540.0)
