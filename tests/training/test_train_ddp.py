"""Distributed data parallel training on the CPU: two processes under torchrun (gloo),
through the real command line, write one loadable checkpoint."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cildrive.data.reader import Dataset
from cildrive.policy.checkpoint import load_checkpoint, model_from_checkpoint
from cildrive.policy.predictor import load_predictor
from support import tiny_set_args

pytestmark = pytest.mark.slow  # two torchrun processes: about 20 s each


@pytest.mark.parametrize("branching", ["heads", "networks"])
def test_torchrun_with_two_cpu_processes_writes_a_loadable_checkpoint(
        tiny_dataset: Path, tmp_path: Path, branching: str) -> None:
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone",
           "--nproc_per_node", "2", "-m", "cildrive.cli", "train", "--data",
           str(tiny_dataset), "--config", "cpu", *tiny_set_args(), "--set",
           f"model.branching={branching}", "--out", str(out), "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "CUDA_VISIBLE_DEVICES": ""}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env,
                          check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "x 2 processes" in proc.stdout
    assert proc.stdout.count(f"wrote {out / 'best.pt'}") == 1  # rank 0 alone writes
    ck = load_checkpoint(out / "last.pt")
    _model, cfg, _bins = model_from_checkpoint(ck)
    assert cfg.branching.value == branching and ck["epoch"] == 1
    assert not any(k.startswith("module.") for k in ck["model"])  # the bare network
    with (out / "metrics.csv").open(newline="") as f:
        (row,) = list(csv.DictReader(f))
    # Both ranks' shards count: every training frame but at most one dropped for evenness.
    with Dataset(tiny_dataset) as ds:
        total = ds.num_frames
    assert total - int(row["val_frames"]) - int(row["train_frames"]) in (0, 1)
    pred = load_predictor(out / "best.pt")
    with Dataset(tiny_dataset) as ds:
        f = ds.frames(0)
    angles = pred.predict(f["image"][:4], f["purpose"][:4])
    assert angles.shape == (4,) and np.all(np.abs(angles) <= 540.0)
