"""The band model's reading of noisy probes: edge readings and the wrong-side rate (regions.band_noise)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rasec_opt.regions.band_noise import MAX_RATE, class_mixture, edge_clear, wrong_side_rate


def _readings(n_hard: int, n_edge: int, n_soft: int, sigma: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y = np.r_[np.zeros(n_hard), np.full(n_edge, 0.5), np.ones(n_soft)]
    return y + rng.normal(0.0, sigma, len(y)) if sigma > 0 else y


@settings(max_examples=40, deadline=None)
@given(st.integers(5, 40), st.integers(0, 40), st.integers(5, 40), st.floats(0.1, 10.0),
       st.lists(st.floats(-0.24, 0.24), max_size=6), st.floats(1e-12, 1e-3))
def test_noise_free_readings_are_edges_within_a_quarter_of_the_contrast(n_hard, n_edge, n_soft, c, odd, share):
    # without noise the cut is the band model's own: a quarter of the contrast either side of the
    # level (readings nearer the level than a class, so the class values stay the classes' own)
    h = 0.5 * c
    y = np.r_[_readings(n_hard, n_edge, n_soft, 0.0) * c, h + np.array(odd) * c]
    ok = edge_clear(y, h, share * c)
    t = (y - h) / c
    assert ok[np.abs(t) <= 0.24 + 1e-12].all()
    assert not ok[np.abs(t) >= 0.26 - 1e-12].any()
    assert wrong_side_rate(y, h, share * c) == 0.0


def test_told_noise_far_below_the_contrast_is_quiet_and_noise_free():
    y = np.r_[_readings(10, 4, 10, 0.0), 0.3, 0.62]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for sigma in (1e-160, 1e-300, 5e-324):
            assert edge_clear(y, 0.5, sigma).tolist() == edge_clear(y, 0.5, 1e-9).tolist()
            assert wrong_side_rate(y, 0.5, sigma) == 0.0


def test_readings_that_are_not_finite_give_no_mixture():
    y = _readings(10, 4, 10, 0.1)
    for bad in (np.nan, np.inf):
        z = np.r_[y, bad]
        assert class_mixture(z, 0.5, 0.1) is None
        assert edge_clear(z, 0.5, 0.1).all()
        assert wrong_side_rate(z, 0.5, 0.1) == 0.0


def test_class_levels_hold_when_edge_readings_outnumber_a_class():
    # a planner pinning grid-aligned edges: most soft-side readings are at the level itself
    y = _readings(20, 30, 10, 0.0)
    (lo, hi), w = class_mixture(y, 0.5, 1e-3)
    assert (lo, hi) == pytest.approx((0.0, 1.0))
    assert w == pytest.approx([1 / 3, 1 / 2, 1 / 6], abs=2e-3)
    (lo, hi), _ = class_mixture(y + np.random.default_rng(0).normal(0, 0.1, len(y)), 0.5, 0.1)
    assert (lo, hi) == pytest.approx((0.0, 1.0), abs=0.1)


def test_rare_edges_under_heavy_noise_are_read_as_classes():
    y = _readings(28, 2, 28, 0.3, seed=3)
    near = np.abs(y - 0.5) <= 0.25
    kept = edge_clear(y, 0.5, 0.3) & near
    assert near.sum() >= 6
    assert kept.sum() < near.sum() / 2


def test_common_edges_stay_edge_readings_under_noise():
    y = _readings(15, 30, 15, 0.2, seed=1)
    near = np.abs(y - 0.5) <= 0.25
    true_edge = np.r_[np.zeros(15, bool), np.ones(30, bool), np.zeros(15, bool)]
    assert (edge_clear(y, 0.5, 0.2) & near & true_edge).sum() >= 0.9 * (near & true_edge).sum()


def test_class_mixture_recovers_the_shares():
    y = _readings(200, 100, 200, 0.1, seed=2)
    _, w = class_mixture(y, 0.5, 0.1)
    assert w.sum() == pytest.approx(1.0)
    assert w == pytest.approx([0.4, 0.2, 0.4], abs=0.05)


@pytest.mark.parametrize("sigma, want", [(0.1, 0.0), (0.2, 0.5 * math.erfc(2.5 / math.sqrt(2))),
                                         (0.3, 0.5 * math.erfc((0.5 / 0.3) / math.sqrt(2)))])
def test_wrong_side_rate_is_the_normal_tail_beyond_the_level(sigma, want):
    y = _readings(30, 0, 30, 0.0)   # class values 0 and 1: the rate is the tail at sigma, as the mixture sees them
    assert wrong_side_rate(y, 0.5, sigma) == pytest.approx(want, rel=0.05)


def test_wrong_side_rate_is_bounded_and_needs_both_classes():
    y = _readings(30, 0, 30, 0.0)
    assert wrong_side_rate(y, 0.5, 0.5) == MAX_RATE
    assert wrong_side_rate(np.ones(10), 0.5, 0.3) == 0.0
