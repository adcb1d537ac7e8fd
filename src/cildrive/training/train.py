"""The training loop, top to bottom: data, model, epochs, validation, checkpoints.

``cildrive train --data a.h5 [b.h5 ...] --config cpu --out runs/NAME`` calls
:func:`train`. Each sample's cross-entropy loss comes from its own purpose's branch only
(:class:`~cildrive.policy.network.BranchedPolicy`); the validation split is by episode.

Determinism and resuming: epoch ``e`` draws its sample order from
``SeedSequence([seed, e])`` and reseeds torch (dropout, augmentation) from the seed and
``e``, so a run resumed from the checkpoint after epoch ``e`` goes on exactly as an
uninterrupted run would (same order, same dropout masks, same optimizer state).

Outputs in ``--out``: ``last.pt`` (everything needed to resume), ``best.pt`` (lowest
validation loss), ``epoch_NNN.pt`` (weights of each epoch), ``metrics.csv``,
``tensorboard/`` (event files), ``data_report.json`` (frames and classes per purpose, and
the data's provenance) and ``config.yaml``. Every checkpoint carries ``data_provenance``:
the episodes of its ``--data`` files by scene content, seed and run, united with the
provenance of the ``train.init_from`` checkpoint (so a DAgger round's checkpoint knows
the earlier rounds' data; :mod:`cildrive.data.provenance`). Under ``torchrun``
(environment variable ``WORLD_SIZE`` > 1) it runs distributed data parallel, with the
gloo backend on the CPU and NCCL on GPUs; rank 0 validates and writes.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as td
import torch.nn.functional as F
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm

from cildrive.core.errors import CheckpointError, ConfigError, DatasetError
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.data.provenance import (
    check_provenance,
    dataset_provenance,
    merge_provenance,
)
from cildrive.data.reader import open_dataset
from cildrive.policy.bins import SteeringBins
from cildrive.policy.checkpoint import checkpoint_provenance, load_checkpoint, stored_config
from cildrive.policy.device import autocast, autocast_dtype, pick_device
from cildrive.policy.ensemble import refuse_ensemble
from cildrive.policy.metrics import steering_metrics
from cildrive.policy.network import SPEED_SCALE_MPS, BranchedPolicy
from cildrive.training.config import Balance, Branching, TrainConfig, load_config, to_plain
from cildrive.training.frames import FrameTable, describe_sources, load_frames, split_episodes
from cildrive.training.run_dir import RunFiles

log = logging.getLogger(__name__)


@dataclass
class TrainResult:
    out_dir: Path
    best_checkpoint: Path
    last_checkpoint: Path
    history: list[dict[str, Any]]


# ------------------------------------------------------------------------------ one step
class Stepper:
    """Forward, loss, backward and update of one batch; shared with ``bench train``."""

    def __init__(self, model: torch.nn.Module, cfg: TrainConfig, device: torch.device,
                 steps_per_epoch: int):
        self.model, self.cfg, self.device = model, cfg, device
        self.dtype = autocast_dtype(cfg.train.precision, device)
        o = cfg.optim
        self.optimizer = torch.optim.Adam(model.parameters(), lr=o.lr,
                                          weight_decay=o.weight_decay)
        total = max(1, o.epochs * steps_per_epoch)

        def factor(step: int) -> float:
            warm = min(1.0, (step + 1) / o.warmup_steps) if o.warmup_steps else 1.0
            if o.schedule == "cosine":
                return warm * 0.5 * (1.0 + math.cos(math.pi * min(step, total) / total))
            return warm

        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, factor)

    def loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(loss, logits) of a batch; the logits only of each sample's own branch."""
        m = self.cfg.model
        with autocast(self.device, self.dtype):
            out = self.model(batch["image"], batch["branch"],
                             batch["speed"] if m.speed_input else None)
        logits = out["logits"].float()
        loss = F.cross_entropy(logits, batch["label"],
                               label_smoothing=self.cfg.optim.label_smoothing)
        if m.speed_head and self.cfg.optim.speed_loss_weight > 0:
            loss = loss + self.cfg.optim.speed_loss_weight * F.l1_loss(
                out["speed"].float(), batch["speed"])
        if m.target_speed and self.cfg.optim.target_speed_loss_weight > 0:
            loss = loss + self.cfg.optim.target_speed_loss_weight * target_speed_loss(
                out["target_speed"], batch["target_speed"],
                yield_weight=self.cfg.optim.target_speed_yield_weight)
        return loss, logits

    def step(self, batch: dict[str, torch.Tensor]) -> tuple[float, torch.Tensor]:
        self.model.train()
        loss, logits = self.loss(batch)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.cfg.optim.grad_clip:
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.optim.grad_clip)
        self.optimizer.step()
        self.scheduler.step()
        return float(loss.detach()), logits.detach()


