"""docs/dataset.md: one ``Dataset`` instance can feed a torch ``DataLoader`` with workers."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader
from torch.utils.data import Dataset as TorchDataset

from cildrive.data.reader import Dataset, open_dataset


class _Frames(TorchDataset):  # type: ignore[type-arg]
    def __init__(self, ds: Dataset) -> None:
        self.ds = ds

    def __len__(self) -> int:
        return int(self.ds.num_frames)

    def __getitem__(self, i: int) -> tuple[np.ndarray, int, int]:
        return self.ds.images([i])[0], int(self.ds.field("purpose")[i]), os.getpid()


def test_a_dataset_feeds_a_dataloader_with_two_worker_processes(tiny_dataset: Path) -> None:
    with open_dataset(tiny_dataset) as ds:
        want_images = ds.images(list(range(ds.num_frames)))
        want_purpose = ds.field("purpose")
        loader = DataLoader(_Frames(ds), batch_size=16, num_workers=2, shuffle=False,
                            multiprocessing_context="fork")
        images, purposes, pids = [], [], set()
        for img, purpose, pid in loader:
            images.append(img.numpy())
            purposes.append(purpose.numpy())
            pids.update(int(p) for p in pid)
    assert len(pids) == 2  # both workers read
    np.testing.assert_array_equal(np.concatenate(images), want_images)
    np.testing.assert_array_equal(np.concatenate(purposes), want_purpose)
    assert torch.utils.data.get_worker_info() is None
