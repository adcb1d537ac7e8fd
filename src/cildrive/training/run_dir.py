"""The files of a training run: checkpoints, metrics.csv, TensorBoard events, reports.

A run folder is claimed before training: one that already holds a run is refused unless
``--force`` (which replaces its checkpoints and logs) or ``--resume``. Only rank 0 of a
distributed run writes.
"""

from __future__ import annotations

import csv
import logging
import shutil
from pathlib import Path
from typing import Any

import yaml

from cildrive.core.errors import ConfigError
from cildrive.core.io import atomic_path, write_json, write_text_atomic
from cildrive.policy.checkpoint import save_checkpoint
from cildrive.training.config import TrainConfig

try:
    from torch.utils.tensorboard import SummaryWriter

    HAVE_TENSORBOARD = True
except ImportError:  # tensorboard is a dependency; tolerate its absence (no event files)
    HAVE_TENSORBOARD = False

log = logging.getLogger(__name__)

RUN_FILES = ("last.pt", "best.pt", "metrics.csv", "data_report.json", "config.yaml")


class RunFiles:
    def __init__(self, out: Path, *, rank0: bool = True):
        self.out, self.rank0 = out, rank0
        self.last, self.best = out / "last.pt", out / "best.pt"
        self.csv = out / "metrics.csv"
        self._tb: Any = None
        self._columns: list[str] | None = None
        self._new_run = self._made_folder = self._saved = False

    def check(self, *, force: bool) -> list[str]:
        """The run files already in the folder; refuses them unless ``force``. Touches
        nothing: a request is checked whole (its data too) before :meth:`claim`."""
        if not self.rank0:
            return []
        if self.out.exists() and not self.out.is_dir():
            raise ConfigError(f"--out: {self.out} exists and is not a folder")
        held = [n for n in RUN_FILES if (self.out / n).exists()]
        held += [p.name for p in self.out.glob("epoch_*.pt")] if self.out.exists() else []
        if held and not force:
            raise ConfigError(f"--out: {self.out} already holds a training run ({held[0]}); "
                              f"pass --resume to go on or --force to replace it")
        return held

    def claim(self, *, force: bool) -> None:
        """Make the folder, replacing the run in it with ``force`` (see :meth:`check`)."""
        held = self.check(force=force)
        if not self.rank0:
            return
        for name in held:
            (self.out / name).unlink()
        if force and (self.out / "tensorboard").exists():
            shutil.rmtree(self.out / "tensorboard")
        self._made_folder = not self.out.exists()
        self._new_run = True
        self.out.mkdir(parents=True, exist_ok=True)

    def abandon(self) -> None:
        """After a failed new run that saved no epoch: remove what it wrote, and the folder
        if it made it, so that no empty or half-made run is left behind."""
        if not (self.rank0 and self._new_run) or self._saved:
            return
        self.close()
        for name in RUN_FILES:
            (self.out / name).unlink(missing_ok=True)
        shutil.rmtree(self.out / "tensorboard", ignore_errors=True)
        if self._made_folder:
            try:
                self.out.rmdir()  # only if nothing else is in it
            except OSError:
                log.warning("%s: left the folder (it holds other files)", self.out)

    def write_json(self, name: str, value: Any) -> Path:
        path = self.out / name
        write_json(path, value, indent=1)
        return path

    def write_config(self, cfg: TrainConfig) -> Path:
        path = self.out / "config.yaml"
        write_text_atomic(path, yaml.safe_dump(cfg.to_dict(), sort_keys=False))
        return path

    def save_epoch(self, state: dict[str, Any], epoch: int, is_best: bool) -> None:
        save_checkpoint(self.last, state)
        self._saved = True
        weights = {k: v for k, v in state.items()
                   if k not in ("optimizer", "scheduler")}
        save_checkpoint(self.out / f"epoch_{epoch + 1:03d}.pt", weights)
        if is_best:
            save_checkpoint(self.best, state)

    def truncate_csv(self, epochs: int) -> None:
        """Drop rows after ``epochs`` (left by a run that died mid-epoch) before resuming."""
        if not (self.rank0 and self.csv.exists()):
            return
        with self.csv.open(newline="") as f:
            rows = list(csv.DictReader(f))
        keep = [r for r in rows if int(r["epoch"]) <= epochs]
        if rows:
            self._columns = list(rows[0].keys())
            self._write_rows(keep)

    def _write_rows(self, rows: list[dict[str, Any]]) -> None:
        """Rewrite the CSV (header and ``rows``) atomically; new epochs are appended."""
        assert self._columns is not None
        with atomic_path(self.csv) as tmp, tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self._columns, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)

    def log_epoch(self, row: dict[str, Any]) -> None:
        """One CSV row and TensorBoard scalars for an epoch."""
        if self._columns is None and self.csv.exists():
            with self.csv.open(newline="") as f:
                self._columns = next(csv.reader(f), None)
        if self._columns is None:
            self._columns = list(row.keys())
            self._write_rows([])
        with self.csv.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self._columns, extrasaction="ignore").writerow(row)
        tb = self._writer()
        if tb is not None:
            for key, value in row.items():
                if isinstance(value, int | float) and key != "epoch":
                    group = "train" if key.startswith("train") else (
                        "val" if key.startswith("val") else "run")
                    tb.add_scalar(f"{group}/{key}", value, int(row["epoch"]))
            tb.flush()

    def _writer(self) -> Any:
        if self._tb is None:
            if not HAVE_TENSORBOARD:
                log.warning("tensorboard is not installed: no event files written")
                self._tb = False
                return None
            self._tb = SummaryWriter(str(self.out / "tensorboard"))
        return self._tb or None

    def close(self) -> None:
        if self._tb:
            self._tb.close()
            self._tb = None