YIELD_LABEL_MPS = 1.0  # [m/s] labels below this (under the speed rule's floor): yielding


def target_speed_loss(pred: torch.Tensor, label: torch.Tensor, *,
                      yield_weight: float = 1.0) -> torch.Tensor:
    """Weighted mean L1 between predicted and labelled target speeds, in units of 5 m/s
    (the speed scale of the network), so a weight of 1 puts it beside the steering
    cross-entropy. Frames whose label is under :data:`YIELD_LABEL_MPS` (the expert
    yields to an agent) weigh ``yield_weight`` times as much as the others: they are a
    few percent of the frames, and an unweighted L1 fits their median, the cruise speed.
    """
    err = (pred.float() - label.float()).abs() / SPEED_SCALE_MPS
    w = torch.where(label < YIELD_LABEL_MPS, float(yield_weight), 1.0)
    return (w * err).sum() / w.sum()


def make_batch(frames: FrameTable, idx: np.ndarray, bins: SteeringBins,
               device: torch.device, augment: torch.Generator | None = None,
               colour_jitter: float = 0.0) -> dict[str, torch.Tensor]:
    t = torch.as_tensor(idx, dtype=torch.int64)
    image = frames.images[t]
    if augment is not None:
        image = _augment(image, augment, colour_jitter)
    batch = {
        # the network's memory order (the frame table's already: then no copy)
        "image": image.to(device, non_blocking=True).contiguous(
            memory_format=torch.channels_last),
        "branch": torch.as_tensor(frames.purpose[idx], device=device),  # branch = purpose
        "label": torch.as_tensor(bins.encode(frames.steer_wheel_deg[idx]), device=device),
        "steer": torch.as_tensor(frames.steer_wheel_deg[idx], device=device),
        "speed": torch.as_tensor(frames.speed_mps[idx], device=device),
    }
    if frames.target_speed_mps is not None:
        batch["target_speed"] = torch.as_tensor(frames.target_speed_mps[idx], device=device)
    return batch


def _augment(image: torch.Tensor, gen: torch.Generator, colour: float = 0.0) -> torch.Tensor:
    """Seeded brightness and contrast jitter per image and, with ``colour`` > 0, a gain
    per colour channel in ``1 +- colour`` (no geometric change: the label is tied to where
    the road is in the image)."""
    n = image.shape[0]
    x = image.float()
    gain = 1.0 + (torch.rand(n, 1, 1, 1, generator=gen) - 0.5) * 0.5
    bias = (torch.rand(n, 1, 1, 1, generator=gen) - 0.5) * 40.0
    if colour > 0:
        gain = gain * (1.0 + (torch.rand(n, 3, 1, 1, generator=gen) - 0.5) * (2.0 * colour))
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    return ((x - mean) * gain + mean + bias).round_().clamp_(0, 255).to(torch.uint8)


