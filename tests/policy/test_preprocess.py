"""The one resize of camera frames to the network's input (training and run time alike)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from cildrive.policy.config import Resize
from cildrive.policy.preprocess import resize_images


def camera(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, 40, 120, 3), dtype=np.uint8)


@pytest.mark.parametrize("method", list(Resize))
@pytest.mark.parametrize("hw", [(20, 60), (16, 48), (13, 37), (40, 120)])
def test_an_image_resizes_alike_in_any_batch_and_at_any_thread_count(method: Resize,
                                                                      hw: tuple[int, int]
                                                                      ) -> None:
    images = camera(9)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        batch = resize_images(images, *hw, method)
        torch.set_num_threads(1)
        alone = torch.cat([resize_images(images[i:i + 1], *hw, method) for i in range(9)])
    finally:
        torch.set_num_threads(before)
    assert batch.shape == (9, 3, *hw) and batch.dtype == torch.uint8
    assert batch.is_contiguous(memory_format=torch.channels_last)
    assert torch.equal(batch, alone)


def test_the_float_method_is_the_float_filter_rounded_and_uint8_is_within_one() -> None:
    images = camera(6, seed=1)
    x = torch.from_numpy(images).permute(0, 3, 1, 2).float()
    reference = F.interpolate(x, size=(20, 60), mode="bilinear", antialias=True,
                              align_corners=False).round().clamp(0, 255).to(torch.uint8)
    on_float = resize_images(images, 20, 60, Resize.FLOAT)
    on_uint8 = resize_images(images, 20, 60, "uint8")
    assert torch.equal(on_float, reference)
    diff = (on_float.int() - on_uint8.int()).abs()
    assert int(diff.max()) == 1  # they differ, by one level at most
    assert 0.0 < float((diff > 0).float().mean()) < 0.5


def test_the_input_size_is_a_copy_and_bad_input_is_refused() -> None:
    images = camera(2)
    same = resize_images(images, 40, 120, "uint8")
    assert torch.equal(same, torch.from_numpy(images).permute(0, 3, 1, 2))
    same[0, 0, 0, 0] ^= 1
    assert not torch.equal(same, torch.from_numpy(images).permute(0, 3, 1, 2))
    with pytest.raises(ValueError, match=r"need \(N, H, W, 3\) uint8"):
        resize_images(images.astype(np.float32), 20, 60)
    with pytest.raises(ValueError, match="nearest"):
        resize_images(images, 20, 60, "nearest")
