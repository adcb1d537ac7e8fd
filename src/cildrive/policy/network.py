"""The branched network: a timm image backbone and one steering head per driving purpose.

The paper's policy ``F_d`` is one function per purpose ``d``, each an InceptionResNetV2
on the image, 50 % dropout and a fully connected layer to ``n`` steering classes (with a
softmax, applied in the loss and at decoding). :class:`BranchedPolicy` offers both readings
of "subdivided by d" (:class:`~cildrive.training.config.Branching`):

* ``heads``: one shared backbone and one dropout + linear head per purpose (the branched
  network of Codevilla et al.);
* ``networks``: four separate backbone + head networks.

Either way a sample's output, and so its loss and gradient, comes from its own branch
only. The branch of each purpose is explicit (:data:`BRANCH_OF_PURPOSE`) and stored in
every checkpoint. Images enter as uint8-valued tensors (B, 3, H, W) already resized to the
config's input size (:func:`cildrive.policy.preprocess.resize_images`); the network
normalises them itself, so an exported model takes the same input.

Optional CILRS extras (off in the paper's config): ``speed_input`` feeds the measured
speed into each head; ``speed_head`` predicts the speed from the image features.
``target_speed`` gives every branch a second output beside its steering classes: the
speed the car should drive at [m/s] (a 64-unit regression head on the branch's dropped-out
features), trained from the expert's ``target_speed_label_mps``, so a policy can slow down
and stop for moving agents instead of driving at the paper's fixed rule.
"""

from __future__ import annotations

import importlib
import logging
from functools import cache
from pathlib import Path
from typing import Any, cast

import torch
from safetensors.torch import load_file
from torch import nn

from cildrive.core.errors import CheckpointError, ConfigError
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.policy.config import Branching, ModelConfig
from cildrive.policy.convnet import IMAGENET_MEAN, IMAGENET_STD, WIDTHS, build_convnet

log = logging.getLogger(__name__)

# purpose name -> branch index; the network has one branch per entry
BRANCH_OF_PURPOSE: dict[str, int] = {name: i for i, name in enumerate(PURPOSE_ORDER)}
NUM_BRANCHES = len(BRANCH_OF_PURPOSE)
SPEED_SCALE_MPS = 5.0  # speeds are divided by this before entering the network


@cache
def _timm() -> Any:
    """timm, imported on first use: with torchvision and torch._dynamo it takes about 4 s,
    which every command that only runs cildrive's own ConvNets (collection, evaluation, the
    ``cpu`` and ``generalist`` configs) and every worker process would pay for nothing."""
    importlib.import_module("timm.data")
    return importlib.import_module("timm")


def create_backbone(cfg: ModelConfig) -> nn.Module:
    """A timm backbone without its classifier, built offline (no weights downloaded), or
    one of cildrive's small ConvNets (:mod:`cildrive.policy.convnet`)."""
    if cfg.backbone in WIDTHS:
        model: nn.Module = build_convnet(cfg.backbone, cfg.input_height, cfg.input_width)
        if cfg.pretrained_path:
            _load_backbone_weights(model, Path(cfg.pretrained_path))
        return model
    try:
        model = _timm().create_model(cfg.backbone, pretrained=False, num_classes=0)
    except RuntimeError as exc:  # timm's "Unknown model"
        raise ConfigError(f"model.backbone: {exc}") from None
    if cfg.pretrained_path:
        _load_backbone_weights(model, Path(cfg.pretrained_path))
    return model


def _load_backbone_weights(model: nn.Module, path: Path) -> None:
    if not path.is_file():
        raise ConfigError(f"model.pretrained_path: {path}: no such file")
    state: Any  # a file's contents: checked below
    try:
        if path.suffix == ".safetensors":
            state = load_file(str(path))
        else:
            state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch and safetensors raise many kinds
        raise CheckpointError(f"cannot read backbone weights: {exc}", file=str(path)) from None
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise CheckpointError("not a state dict of tensors", file=str(path))
    own = model.state_dict()
    usable = {k: v for k, v in state.items() if k in own and own[k].shape == v.shape}
    if not usable:
        raise CheckpointError("no tensor matches the backbone's names and shapes",
                              file=str(path))
    model.load_state_dict(usable, strict=False)
    log.info("loaded %d of %d backbone tensors from %s", len(usable), len(own), path)