# ------------------------------------------------------------------------------ helpers
def epoch_order(frames: FrameTable, train_idx: np.ndarray, cfg: TrainConfig,
                epoch: int) -> np.ndarray:
    """The frames of epoch ``epoch``, in order (a pure function of the seed and epoch)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.train.seed, epoch]))
    size = cfg.data.samples_per_epoch or len(train_idx)
    crash = crash_window(frames, train_idx, cfg)
    if cfg.data.balance == Balance.NONE and crash is None:
        if size == len(train_idx):
            return rng.permutation(train_idx)
        return rng.choice(train_idx, size=size, replace=size > len(train_idx))
    if cfg.data.balance == Balance.NONE:
        weight = np.ones(len(train_idx))
    else:
        purposes = frames.purpose[train_idx]
        counts = np.bincount(purposes, minlength=len(PURPOSE_ORDER)).astype(np.float64)
        # each purpose's share of the draws: equal, or in proportion to sqrt(its frames)
        share = (np.where(counts > 0, 1.0, 0.0) if cfg.data.balance == Balance.PURPOSE
                 else np.sqrt(counts))
        weight = (share / np.maximum(counts, 1))[purposes]  # its frames share its share
    if crash is not None:  # the last seconds before a crash: crash_weight times as often
        weight = np.where(crash, weight * cfg.data.crash_weight, weight)
    return rng.choice(train_idx, size=size, replace=True, p=weight / weight.sum())


def crash_window(frames: FrameTable, idx: np.ndarray, cfg: TrainConfig) -> np.ndarray | None:
    """Which of the frames ``idx`` lie in the last ``data.crash_window_s`` seconds before
    their episode's crash, or None where ``data.crash_weight`` is 1 (no reweighting)."""
    if cfg.data.crash_weight == 1.0:
        return None
    if frames.to_crash_s is None:
        raise DatasetError("data.crash_weight needs each frame's time to its crash; this "
                           "frame table has none", key="data.crash_weight")
    return np.asarray(frames.to_crash_s[idx] <= cfg.data.crash_window_s)


def data_report(frames: FrameTable, train_idx: np.ndarray, val_idx: np.ndarray,
                bins: SteeringBins) -> dict[str, Any]:
    """Frames and steering-class counts per purpose, for training and validation."""
    out: dict[str, Any] = {"frames": len(frames), "episodes": frames.num_episodes,
                           "sources": frames.sources, "purposes": {}}
    for p, name in enumerate(PURPOSE_ORDER):
        entry = {}
        for split, idx in (("train", train_idx), ("val", val_idx)):
            sel = idx[frames.purpose[idx] == p]
            classes = np.bincount(bins.encode(frames.steer_wheel_deg[sel]),
                                  minlength=bins.num_classes)
            entry[split] = {"frames": int(sel.size), "classes": classes.tolist()}
        out["purposes"][name] = entry
    return out


def format_data_report(rep: dict[str, Any]) -> str:
    bars = " ▁▂▃▄▅▆▇█"
    lines = [f"{rep['frames']} frames in {rep['episodes']} episodes; per purpose "
             f"(steering classes, full right .. full left):"]
    total = max(1, sum(e["train"]["frames"] for e in rep["purposes"].values()))
    for name, e in rep["purposes"].items():
        c = np.asarray(e["train"]["classes"], dtype=np.float64)
        spark = "".join(bars[math.ceil(8 * v / c.max())] if c.max() else " " for v in c)
        lines.append(f"  {name:8s} train {e['train']['frames']:7d} "
                     f"({100 * e['train']['frames'] / total:5.1f} %)  val "
                     f"{e['val']['frames']:6d}  |{spark}|")
    return "\n".join(lines)


@torch.inference_mode()
def validate(model: torch.nn.Module, frames: FrameTable, idx: np.ndarray, cfg: TrainConfig,
             bins: SteeringBins, device: torch.device) -> dict[str, Any]:
    """Validation loss and the per-purpose steering metrics."""
    if idx.size == 0:
        return {}
    model.eval()
    dtype = autocast_dtype(cfg.train.precision, device)
    logits_all, losses, targets = [], [], []
    for s in range(0, idx.size, cfg.train.eval_batch_size):
        b = make_batch(frames, idx[s:s + cfg.train.eval_batch_size], bins, device)
        with autocast(device, dtype):
            out = model(b["image"], b["branch"], b["speed"] if cfg.model.speed_input else None)
        logits = out["logits"].float()
        losses.append(F.cross_entropy(logits, b["label"], reduction="sum").item())
        logits_all.append(logits.cpu())
        if "target_speed" in out:
            targets.append(out["target_speed"].float().cpu())
    logits = torch.cat(logits_all)
    result = steering_metrics(logits, frames.steer_wheel_deg[idx], frames.purpose[idx], bins,
                              cfg.model.decode)
    result["val_loss"] = sum(losses) / idx.size
    if targets and frames.target_speed_mps is not None:
        result.update(target_speed_metrics(torch.cat(targets).numpy(),
                                           frames.target_speed_mps[idx]))
    return result


