"""The one image preprocessing, shared by training, the runtime driver and export.

Camera images (N, H, W, 3) uint8 become (N, 3, h, w) uint8 at the network's input size by
an antialiased bilinear resize (``model.resize``: torch's integer one, or the float one
rounded back to uint8 for checkpoints saved before that key). Training stores its images
this way and the runtime resizes every frame with the same function and method, so both
see identical pixels: each image's result depends neither on the batch it is in nor on
torch's thread count.
Normalisation happens inside the network (:class:`~cildrive.policy.network.BranchedPolicy`).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from cildrive.policy.config import Resize


def resize_images(images: np.ndarray | torch.Tensor, height: int, width: int,
                  method: Resize | str = Resize.FLOAT) -> torch.Tensor:
    """(N, H, W, 3) uint8 -> (N, 3, height, width) uint8 tensor (a copy), in channels-last
    memory order (the layout the runtime's network runs in).

    ``method`` (:class:`~cildrive.policy.config.Resize`): ``uint8`` is torch's integer
    antialiased bilinear resize, ``float`` the same filter in float32 rounded back to
    uint8 (a value of the two differs by at most 1). The default is ``float``, what every
    checkpoint saved before ``model.resize`` existed was trained on; callers pass their
    model's ``resize``.
    """
    method = Resize(method)
    x = torch.as_tensor(np.ascontiguousarray(images) if isinstance(images, np.ndarray)
                        else images)
    if x.ndim != 4 or x.shape[-1] != 3 or x.dtype != torch.uint8:
        raise ValueError(f"need (N, H, W, 3) uint8 images, got {tuple(x.shape)} {x.dtype}")
    x = x.permute(0, 3, 1, 2)  # a channels-last view: no copy
    if x.shape[2] == height and x.shape[3] == width:
        return x.clone(memory_format=torch.channels_last)  # (x is already in that order)
    if method is Resize.UINT8:
        y = F.interpolate(x, size=(height, width), mode="bilinear", antialias=True,
                          align_corners=False)
    else:
        y = F.interpolate(x.float(), size=(height, width), mode="bilinear", antialias=True,
                          align_corners=False).round_().clamp_(0, 255).to(torch.uint8)
    return y.contiguous(memory_format=torch.channels_last)
