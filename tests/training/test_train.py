"""The training loop: a tiny model overfits, one seed gives one set of weights, resuming
equals not stopping, the run folder's files, and the CLI's refusals."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from cildrive.cli.main import main
from cildrive.core.errors import ConfigError
from cildrive.pipelines.bench import bench_train
from cildrive.policy.bins import SteeringBins
from cildrive.policy.checkpoint import load_checkpoint
from cildrive.policy.network import BranchedPolicy
from cildrive.training.config import load_config
from cildrive.training.frames import load_frames, split_episodes
from cildrive.training.train import Stepper, make_batch, train, validate
from support import TINY_SET, tiny_set_args

TIMING = ("time_s", "images_per_s")  # the only metrics.csv columns that may differ


def cli_train(data: Path, out: Path, *extra: str) -> int:
    return main(["train", "--data", str(data), "--config", "cpu", *tiny_set_args(),
                 "--out", str(out), "--no-progress", *extra])


def weights(run: Path) -> dict[str, torch.Tensor]:
    return torch.load(run / "last.pt", weights_only=True)["model"]


def same_weights(a: Path, b: Path) -> bool:
    wa, wb = weights(a), weights(b)
    return wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


def csv_rows(run: Path) -> list[dict[str, str]]:
    with (run / "metrics.csv").open(newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(f)]


def quiet(_line: str) -> None:
    pass


@pytest.mark.slow  # many epochs
def test_a_tiny_model_overfits_a_tiny_dataset(tiny_dataset: Path) -> None:
    cfg = load_config("cpu", [*TINY_SET, "model.dropout=0", "optim.lr=3e-3",
                              "optim.schedule=constant", "data.augment=false"])
    frames = load_frames([tiny_dataset], (16, 48), progress=False)
    idx = np.linspace(0, len(frames) - 1, 32).astype(np.int64)  # spread over the episodes
    bins, cpu = SteeringBins(), torch.device("cpu")
    torch.manual_seed(0)
    model = BranchedPolicy(cfg.model)
    stepper = Stepper(model, cfg, cpu, steps_per_epoch=1)
    batch = make_batch(frames, idx, bins, cpu)
    assert len(np.unique(batch["label"].numpy())) >= 3  # not one class to memorise
    before = validate(model, frames, idx, cfg, bins, cpu)
    for _ in range(100):
        loss, _logits = stepper.step(batch)
    after = validate(model, frames, idx, cfg, bins, cpu)  # eval mode, as at runtime
    assert before["val_top1"] < 0.6
    assert after["val_top1"] >= 0.95 and after["val_loss"] < 0.1 and loss < 0.05


@pytest.mark.slow  # three training runs
def test_one_seed_gives_identical_weights_and_another_does_not(tiny_dataset: Path,
                                                               tmp_path: Path) -> None:
    cfg = load_config("cpu", TINY_SET)  # with the cpu config's augmentation and balancing
    a = train([tiny_dataset], cfg, tmp_path / "a", progress=False, say=quiet)
    b = train([tiny_dataset], cfg, tmp_path / "b", progress=False, say=quiet)
    assert same_weights(a.out_dir, b.out_dir)
    assert csv_rows(a.out_dir) == csv_rows(b.out_dir)
    other = load_config("cpu", [*TINY_SET, "train.seed=1"])
    c = train([tiny_dataset], other, tmp_path / "c", progress=False, say=quiet)
    assert not same_weights(a.out_dir, c.out_dir)


@pytest.mark.slow  # three training runs
def test_one_epoch_then_resume_to_two_equals_two_epochs(tiny_dataset: Path,
                                                        tmp_path: Path) -> None:
    # A constant rate: the cosine schedule spans optim.epochs, which --epochs changes.
    const = ("--set", "optim.schedule=constant")
    assert cli_train(tiny_dataset, tmp_path / "whole", *const, "--epochs", "2") == 0
    assert cli_train(tiny_dataset, tmp_path / "parts", *const, "--epochs", "1") == 0
    assert len(csv_rows(tmp_path / "parts")) == 1
    assert main(["train", "--data", str(tiny_dataset), "--out", str(tmp_path / "parts"),
                 "--resume", "--epochs", "2", "--no-progress"]) == 0
    assert same_weights(tmp_path / "whole", tmp_path / "parts")
    rows = csv_rows(tmp_path / "whole")
    assert [r["epoch"] for r in rows] == ["1", "2"]
    assert csv_rows(tmp_path / "parts") == rows
    for name in ("last.pt", "best.pt", "epoch_002.pt"):
        ck = load_checkpoint(tmp_path / "parts" / name)
        assert ck["epoch"] == 2 and ck["config"]["optim"]["epochs"] == 2


class Interrupted(Exception):
    pass


@pytest.mark.slow  # a stopped run, its resume and a reference
def test_a_run_stopped_after_an_epoch_resumes_as_if_never_stopped(tiny_dataset: Path,
                                                                   tmp_path: Path) -> None:
    cfg = load_config("cpu", [*TINY_SET, "optim.epochs=2"])  # cosine, warm-up, augmented

    def stop_after_first_epoch(line: str) -> None:
        if line.startswith("epoch 1/2"):
            raise Interrupted

    whole = train([tiny_dataset], cfg, tmp_path / "whole", progress=False, say=quiet)
    with pytest.raises(Interrupted):
        train([tiny_dataset], cfg, tmp_path / "cut", progress=False, say=stop_after_first_epoch)
    assert load_checkpoint(tmp_path / "cut" / "last.pt")["epoch"] == 1
    resumed = train([tiny_dataset], None, tmp_path / "cut", resume=True, progress=False,
                    say=quiet)
    assert same_weights(whole.out_dir, resumed.out_dir)
    assert csv_rows(whole.out_dir) == csv_rows(resumed.out_dir)
    a, b = (torch.load(r.out_dir / "last.pt", weights_only=True) for r in (whole, resumed))
    assert a["scheduler"] == b["scheduler"] and a["best_metric"] == b["best_metric"]
    with pytest.raises(ConfigError, match="trained with another config"):
        train([tiny_dataset], load_config("cpu", TINY_SET), tmp_path / "cut", resume=True,
              progress=False, say=quiet)


def test_the_run_folder_holds_what_the_docs_say(tiny_run: Path, tiny_dataset: Path) -> None:
    names = {p.name for p in tiny_run.iterdir()}
    assert {"last.pt", "best.pt", "epoch_001.pt", "metrics.csv", "data_report.json",
            "config.yaml", "tensorboard"} <= names
    assert any(p.name.startswith("events.out.tfevents") for p in (tiny_run / "tensorboard")
               .iterdir())
    stored = yaml.safe_load((tiny_run / "config.yaml").read_text(encoding="utf-8"))
    assert load_config(stored) == load_config("cpu", TINY_SET)
    rep = json.loads((tiny_run / "data_report.json").read_text(encoding="utf-8"))
    per_purpose = [e["train"]["frames"] + e["val"]["frames"] for e in rep["purposes"].values()]
    assert sum(per_purpose) == rep["frames"] and rep["episodes"] == 3
    with (tiny_run / "metrics.csv").open(newline="") as f:
        (row,) = list(csv.DictReader(f))
    for key in ("epoch", "step", "lr", "train_loss", "train_top1", "train_frames",
                "val_loss", "val_top1", "val_within1", "val_mae_deg", "val_follow_top1",
                "time_s", "images_per_s"):
        assert key in row, key
    assert 0.0 <= float(row["val_top1"]) <= float(row["val_within1"]) <= 1.0


def test_validation_holds_out_whole_episodes() -> None:
    train_eps, val_eps = split_episodes(10, 0.2, seed=0)
    assert len(val_eps) == 2 and len(train_eps) == 8
    assert sorted([*train_eps, *val_eps]) == list(range(10))
    assert list(split_episodes(10, 0.2, seed=0)[1]) == list(val_eps)
    assert len(split_episodes(3, 0.1, seed=0)[1]) == 1  # at least one held out


def test_the_cli_refuses_a_used_run_folder_without_force_or_resume(
        tiny_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    assert cli_train(tiny_dataset, out) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out / 'best.pt'}" in printed
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert cli_train(tiny_dataset, out) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already holds a training run" in err
    assert "--resume" in err and "--force" in err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert cli_train(tiny_dataset, out, "--force", "--set", "train.seed=4") == 0
    assert (out / "last.pt").read_bytes() != before["last.pt"]
    empty = tmp_path / "empty"
    assert main(["train", "--data", str(tiny_dataset), "--out", str(empty), "--resume"]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err


def test_bench_train_reports_rates_and_latency() -> None:
    r = bench_train("cpu", overrides=TINY_SET, steps=1, repeats=2, warmup=0, infer_frames=2)
    assert r["benchmark"] == "train" and r["config"] == "cpu" and r["input"] == "16 x 48"
    assert r["backbone"] == "test_resnet" and r["batch_size"] == 32
    assert len(r["train_images_per_s_runs"]) == 2 and r["train_images_per_s"] > 0
    assert r["infer_ms_per_frame"] > 0 and r["precision"] in ("bf16", "fp32")
    assert r["threads"] >= 1 and r["torch"] == torch.__version__


@pytest.mark.parametrize("samples", [pytest.param(None, marks=pytest.mark.slow), 96])
def test_the_cosine_schedule_reaches_zero_at_the_last_step(tiny_dataset: Path, tmp_path: Path,
                                                           samples: int | None) -> None:
    cfg = load_config("cpu", [*TINY_SET, "optim.epochs=2", "optim.schedule=cosine",
                              f"data.samples_per_epoch={'null' if samples is None else samples}"])
    result = train([tiny_dataset], cfg, tmp_path / "run", progress=False, say=quiet)
    first, last = result.history
    per_epoch = samples or first["train_frames"]
    assert first["train_frames"] == per_epoch
    assert last["step"] == 2 * -(-per_epoch // 32)  # ceil: the last batch may be short
    assert first["lr"] > 0 and last["lr"] == pytest.approx(0.0, abs=1e-12)