def target_speed_metrics(pred_mps: np.ndarray, label_mps: np.ndarray) -> dict[str, Any]:
    """The target-speed head on validation frames: mean absolute error [m/s] over all of
    them and over those where the expert yields (its label under
    :data:`YIELD_LABEL_MPS`, which the speed rule alone never goes below), with the share
    of those the head also puts under it (``None`` without such frames)."""
    err = np.abs(pred_mps.astype(np.float64) - label_mps)
    slow = label_mps < YIELD_LABEL_MPS
    return {
        "val_target_speed_mae_mps": float(err.mean()) if err.size else None,
        "val_yield_frames": int(slow.sum()),
        "val_yield_mae_mps": float(err[slow].mean()) if slow.any() else None,
        "val_yield_recall": float(np.mean(pred_mps[slow] < YIELD_LABEL_MPS))
        if slow.any() else None,
    }


# ------------------------------------------------------------------------------ the loop
def train(data: Sequence[str | os.PathLike[str]], config: TrainConfig | None,
          out_dir: str | os.PathLike[str], *, resume: bool = False, force: bool = False,
          progress: bool = True, say: Callable[[str], None] | None = None,
          epochs: int | None = None) -> TrainResult:
    """Train a policy (see the module docstring). ``config`` may be None with ``resume``.

    ``epochs`` overrides the config's ``optim.epochs`` (e.g. to extend a resumed run).
    """
    if say is None:
        def say(text: str) -> None:
            print(text, flush=True)
    dist = _Distributed.start()
    out = Path(out_dir)
    files = RunFiles(out, rank0=dist.rank == 0)
    start_epoch, ck = 0, None
    if resume:
        ck = _resume_state(files.last)
        stored = load_config(stored_config(ck["config"]))
        if config is not None and to_plain(config) != to_plain(stored):
            raise ConfigError(f"--resume: {files.last} was trained with another config; "
                              f"resume without --config/--set (or with the same one)")
        config, start_epoch = stored, int(ck["epoch"])
        _check_same_data(out, data)
    elif config is None:
        raise ConfigError("--config: needed unless --resume")
    else:
        files.check(force=force)  # refuse a used folder at once, but replace it only
        # once the data is loaded and checked: a bad request never costs the old run
    if epochs is not None:
        config = load_config(to_plain(config), [f"optim.epochs={int(epochs)}"])
    cfg = config
    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)
    device = dist.device if dist.active else pick_device(cfg.train.device)
    torch.manual_seed(cfg.train.seed)
    bins = SteeringBins(num_classes=cfg.model.num_classes,
                        max_steer_wheel_deg=cfg.model.max_steer_wheel_deg)

    frames = load_frames(data, (cfg.model.input_height, cfg.model.input_width),
                         max_memory_gb=cfg.data.max_memory_gb,
                         progress=progress and dist.rank == 0,
                         target_speed=cfg.model.target_speed, resize=cfg.model.resize)
    train_eps, val_eps = split_episodes(frames.num_episodes, cfg.data.val_fraction,
                                        cfg.train.seed)
    provenance = _data_provenance(data, cfg, ck)
    if ck is None:
        files.claim(force=force)
    try:
        return _train(frames, train_eps, val_eps, cfg, files, dist, device, bins, ck,
                      start_epoch, progress, say, provenance)
    except BaseException:
        files.abandon()  # a new run that saved no epoch leaves nothing behind
        raise