class Head(nn.Module):
    """Dropout, then a linear layer to the steering classes (logits); with ``target_speed``
    also a small regression head to the branch's target speed."""

    speed: nn.Module | None
    target: nn.Module | None

    def __init__(self, features: int, num_classes: int, dropout: float, speed_input: bool,
                 target_speed: bool = False):
        super().__init__()
        self.speed = nn.Sequential(nn.Linear(1, 64), nn.ReLU()) if speed_input else None
        self.dropout = nn.Dropout(dropout)
        width = features + (64 if speed_input else 0)
        self.fc = nn.Linear(width, num_classes)
        self.target = (nn.Sequential(nn.Linear(width, 64), nn.ReLU(), nn.Linear(64, 1))
                       if target_speed else None)

    def outputs(self, feats: torch.Tensor, speed: torch.Tensor | None
                ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(logits (B, n), target speed (B,) [m/s] or None without a target head)."""
        if self.speed is not None:
            assert speed is not None, "speed_input needs the speed"
            feats = torch.cat([feats, self.speed(speed[:, None] / SPEED_SCALE_MPS)], dim=1)
        x = self.dropout(feats)
        target = self.target(x)[:, 0] * SPEED_SCALE_MPS if self.target is not None else None
        return self.fc(x), target

    def forward(self, feats: torch.Tensor, speed: torch.Tensor | None) -> torch.Tensor:
        return self.outputs(feats, speed)[0]


class _Network(nn.Module):
    """One backbone with its heads (four in ``heads`` mode, one in ``networks`` mode)."""

    backbone: nn.Module
    heads: nn.ModuleList
    speed_head: nn.Module | None

    def __init__(self, cfg: ModelConfig, heads: int):
        super().__init__()
        self.backbone = create_backbone(cfg)
        dummy = torch.zeros(1, 3, cfg.input_height, cfg.input_width)
        with torch.no_grad():
            self.backbone.eval()
            features = int(self.backbone(dummy).shape[-1])
            self.backbone.train()
        self.heads = nn.ModuleList(Head(features, cfg.num_classes, cfg.dropout,
                                        cfg.speed_input, cfg.target_speed)
                                   for _ in range(heads))
        self.speed_head = (nn.Sequential(nn.Linear(features, 64), nn.ReLU(), nn.Linear(64, 1))
                           if cfg.speed_head else None)

    @property
    def head_list(self) -> list[Head]:
        """The heads, typed (nn.ModuleList items are untyped)."""
        return cast("list[Head]", list(self.heads))


class BranchedPolicy(nn.Module):
    """Image (uint8-valued, B x 3 x H x W) and branch index -> steering-class logits."""

    mean: torch.Tensor  # (1, 3, 1, 1) buffers: the backbone's normalisation, 0..255 scale
    std: torch.Tensor

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        n = 1 if cfg.branching == Branching.NETWORKS else NUM_BRANCHES
        count = NUM_BRANCHES if cfg.branching == Branching.NETWORKS else 1
        self.nets = nn.ModuleList(_Network(cfg, n) for _ in range(count))
        if cfg.backbone in WIDTHS:  # cildrive's ConvNets: ImageNet's statistics, as timm's
            mean_std = IMAGENET_MEAN, IMAGENET_STD  # default for a model without a config
        else:
            data_cfg = _timm().data.resolve_data_config({}, model=self.networks[0].backbone)
            mean_std = data_cfg["mean"], data_cfg["std"]
        mean = torch.tensor(mean_std[0], dtype=torch.float32).view(1, 3, 1, 1) * 255.0
        std = torch.tensor(mean_std[1], dtype=torch.float32).view(1, 3, 1, 1) * 255.0
        self.register_buffer("mean", mean, persistent=False)
        self.register_buffer("std", std, persistent=False)

    @property
    def networks(self) -> list[_Network]:
        """The backbone-and-heads networks: one in ``heads`` mode, one per branch otherwise."""
        return cast("list[_Network]", list(self.nets))  # nn.ModuleList items are untyped

    def normalize(self, image: torch.Tensor) -> torch.Tensor:
        return (image.float() - self.mean) / self.std

    def forward(self, image: torch.Tensor, branch: torch.Tensor,
                speed: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """``logits`` (B, n) of each sample's own branch; ``speed`` (B,) with a speed head;
        ``target_speed`` (B,) [m/s] of each sample's own branch with a target-speed head.

        ``branch`` (B,) int64 holds branch indices (:data:`BRANCH_OF_PURPOSE`).
        """
        x = self.normalize(image)
        if self.cfg.branching == Branching.HEADS:
            net = self.networks[0]
            feats = net.backbone(x)
            outs = [h.outputs(feats, speed) for h in net.head_list]
            out = torch.stack([o[0] for o in outs], dim=1)  # (B, 4, n)
            logits = out.gather(1, branch.view(-1, 1, 1).expand(-1, 1, out.shape[-1]))[:, 0]
            result = {"logits": logits}
            if self.cfg.target_speed:
                targets = torch.stack([cast("torch.Tensor", o[1]) for o in outs], dim=1)
                result["target_speed"] = targets.gather(1, branch.view(-1, 1))[:, 0]
            if net.speed_head is not None:
                result["speed"] = net.speed_head(feats)[:, 0] * SPEED_SCALE_MPS
            return result
        return self._forward_networks(x, branch, speed)

    def _forward_networks(self, x: torch.Tensor, branch: torch.Tensor,
                          speed: torch.Tensor | None) -> dict[str, torch.Tensor]:
        # Each network sees only its own samples: four backbones cost no more than one.
        logits = x.new_zeros((x.shape[0], self.cfg.num_classes))
        pred_speed = x.new_zeros((x.shape[0],)) if self.cfg.speed_head else None
        target = x.new_zeros((x.shape[0],)) if self.cfg.target_speed else None
        for b, net in enumerate(self.networks):
            idx = torch.nonzero(branch == b, as_tuple=True)[0]
            if idx.numel() == 0:
                continue
            feats = net.backbone(x[idx])
            sp = speed[idx] if speed is not None else None
            lg, tg = net.head_list[0].outputs(feats, sp)
            logits = logits.index_put((idx,), lg.to(logits.dtype))
            if target is not None and tg is not None:
                target = target.index_put((idx,), tg.to(target.dtype))
            if pred_speed is not None and net.speed_head is not None:
                pred_speed = pred_speed.index_put(
                    (idx,), (net.speed_head(feats)[:, 0] * SPEED_SCALE_MPS).to(x.dtype))
        result = {"logits": logits}
        if pred_speed is not None:
            result["speed"] = pred_speed
        if target is not None:
            result["target_speed"] = target
        return result

    def forward_all(self, image: torch.Tensor,
                    speed: torch.Tensor | None = None) -> torch.Tensor:
        """Logits of every branch (B, 4, n): for export, where shapes must not depend on data."""
        return self.forward_all_outputs(image, speed)[0]

    def forward_all_outputs(self, image: torch.Tensor, speed: torch.Tensor | None = None
                            ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Logits (B, 4, n) and, with a target-speed head, target speeds (B, 4) [m/s] of
        every branch."""
        x = self.normalize(image)
        if self.cfg.branching == Branching.HEADS:
            net = self.networks[0]
            feats = net.backbone(x)
            outs = [h.outputs(feats, speed) for h in net.head_list]
        else:
            outs = [net.head_list[0].outputs(net.backbone(x), speed) for net in self.networks]
        logits = torch.stack([o[0] for o in outs], dim=1)
        if not self.cfg.target_speed:
            return logits, None
        return logits, torch.stack([cast("torch.Tensor", o[1]) for o in outs], dim=1)

    def branch_parameters(self, branch: int) -> list[nn.Parameter]:
        """The parameters that belong to branch ``branch`` alone (its head, its network)."""
        if self.cfg.branching == Branching.HEADS:
            return list(self.networks[0].heads[branch].parameters())
        return list(self.nets[branch].parameters())
