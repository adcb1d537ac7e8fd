"""Training frames in memory: images resized once to the network's input, labels beside.

:func:`load_frames` reads one or more recorded datasets (:mod:`cildrive.data.reader`),
resizes every image with the runtime's own
:func:`~cildrive.policy.preprocess.resize_images` and keeps them as one uint8 tensor,
with the purpose, steering label, speed and a global episode number per frame.
:func:`split_episodes` holds out whole episodes for validation (never single frames, whose
neighbours 100 ms apart would leak into training).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from cildrive.core.errors import DatasetError
from cildrive.data.provenance import episodes_digest
from cildrive.data.reader import Dataset, open_dataset
from cildrive.policy.config import Resize
from cildrive.policy.preprocess import resize_images

CHUNK_FRAMES = 512  # images read and resized at a time


@dataclass
class FrameTable:
    """Every frame of the given datasets, in file order."""

    images: torch.Tensor  # (N, 3, h, w) uint8, at the network's input size, channels-last
    purpose: np.ndarray  # (N,) int64 DrivingPurpose values
    steer_wheel_deg: np.ndarray  # (N,) float32, the expert's clean label
    speed_mps: np.ndarray  # (N,) float32
    episode: np.ndarray  # (N,) int64, numbered across files from 0
    camera_hw: tuple[int, int]  # the recorded camera size
    target_speed_mps: np.ndarray | None = None  # (N,) float32, the expert's, if asked for
    # (N,) float32: seconds from the frame to its episode's crash (inf where the episode
    # did not end in a crash); data.crash_weight draws the last seconds before one more often
    to_crash_s: np.ndarray | None = None
    sources: list[dict[str, Any]] = field(default_factory=list)  # per file: path, counts

    def __len__(self) -> int:
        return int(self.purpose.shape[0])

    @property
    def num_episodes(self) -> int:
        return int(self.episode.max()) + 1 if len(self) else 0


def load_frames(paths: Sequence[str | os.PathLike[str]], input_hw: tuple[int, int], *,
                max_memory_gb: float = 16.0, progress: bool = True,
                target_speed: bool = False, resize: Resize | str = Resize.UINT8
                ) -> FrameTable:
    """Load and resize (by ``resize``, the model's) every committed frame of ``paths``
    (see the module docstring); ``target_speed`` also loads the expert's target-speed
    labels (a file without them is refused, naming it)."""
    datasets = _open_distinct(paths)
    try:
        if target_speed:
            for d in datasets:  # before any image is read
                d.require("target_speed_label_mps")
        return _load(datasets, input_hw, max_memory_gb, progress, target_speed, Resize(resize))
    finally:
        for d in datasets:
            d.close()


def _open_distinct(paths: Sequence[str | os.PathLike[str]]) -> list[Dataset]:
    """The datasets of ``paths``, each file once (the same episodes must not land in both
    the training and the validation split)."""
    if not paths:
        raise DatasetError("no dataset given", key="--data")
    seen: dict[tuple[int, int], str] = {}
    for p in paths:
        try:
            st = os.stat(p)
        except OSError:
            continue  # open_dataset says what is wrong with it
        if (st.st_dev, st.st_ino) in seen:
            raise DatasetError(f"given twice to --data (also as {seen[st.st_dev, st.st_ino]})",
                               file=str(p), key="--data")
        seen[st.st_dev, st.st_ino] = str(p)
    datasets: list[Dataset] = []
    try:
        for p in paths:
            datasets.append(open_dataset(p))
    except BaseException:
        for d in datasets:
            d.close()
        raise
    return datasets


def source_of(d: Dataset) -> dict[str, Any]:
    """What identifies one dataset of a run (``data_report.json``'s ``sources``)."""
    return {"path": str(d.path), "frames": d.num_frames, "episodes": d.num_episodes,
            "scenes": d.scene_names,
            "episodes_sha256": episodes_digest(d)}


def describe_sources(paths: Sequence[str | os.PathLike[str]]) -> list[dict[str, Any]]:
    """:func:`source_of` each dataset, without loading frames (to check a resumed run)."""
    datasets = _open_distinct(paths)
    try:
        return [source_of(d) for d in datasets]
    finally:
        for d in datasets:
            d.close()


def _load(datasets: list[Dataset], input_hw: tuple[int, int], max_memory_gb: float,
          progress: bool, target_speed: bool, resize: Resize) -> FrameTable:
    total = sum(d.num_frames for d in datasets)
    h, w = input_hw
    need_gb = total * 3 * h * w / 1e9
    if need_gb > max_memory_gb:
        raise DatasetError(f"{total} frames at {h} x {w} need {need_gb:.1f} GB in memory, "
                           f"over data.max_memory_gb = {max_memory_gb}", key="--data")
    shapes = {tuple(d.image_shape) for d in datasets if d.num_frames}
    if len(shapes) > 1:
        raise DatasetError(f"the datasets' camera images differ in size: {sorted(shapes)}",
                           key="frames/image")
    empty = [str(d.path) for d in datasets if d.num_frames == 0]
    if empty:
        raise DatasetError("no committed frames", file=empty[0], key="episodes")
    # channels-last, as resize_images gives them and the network takes them: the chunks
    # below and every batch drawn from the table are then plain copies
    images = torch.empty((total, 3, h, w), dtype=torch.uint8, memory_format=torch.channels_last)
    cols: dict[str, list[np.ndarray]] = {"purpose": [], "steer": [], "speed": [], "ep": [],
                                         "target": [], "to_crash": []}
    sources, at, ep_base = [], 0, 0
    with tqdm(total=total, desc="loading frames", unit="frame", disable=not progress) as bar:
        for d in datasets:
            # the labels first: the reader checks their values before any image is resized
            cols["purpose"].append(d.field("purpose").astype(np.int64))
            cols["steer"].append(d.field("steer_label_wheel_deg").astype(np.float32))
            cols["speed"].append(d.field("speed_mps").astype(np.float32))
            episode = d.field("episode_index").astype(np.int64)
            cols["ep"].append(episode + ep_base)
            cols["to_crash"].append(seconds_to_crash(episode, d.field("time_s"),
                                                     d.field("crashed")))
            if target_speed:
                cols["target"].append(d.field("target_speed_label_mps").astype(np.float32))
            for start in range(0, d.num_frames, CHUNK_FRAMES):
                stop = min(start + CHUNK_FRAMES, d.num_frames)
                images[at + start:at + stop] = resize_images(d.images(slice(start, stop)), h, w,
                                                                 resize)
                bar.update(stop - start)
            sources.append(source_of(d))
            at += d.num_frames
            ep_base += d.num_episodes
    camera = next(iter(shapes))
    return FrameTable(images=images, purpose=np.concatenate(cols["purpose"]),
                      steer_wheel_deg=np.concatenate(cols["steer"]),
                      speed_mps=np.concatenate(cols["speed"]),
                      episode=np.concatenate(cols["ep"]), camera_hw=(camera[0], camera[1]),
                      target_speed_mps=np.concatenate(cols["target"]) if target_speed
                      else None, sources=sources,
                      to_crash_s=np.concatenate(cols["to_crash"]))


def seconds_to_crash(episode: np.ndarray, time_s: np.ndarray, crashed: np.ndarray
                     ) -> np.ndarray:
    """Per frame, the seconds from it to the crash that ended its episode (the frame whose
    ``crashed`` flag is set), inf in an episode without one. Frames of an episode need
    not be contiguous or sorted."""
    episode = np.asarray(episode, dtype=np.int64)
    if episode.size == 0:
        return np.zeros(0, dtype=np.float32)
    crash_time = np.full(int(episode.max()) + 1, np.inf)  # per episode; inf: no crash
    hit = np.asarray(crashed) != 0
    crash_time[episode[hit]] = time_s[hit]
    return np.maximum(crash_time[episode] - time_s, 0.0).astype(np.float32)


def split_episodes(num_episodes: int, val_fraction: float, seed: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) episode numbers: a seeded draw of whole episodes.

    With ``val_fraction > 0`` at least one episode is held out, and at least one is kept
    for training.
    """
    if num_episodes < 1:
        raise DatasetError("no episodes to train on", key="episodes")
    order = np.random.default_rng(np.random.SeedSequence([seed, 0x5917])).permutation(
        num_episodes)
    n_val = round(val_fraction * num_episodes)
    if val_fraction > 0:
        n_val = min(max(n_val, 1), num_episodes - 1)
    return np.sort(order[n_val:]), np.sort(order[:n_val])