def _train(frames: FrameTable, train_eps: np.ndarray, val_eps: np.ndarray, cfg: TrainConfig,
           files: RunFiles, dist: _Distributed, device: torch.device, bins: SteeringBins,
           ck: dict[str, Any] | None, start_epoch: int, progress: bool,
           say: Callable[[str], None], provenance: dict[str, Any]) -> TrainResult:
    """The loop of :func:`train`, once the data is loaded and the run folder claimed."""
    train_idx = np.flatnonzero(np.isin(frames.episode, train_eps))
    val_idx = np.flatnonzero(np.isin(frames.episode, val_eps))
    report = data_report(frames, train_idx, val_idx, bins)
    report["data_provenance"] = provenance
    crash = crash_window(frames, train_idx, cfg)
    if crash is not None:
        report["crash_window"] = {"seconds": cfg.data.crash_window_s,
                                  "weight": cfg.data.crash_weight,
                                  "train_frames": int(crash.sum())}
    if dist.rank == 0:
        say(format_data_report(report))
        if crash is not None:
            say(f"  {int(crash.sum())} training frames lie in the last "
                f"{cfg.data.crash_window_s:g} s before a crash: drawn "
                f"{cfg.data.crash_weight:g} times as often")
        files.write_json("data_report.json", report)
        files.write_config(cfg)

    # channels-last, as the runtime runs it: oneDNN's convolutions are faster so on a CPU
    model = BranchedPolicy(cfg.model).to(device).to(memory_format=torch.channels_last)
    if cfg.train.init_from and ck is None:
        _init_weights(model, cfg.train.init_from)
    global_batch = cfg.optim.batch_size
    per_rank = max(1, global_batch // dist.world)
    per_epoch = cfg.data.samples_per_epoch or len(train_idx)  # what epoch_order draws
    steps_per_epoch = max(1, (per_epoch // dist.world + per_rank - 1) // per_rank)
    net = dist.wrap(model, find_unused=cfg.model.branching == Branching.NETWORKS)
    stepper = Stepper(net, cfg, device, steps_per_epoch)
    history: list[dict[str, Any]] = []
    best = math.inf
    if ck is not None:
        model.load_state_dict(ck["model"])
        stepper.optimizer.load_state_dict(ck["optimizer"])
        stepper.scheduler.load_state_dict(ck["scheduler"])
        history, best = list(ck.get("history") or []), float(ck.get("best_metric", math.inf))
        files.truncate_csv(start_epoch)
        if dist.rank == 0:
            say(f"resuming {files.last} after epoch {start_epoch}")
    if dist.rank == 0:
        say(f"training {cfg.name}: {cfg.model.backbone} ({cfg.model.branching.value}), "
            f"{sum(p.numel() for p in model.parameters()) / 1e6:.2f} M parameters, input "
            f"{cfg.model.input_height} x {cfg.model.input_width}, {len(train_idx)} train / "
            f"{len(val_idx)} val frames, {cfg.optim.epochs} epochs on {device}"
            f"{f' x {dist.world} processes' if dist.active else ''}, "
            f"precision {stepper.dtype or torch.float32}")
    state_extra = {"camera_hw": list(frames.camera_hw), "steering_bins": bins.to_dict(),
                   "config": cfg.to_dict(), "data_provenance": provenance}
    for epoch in range(start_epoch, cfg.optim.epochs):
        t0 = time.perf_counter()
        row = _run_epoch(stepper, frames, train_idx, cfg, bins, device, epoch, dist,
                         per_rank, progress)
        row.update(validate(model, frames, val_idx, cfg, bins, device)
                   if dist.rank == 0 else {})
        row["time_s"] = time.perf_counter() - t0
        row["images_per_s"] = row["train_frames"] / row["time_s"]
        history.append(row)
        metric = row.get("val_loss", row["train_loss"])
        is_best = metric < best
        best = min(best, metric)
        if dist.rank == 0:
            state = {**state_extra, "model": model.state_dict(), "epoch": epoch + 1,
                     "metrics": row, "history": history,
                     "optimizer": stepper.optimizer.state_dict(),
                     "scheduler": stepper.scheduler.state_dict(), "best_metric": best}
            files.save_epoch(state, epoch, is_best)
            files.log_epoch(row)
            say(_epoch_line(row, cfg.optim.epochs))
        dist.barrier()
    files.close()
    dist.stop()
    if not files.best.exists() and dist.rank == 0:
        raise CheckpointError("no epoch was trained (the run had already finished?)",
                              file=str(files.last))
    return TrainResult(files.out, files.best, files.last, history)


def _run_epoch(stepper: Stepper, frames: FrameTable, train_idx: np.ndarray,
               cfg: TrainConfig, bins: SteeringBins, device: torch.device, epoch: int,
               dist: _Distributed, per_rank: int, progress: bool) -> dict[str, Any]:
    order = epoch_order(frames, train_idx, cfg, epoch)
    usable = (len(order) // dist.world) * dist.world
    mine = order[:usable][dist.rank::dist.world]  # every rank takes as many steps
    torch.manual_seed(cfg.train.seed * 1_000_003 + epoch * 101 + dist.rank)
    gen = torch.Generator().manual_seed(cfg.train.seed * 7919 + epoch) \
        if cfg.data.augment else None
    loss_sum, correct, seen = 0.0, 0, 0
    bar = tqdm(range(0, len(mine), per_rank), desc=f"epoch {epoch + 1}/{cfg.optim.epochs}",
               unit="batch", disable=not (progress and dist.rank == 0), leave=False)
    for s in bar:
        batch = make_batch(frames, mine[s:s + per_rank], bins, device, gen,
                           cfg.data.colour_jitter)
        loss, logits = stepper.step(batch)
        n = len(batch["label"])
        loss_sum += loss * n
        correct += int((logits.argmax(-1) == batch["label"]).sum())
        seen += n
        bar.set_postfix(loss=f"{loss:.3f}")
    bar.close()
    return {"epoch": epoch + 1, "step": stepper.scheduler.last_epoch,
            "lr": stepper.optimizer.param_groups[0]["lr"],
            "train_loss": loss_sum / max(seen, 1), "train_top1": correct / max(seen, 1),
            "train_frames": seen * dist.world}


def _epoch_line(row: dict[str, Any], epochs: int) -> str:
    text = (f"epoch {row['epoch']}/{epochs}: train loss {row['train_loss']:.4f} top-1 "
            f"{100 * row['train_top1']:.1f} %")
    if "val_loss" in row:
        text += (f"; val loss {row['val_loss']:.4f} top-1 {100 * row['val_top1']:.1f} %, "
                 f"within one class {100 * row['val_within1']:.1f} %, |error| "
                 f"{row['val_mae_deg']:.1f} deg")
    if row.get("val_target_speed_mae_mps") is not None:
        text += f"; target speed |error| {row['val_target_speed_mae_mps']:.2f} m/s"
        if row.get("val_yield_mae_mps") is not None:
            text += (f" ({row['val_yield_mae_mps']:.2f} m/s where the expert yields, "
                     f"{100 * row['val_yield_recall']:.0f} % of those under "
                     f"{YIELD_LABEL_MPS:g} m/s)")
    return text + f" ({row['images_per_s']:.0f} images/s)"


def _data_provenance(data: Sequence[str | os.PathLike[str]], cfg: TrainConfig,
                     ck: dict[str, Any] | None) -> dict[str, Any]:
    """What the run's checkpoints record of their training data (see the module
    docstring); a resumed run keeps what its checkpoint recorded."""
    stored = checkpoint_provenance(ck) if ck is not None else None
    if stored is not None:
        return stored
    own = []
    for path in data:
        with open_dataset(path) as ds:
            own.append(dataset_provenance(ds))
    init = cfg.train.init_from
    if not init:
        return merge_provenance(own)
    inherited = checkpoint_provenance(load_checkpoint(init))
    if inherited is not None:
        check_provenance(inherited, file=str(init), error=CheckpointError)
    return merge_provenance(own, [inherited], [str(init)])


def _init_weights(model: torch.nn.Module, path: str) -> None:
    """Start from a checkpoint's weights (fine-tuning, e.g. after a DAgger round)."""
    ck = load_checkpoint(path)
    refuse_ensemble(ck, str(path), "train.init_from")
    try:
        model.load_state_dict(ck["model"])
    except RuntimeError as exc:
        raise CheckpointError(f"train.init_from: its weights do not fit this network: "
                              f"{str(exc).splitlines()[0]}", file=path, key="model") from None


def _resume_state(last: Path) -> dict[str, Any]:
    if not last.exists():
        raise CheckpointError("--resume: no checkpoint to resume from", file=str(last))
    ck = load_checkpoint(last)
    refuse_ensemble(ck, str(last), "--resume")
    for key in ("optimizer", "scheduler", "epoch"):
        if key not in ck:
            raise CheckpointError("missing (not a resumable checkpoint)", file=str(last),
                                  key=key)
    for key in ("optimizer", "scheduler"):
        if not isinstance(ck[key], dict):
            raise CheckpointError(f"must be a mapping, got {type(ck[key]).__name__}",
                                  file=str(last), key=key)
    if type(ck["epoch"]) is not int or ck["epoch"] < 0:
        raise CheckpointError(f"must be a count of epochs, got {ck['epoch']!r:.40}",
                              file=str(last), key="epoch")
    return ck


def _check_same_data(out: Path, data: Sequence[str | os.PathLike[str]]) -> None:
    """Refuse to resume a run on other data than it was started with (its
    ``data_report.json`` names the datasets and a digest of their episodes)."""
    report = out / "data_report.json"
    try:
        stored = json.loads(report.read_text(encoding="utf-8"))["sources"]
        was = [(s["path"], s.get("episodes_sha256"), s["frames"]) for s in stored]
    except (OSError, ValueError, KeyError, TypeError):
        log.warning("%s: unreadable; cannot check that --data is what the run was "
                    "started with", report)
        return
    now = [(s["path"], s["episodes_sha256"], s["frames"]) for s in describe_sources(data)]
    same = len(was) == len(now) and all(
        (a[1] == b[1]) if a[1] else (a[2] == b[2] and Path(a[0]).name == Path(b[0]).name)
        for a, b in zip(was, now, strict=False))
    if not same:
        def names(items: list[tuple[str, Any, int]]) -> str:
            return ", ".join(f"{p} ({n} frames)" for p, _, n in items)
        raise DatasetError(f"--resume: the run in {out} was started with {names(was)}, "
                           f"not with {names(now)}; resume with the same --data",
                           key="--data")


class _Distributed:
    """torchrun's process group, or a stand-in for a single process."""

    def __init__(self, rank: int, world: int, device: torch.device, active: bool):
        self.rank, self.world, self.device, self.active = rank, world, device, active

    @classmethod
    def start(cls) -> _Distributed:
        world = int(os.environ.get("WORLD_SIZE", "1"))
        if world <= 1:
            return cls(0, 1, torch.device("cpu"), False)
        local = int(os.environ.get("LOCAL_RANK", "0"))
        use_cuda = torch.cuda.is_available()
        if not td.is_initialized():
            td.init_process_group("nccl" if use_cuda else "gloo")
        device = torch.device(f"cuda:{local}") if use_cuda else torch.device("cpu")
        if use_cuda:
            torch.cuda.set_device(device)
        return cls(td.get_rank(), td.get_world_size(), device, True)

    def wrap(self, model: torch.nn.Module, *, find_unused: bool) -> torch.nn.Module:
        if not self.active:
            return model
        ids = [self.device.index] if self.device.type == "cuda" else None
        return DistributedDataParallel(model, device_ids=ids,
                                       find_unused_parameters=find_unused)

    def barrier(self) -> None:
        if self.active:
            td.barrier()

    def stop(self) -> None:
        if self.active:
            td.destroy_process_group()
