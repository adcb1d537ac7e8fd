"""The branched network: each sample's gradient reaches its own branch only, in both
branching modes, and the paper's config builds the paper's network."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from cildrive.core.purposes import PURPOSE_ORDER, DrivingPurpose
from cildrive.policy.network import BRANCH_OF_PURPOSE, NUM_BRANCHES, BranchedPolicy
from cildrive.training.config import Branching, ModelConfig, load_config


def tiny(branching: Branching, **kw: object) -> BranchedPolicy:
    torch.manual_seed(0)
    cfg = ModelConfig(backbone="test_resnet", branching=branching, input_height=16,
                      input_width=48, dropout=0.0, **kw)  # type: ignore[arg-type]
    return BranchedPolicy(cfg)


def images(n: int, h: int = 16, w: int = 48, seed: int = 0) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (n, 3, h, w), generator=gen, dtype=torch.uint8)


def grad_norm(params: list[torch.nn.Parameter]) -> float:
    return sum(float(p.grad.abs().sum()) for p in params if p.grad is not None)


def test_branches_follow_the_explicit_purpose_order() -> None:
    assert NUM_BRANCHES == len(DrivingPurpose) == 4
    assert {BRANCH_OF_PURPOSE[p.name.lower()] for p in DrivingPurpose} == set(range(4))
    assert list(BRANCH_OF_PURPOSE) == list(PURPOSE_ORDER)


@pytest.mark.parametrize("branching", list(Branching))
def test_a_samples_gradient_reaches_only_its_own_branch(branching: Branching) -> None:
    model = tiny(branching)
    model.train()
    # A mixed batch, but the loss only of the samples of purpose LEFT: follow's and
    # right's branches ran forward and must get no gradient, straight's did not run.
    left = BRANCH_OF_PURPOSE["left"]
    branch = torch.tensor([0, left, left, 3, 0, left])
    out = model(images(6), branch)["logits"]
    assert out.shape == (6, 30)
    sel = branch == left
    F.cross_entropy(out[sel], torch.tensor([3, 20, 11])).backward()
    assert grad_norm(model.branch_parameters(left)) > 0
    for b in range(NUM_BRANCHES):
        if b == left:
            continue
        for p in model.branch_parameters(b):
            assert p.grad is None or torch.count_nonzero(p.grad) == 0, (branching, b)
    if branching == Branching.HEADS:  # the shared backbone learns from every branch
        assert grad_norm(list(model.nets[0].backbone.parameters())) > 0
        assert len(model.branch_parameters(left)) == 2  # the head's weight and bias
    else:
        assert grad_norm(list(model.nets[left].backbone.parameters())) > 0
        assert all(p.grad is None for p in model.branch_parameters(1))  # it never ran


@pytest.mark.parametrize("branching", list(Branching))
def test_forward_picks_each_samples_branch_out_of_all(branching: Branching) -> None:
    model = tiny(branching, speed_input=True).eval()
    x = images(5, seed=1)
    branch = torch.tensor([3, 0, 1, 2, 0])
    speed = torch.tensor([0.0, 1.0, 2.5, 4.0, 6.0])
    with torch.no_grad():
        picked = model(x, branch, speed)["logits"]
        every = model.forward_all(x, speed)
    assert every.shape == (5, NUM_BRANCHES, 30)
    torch.testing.assert_close(picked, every[torch.arange(5), branch], rtol=1e-5, atol=1e-5)
    # The branches differ (independently initialised heads), so the pick matters.
    assert not torch.allclose(every[:, 0], every[:, 1])


def test_speed_head_predicts_a_speed_per_sample() -> None:
    model = tiny(Branching.NETWORKS, speed_head=True).eval()
    with torch.no_grad():
        out = model(images(3), torch.tensor([0, 2, 2]))
    assert out["speed"].shape == (3,)


@pytest.mark.slow
def test_the_paper_config_builds_inception_resnet_v2_with_four_30_way_branches() -> None:
    cfg = load_config("paper")
    assert cfg.model.branching == Branching.NETWORKS  # F_d: one network per purpose
    assert (cfg.model.input_height, cfg.model.input_width) == (120, 360)
    model = BranchedPolicy(cfg.model).eval()
    assert len(model.nets) == 4
    for net in model.nets:
        assert type(net.backbone).__name__ == "InceptionResnetV2"
        (head,) = net.heads
        assert head.fc.out_features == 30 and head.fc.in_features == 1536
        assert head.dropout.p == 0.5
    with torch.no_grad():
        out = model(images(2, 120, 360), torch.tensor([0, 3]))["logits"]
    assert out.shape == (2, 30)
    assert torch.isfinite(out).all()
