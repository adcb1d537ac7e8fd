"""Small convolutional backbones for CPU training: ``cil_cnn_s``, ``cil_cnn_m``, ``cil_cnn_l``.

timm's image models end in global average pooling, which keeps *what* the image shows
and mostly loses *where*; for steering, where the road's edges and an obstacle lie in the
image is the signal. These backbones (in the manner of NVIDIA's PilotNet, Bojarski et al.
2016) keep the layout: five 3 x 3 convolutions with batch norm and ReLU (four of stride 2),
the feature map flattened, and one fully connected layer of :data:`EMBEDDING` features.
They train 2 to 5 times faster than timm's smallest models at the ``cpu`` config's input
sizes on this CPU; docs/generalization.md has the measurements that chose them.

The flattened size depends on the input size, so a backbone is built for one
``(height, width)``; :func:`build_convnet` takes it from the model config.
"""

from __future__ import annotations

import torch
from torch import nn

EMBEDDING = 256  # features out of the backbone, into the heads
# the input normalisation: ImageNet's channel statistics on the 0..1 scale, which timm
# gives a model without a data config of its own (tests/policy check they stay equal)
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
# channels of the five convolutions, by name
WIDTHS: dict[str, tuple[int, int, int, int, int]] = {
    "cil_cnn_s": (16, 24, 32, 48, 48),
    "cil_cnn_m": (24, 32, 48, 64, 64),
    "cil_cnn_l": (32, 48, 64, 96, 96),
}
STRIDES = (2, 2, 2, 2, 1)


class ConvNet(nn.Module):
    """(B, 3, H, W) normalised image -> (B, EMBEDDING) features."""

    def __init__(self, widths: tuple[int, ...], height: int, width: int):
        super().__init__()
        layers: list[nn.Module] = []
        channels = 3
        for out, stride in zip(widths, STRIDES, strict=True):
            layers += [nn.Conv2d(channels, out, 3, stride, 1, bias=False), nn.BatchNorm2d(out),
                       nn.ReLU(inplace=True)]
            channels = out
        self.features = nn.Sequential(*layers)
        with torch.no_grad():
            flat = int(self.features(torch.zeros(1, 3, height, width)).numel())
        self.embed = nn.Sequential(nn.Flatten(), nn.Linear(flat, EMBEDDING), nn.ReLU(inplace=True))
        self.num_features = EMBEDDING

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.embed(self.features(x))


def build_convnet(name: str, height: int, width: int) -> ConvNet:
    """The backbone ``name`` (a key of :data:`WIDTHS`) for ``height x width`` inputs."""
    return ConvNet(WIDTHS[name], height, width)
