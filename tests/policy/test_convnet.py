"""cildrive's small ConvNet backbones: they keep where things are, train, and export."""

from __future__ import annotations

import pytest
import torch

from cildrive.policy.config import ModelConfig
from cildrive.policy.convnet import EMBEDDING, WIDTHS, build_convnet
from cildrive.policy.network import BranchedPolicy


@pytest.mark.parametrize("name", sorted(WIDTHS))
def test_each_convnet_builds_for_its_input_size(name: str) -> None:
    net = build_convnet(name, 48, 144).eval()
    with torch.no_grad():
        assert net(torch.zeros(3, 3, 48, 144)).shape == (3, EMBEDDING)
    convs = [m for m in net.features if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == list(WIDTHS[name])


def test_the_features_depend_on_where_a_bright_patch_lies() -> None:
    """A global-average-pooled backbone (timm's) answers nearly alike to a patch on the left
    or on the right of an image; the flattened map must not."""
    torch.manual_seed(0)
    net = build_convnet("cil_cnn_s", 48, 144).eval()
    left, right = torch.zeros(1, 3, 48, 144), torch.zeros(1, 3, 48, 144)
    left[..., 20:30, 10:30] = 1.0
    right[..., 20:30, 114:134] = 1.0
    with torch.no_grad():
        a, b = net(left), net(right)
    assert (a - b).abs().max() > 0.05 * a.abs().max()


def test_a_branched_policy_on_a_convnet_learns_a_toy_rule() -> None:
    """Left half bright -> class 3, right half bright -> class 20: 60 steps of Adam
    separate them, which a backbone that lost the layout could not."""
    torch.manual_seed(0)
    model = BranchedPolicy(ModelConfig(backbone="cil_cnn_s", input_height=32, input_width=96,
                                       dropout=0.0))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    x = torch.full((32, 3, 32, 96), 40.0)
    side = torch.arange(32) % 2
    x[side == 0, :, :, :48] = 220.0
    x[side == 1, :, :, 48:] = 220.0
    y = torch.where(side == 0, 3, 20)
    branch = torch.zeros(32, dtype=torch.int64)
    for _ in range(60):
        loss = torch.nn.functional.cross_entropy(model(x, branch)["logits"], y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        assert torch.equal(model(x, branch)["logits"].argmax(-1), y)


@pytest.mark.slow  # a fresh process imports torch
def test_a_convnet_policy_normalises_as_timm_would_and_needs_no_timm() -> None:
    """The ConvNets' mean and std are what timm resolves for a model without a data config,
    and a fresh process builds one, and loads the collection and evaluation code, without
    importing timm (whose import, with torchvision's, costs seconds per process)."""
    import subprocess
    import sys

    import timm.data

    from cildrive.policy.convnet import IMAGENET_MEAN, IMAGENET_STD

    net = build_convnet("cil_cnn_s", 48, 144)
    data_cfg = timm.data.resolve_data_config({}, model=net)
    assert (IMAGENET_MEAN, IMAGENET_STD) == (tuple(data_cfg["mean"]), tuple(data_cfg["std"]))
    policy = BranchedPolicy(ModelConfig(backbone="cil_cnn_s", input_height=48,
                                        input_width=144))
    assert torch.equal(policy.mean.flatten(), torch.tensor(data_cfg["mean"]) * 255.0)
    assert torch.equal(policy.std.flatten(), torch.tensor(data_cfg["std"]) * 255.0)
    code = ("import sys; import cildrive.rollout.collect, cildrive.rollout.evaluate; "
            "from cildrive.policy.config import ModelConfig; "
            "from cildrive.policy.network import BranchedPolicy; "
            "BranchedPolicy(ModelConfig(backbone='cil_cnn_s', input_height=48, "
            "input_width=144)); print(sorted(m for m in sys.modules if m.startswith(("
            "'timm', 'torchvision'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
