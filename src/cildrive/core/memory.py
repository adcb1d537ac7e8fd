"""Resident memory (RSS) of this process and its children, sampled while a job runs.

``bench collect --memory`` and ``bench eval --memory`` ask whether a long job keeps its
memory flat: RSS is sampled during the run and :func:`growth_per_1000_frames` fits a
least-squares line to the samples taken after the warm-up. A leak of ``b`` bytes per
frame shows as a slope of ``1000 b``; allocator noise averages out.

RSS is read from ``/proc/<pid>/statm`` (resident pages, the ``VmRSS`` of
``/proc/<pid>/status``) on Linux, or from psutil where
that is installed; a process's children (collection workers) are found in
``/proc/<pid>/task/<tid>/children`` (or by psutil). :func:`tree_rss_bytes` sums the
process and all its descendants. Where neither source exists, :func:`rss_source` is
None and the benches report no memory.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

try:  # optional: only where /proc is missing (not Linux)
    import psutil as _psutil_module  # type: ignore[import-untyped,unused-ignore]

    PSUTIL: Any = _psutil_module
except ImportError:
    PSUTIL = None

MIB = 1024.0 * 1024.0  # [bytes]
PROC = Path("/proc")
PAGE_BYTES = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096  # [bytes]


def rss_source() -> str | None:
    """Where RSS is read: ``"/proc"``, ``"psutil"``, or None (not measurable here)."""
    if (PROC / "self" / "statm").is_file():
        return "/proc"
    return "psutil" if PSUTIL is not None else None


def _read(path: str) -> str | None:
    try:
        with open(path, "rb") as f:
            return f.read().decode()
    except OSError:  # the process or thread ended meanwhile
        return None


def process_rss_bytes(pid: int | None = None) -> int | None:
    """Resident memory of process ``pid`` (default: this one) [bytes]; None if it is gone
    or RSS cannot be read here."""
    pid = os.getpid() if pid is None else int(pid)
    if rss_source() == "/proc":
        # statm's second field is VmRSS in pages, and far cheaper to read than status
        text = _read(f"/proc/{pid}/statm")
        return None if text is None else int(text.split()[1]) * PAGE_BYTES
    ps = PSUTIL
    if ps is None:
        return None
    try:
        return int(ps.Process(pid).memory_info().rss)
    except ps.Error:
        return None


def descendants(pid: int | None = None) -> list[int]:
    """The process ids of all children of ``pid`` (default: this one), recursively."""
    pid = os.getpid() if pid is None else int(pid)
    if rss_source() != "/proc":
        ps = PSUTIL
        if ps is None:
            return []
        try:
            return [c.pid for c in ps.Process(pid).children(recursive=True)]
        except ps.Error:
            return []
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")  # a child belongs to the thread that forked it
        except OSError:
            continue
        for tid in tasks:
            text = _read(f"/proc/{p}/task/{tid}/children")
            kids = [int(v) for v in text.split()] if text else []
            out.extend(kids)
            todo.extend(kids)
    return out


def tree_rss_bytes(pid: int | None = None) -> tuple[int, int] | None:
    """(RSS of ``pid`` and all its descendants [bytes], number of processes); None where
    RSS cannot be read."""
    own = process_rss_bytes(pid)
    if own is None:
        return None
    total, count = own, 1
    for child in descendants(pid):
        rss = process_rss_bytes(child)
        if rss is not None:
            total, count = total + rss, count + 1
    return total, count


def least_squares_slope(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray
                        ) -> float:
    """The slope of the least-squares line through the points (``x``, ``y``); 0.0 for
    fewer than two distinct ``x``."""
    xs = np.asarray(x, dtype=np.float64)
    ys = np.asarray(y, dtype=np.float64)
    if xs.shape != ys.shape or xs.ndim != 1:
        raise ValueError(f"x and y must be 1-D of one length, got {xs.shape}, {ys.shape}")
    if xs.size < 2:
        return 0.0
    dx = xs - xs.mean()
    var = float(dx @ dx)
    return 0.0 if var == 0.0 else float(dx @ (ys - ys.mean())) / var


def growth_per_1000_frames(frames: Sequence[float] | np.ndarray,
                           rss_bytes: Sequence[float] | np.ndarray) -> float:
    """RSS growth [MiB per 1,000 frames]: the least-squares slope of RSS over frames."""
    return 1000.0 * least_squares_slope(frames, rss_bytes) / MIB


def memory_report(frames: Sequence[float], rss_bytes: Sequence[float],
                  processes: Sequence[int], warmup_frames: float) -> dict[str, Any]:
    """The ``memory`` object of a bench: start, peak and end RSS [MiB] and the growth
    [MiB per 1,000 frames] fitted over the samples at or after ``warmup_frames``, and
    over each half of them apart. Of those, only samples with the most common process
    count are fitted (``processes_fitted``).

    ``frames[k]`` is how many frames were done when ``rss_bytes[k]`` (of ``processes[k]``
    processes) was sampled.
    """
    f = np.asarray(frames, dtype=np.float64)
    r = np.asarray(rss_bytes, dtype=np.float64)
    n = np.asarray(processes, dtype=np.int64)
    if not f.shape == r.shape == n.shape or f.ndim != 1:
        raise ValueError(f"frames, rss_bytes and processes must be 1-D of one length, got "
                         f"{f.shape}, {r.shape}, {n.shape}")
    if f.size == 0:
        return {"source": rss_source(), "samples": 0}
    fit = f >= warmup_frames
    if fit.sum() < 2:  # too short a run: fit what there is
        fit = np.ones_like(fit)
    # Only samples of the usual process count: not those of the tail where workers have
    # ended one by one, nor those of a short-lived child (git, for the code version)
    # that right after its fork shows its parent's pages.
    counts = np.bincount(n[fit])
    usual = fit & (n == int(np.argmax(counts)))
    if usual.sum() >= 2:
        fit = usual
    return {
        "source": rss_source(),
        "samples": int(fit.sum()),
        "frames": float(f[fit][-1] - f[fit][0]),  # the span the slope is fitted over
        "warmup_frames": float(warmup_frames),
        "start_rss_mib": float(r[fit][0] / MIB),
        "peak_rss_mib": float(r.max() / MIB),
        "end_rss_mib": float(r[-1] / MIB),
        "growth_mib_per_1000_frames": growth_per_1000_frames(f[fit], r[fit]),
        # a leak grows alike in both halves; memory still settling, in the first only
        "growth_halves_mib_per_1000_frames": [growth_per_1000_frames(f[h], r[h])
                                              for h in _halves(fit)],
        "processes": int(n.max()),
        "processes_fitted": int(n[fit][0]),
    }


def _halves(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first and the second half (by index) of the True entries of ``mask``."""
    idx = np.flatnonzero(mask)
    return idx[: idx.size // 2], idx[idx.size // 2:]


class RssSampler:
    """A daemon thread that samples :func:`tree_rss_bytes` every ``interval_s`` [s].

    For jobs whose frames this process cannot count as they happen (a collection, whose
    workers drive apart): ``samples`` holds ``(seconds since start, bytes, processes)``.
    Use as a context manager; one sample is taken at the start and one at the end.
    """

    def __init__(self, interval_s: float = 0.25):
        if not interval_s > 0:
            raise ValueError(f"interval_s must be positive, got {interval_s}")
        self.interval_s = float(interval_s)
        self.samples: list[tuple[float, int, int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="rss-sampler", daemon=True)
        self._t0 = 0.0

    def _sample(self) -> None:
        got = tree_rss_bytes()
        if got is not None:
            self.samples.append((time.perf_counter() - self._t0, got[0], got[1]))

    def _loop(self) -> None:
        while not self._stop.wait(self.interval_s):
            self._sample()

    def __enter__(self) -> RssSampler:
        self._t0 = time.perf_counter()
        self._sample()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()
