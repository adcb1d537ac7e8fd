"""Steering classes: encoding then decoding against the closed form of equal-width bins."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cildrive.core.errors import ConfigError
from cildrive.policy.bins import SteeringBins
from cildrive.training.config import Decode

PAPER = SteeringBins()  # 30 classes over +-540 degrees


def one_hot_logits(k: np.ndarray, n: int, peak: float = 50.0) -> torch.Tensor:
    logits = torch.zeros(len(k), n)
    logits[torch.arange(len(k)), torch.as_tensor(k)] = peak
    return logits


def test_the_papers_classes_are_36_degrees_with_none_centred_on_zero() -> None:
    assert PAPER.width_deg == 36.0
    c = PAPER.centers_deg
    assert c.shape == (30,)
    assert c[0] == -522.0 and c[-1] == 522.0
    np.testing.assert_allclose(np.diff(c), 36.0)
    assert np.min(np.abs(c)) == 18.0  # 30 is even: the two middle classes straddle zero
    assert PAPER.to_dict() == {"num_classes": 30, "max_steer_wheel_deg": 540.0,
                               "width_deg": 36.0}


@pytest.mark.parametrize("bins", [PAPER, SteeringBins(num_classes=7, max_steer_wheel_deg=90)])
def test_centres_round_trip_through_both_decodings(bins: SteeringBins) -> None:
    k = bins.encode(bins.centers_deg)
    assert k.dtype == np.int64
    np.testing.assert_array_equal(k, np.arange(bins.num_classes))
    logits = one_hot_logits(k, bins.num_classes)
    for mode in Decode:
        decoded = bins.decode(logits, mode).numpy()
        assert decoded.dtype == np.float32
        np.testing.assert_allclose(decoded, bins.centers_deg, atol=1e-3)


def test_class_edges_belong_to_the_class_above_and_the_top_edge_to_the_last() -> None:
    edges = -540.0 + 36.0 * np.arange(31)
    np.testing.assert_array_equal(PAPER.encode(edges[:-1]), np.arange(30))
    np.testing.assert_array_equal(PAPER.encode(edges[1:-1] - 1e-6), np.arange(29))
    assert PAPER.encode(540.0) == 29
    assert PAPER.encode(0.0) == 15 and PAPER.encode(-1e-9) == 14


def test_angles_beyond_the_range_clip_to_the_end_classes() -> None:
    got = PAPER.encode(np.array([-1e6, -541.0, 541.0, 1e6]))
    np.testing.assert_array_equal(got, [0, 0, 29, 29])
    assert PAPER.encode(np.zeros((2, 3))).shape == (2, 3)  # shape kept


def test_argmax_and_expectation_decode_differ_where_they_should() -> None:
    n = PAPER.num_classes
    # Equal mass on the two classes either side of zero: the expectation drives straight,
    # argmax takes the first maximum (class 14, centre -18 degrees).
    logits = torch.full((1, n), -30.0)
    logits[0, 14] = logits[0, 15] = 10.0
    assert PAPER.decode(logits, Decode.ARGMAX).item() == -18.0
    assert PAPER.decode(logits, Decode.EXPECTATION).item() == pytest.approx(0.0, abs=1e-3)
    # A uniform distribution decodes to the mean of all centres: zero.
    flat = torch.zeros(3, n)
    assert PAPER.decode(flat, Decode.EXPECTATION).abs().max().item() < 1e-3
    # The expectation is the probability-weighted mean of the centres.
    gen = torch.Generator().manual_seed(0)
    logits = torch.randn(5, n, generator=gen)
    expect = torch.softmax(logits.double(), -1).numpy() @ PAPER.centers_deg
    np.testing.assert_allclose(PAPER.decode(logits, Decode.EXPECTATION).numpy(), expect,
                               atol=1e-3)
    np.testing.assert_array_equal(PAPER.decode(logits, Decode.ARGMAX).numpy(),
                                  PAPER.centers_deg[logits.argmax(-1).numpy()])


def test_encode_then_decode_is_within_half_a_class() -> None:
    angles = np.linspace(-540.0, 540.0, 2001)
    k = PAPER.encode(angles)
    decoded = PAPER.decode(one_hot_logits(k, 30), Decode.ARGMAX).numpy()
    assert np.max(np.abs(decoded - angles)) <= 18.0 + 1e-3


@pytest.mark.parametrize("kwargs", [{"num_classes": 1}, {"max_steer_wheel_deg": 0.0}])
def test_bad_bins_are_config_errors(kwargs: dict) -> None:  # type: ignore[type-arg]
    with pytest.raises(ConfigError, match="model\\."):
        SteeringBins(**kwargs)
