"""The one image preprocessing, shared by training, the runtime driver and export.

Camera images (N, H, W, 3) uint8 become (N, 3, h, w) uint8 at the network's input size by
an antialiased bilinear resize, rounded back to uint8. Training stores its images this way
and the runtime resizes every frame with the same function, so both see identical pixels.
Normalisation happens inside the network (:class:`~cildrive.policy.network.BranchedPolicy`).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def resize_images(images: np.ndarray | torch.Tensor, height: int, width: int) -> torch.Tensor:
    """(N, H, W, 3) uint8 -> (N, 3, height, width) uint8 tensor (a copy)."""
    x = torch.as_tensor(np.ascontiguousarray(images) if isinstance(images, np.ndarray)
                        else images)
    if x.ndim != 4 or x.shape[-1] != 3 or x.dtype != torch.uint8:
        raise ValueError(f"need (N, H, W, 3) uint8 images, got {tuple(x.shape)} {x.dtype}")
    x = x.permute(0, 3, 1, 2)
    if x.shape[2] == height and x.shape[3] == width:
        return x.contiguous()
    y = F.interpolate(x.float(), size=(height, width), mode="bilinear", antialias=True,
                      align_corners=False)
    return y.round_().clamp_(0, 255).to(torch.uint8).contiguous()
