"""Confidence that does not depend on units: a positive affine map of every reading (y → a·y + b,
a > 0) leaves the map's region, the incision and its confidence unchanged, and a handful of
readings never gives a sure cut."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt.cli_commands import DEFAULT_ESTIMATE_PROBLEM
from rasec_opt.incision import MIN_SIDE_READINGS, evidence_cap
from rasec_opt.planner import Planner
from rasec_opt.problem import problem_from_dict

PROBLEM = problem_from_dict(DEFAULT_ESTIMATE_PROBLEM, source="<default workspace>")


def _estimate(rows: np.ndarray):
    return Planner.from_readings(PROBLEM, rows).estimate()


@st.composite
def sessions(draw):
    """3-12 readings of a soft band (|y| < 6 mm) in a hard field, a little noise, on or off the grid."""
    n = draw(st.integers(3, 12))
    xs = draw(st.lists(st.integers(-48, 48), min_size=n, max_size=n))
    ys = draw(st.lists(st.integers(-48, 48), min_size=n, max_size=n))
    noise = draw(st.lists(st.integers(-3, 3), min_size=n, max_size=n))
    pts = np.column_stack([xs, ys]) / 2.0
    values = (np.abs(pts[:, 1]) < 6).astype(float) + np.asarray(noise) / 64.0
    return np.column_stack([pts, values])


def _same(e1, e2, rows, a_):
    """The same map, region, P(soft) and cut; ties at the level (unexplored points sit at it, a
    flat record everywhere, where rounding decides) aside."""
    clear = np.abs(e1.mu - e1.level) > 1e-6 * max(np.ptp(rows[:, 2]), 1e-300)
    np.testing.assert_array_equal(e1.mask[clear], e2.mask[clear])
    np.testing.assert_allclose(e1.p_soft[clear], e2.p_soft[clear], atol=1e-6)
    np.testing.assert_allclose(e2.sigma, a_ * e1.sigma, rtol=1e-9, atol=1e-300)
    b1, b2 = e1.incision.best, e2.incision.best
    assert (b1 is None) == (b2 is None)
    if b1 is not None:
        assert b2.cut_mm == b1.cut_mm
        assert b2.cut_confidence == pytest.approx(b1.cut_confidence, abs=1e-6)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=sessions(), k=st.integers(-12, 12))
def test_scaling_the_readings_by_a_power_of_two_changes_nothing(rows, k):
    # exact in floating point away from ties: every number of the map scales by 2**k
    scaled = rows.copy()
    scaled[:, 2] *= 2.0 ** k
    e1, e2 = _estimate(rows), _estimate(scaled)
    if np.ptp(rows[:, 2]) > 0:  # a flat record has no contrast, so no scale
        _same(e1, e2, rows, 2.0 ** k)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=sessions(), log_a=st.floats(-3, 3), b=st.floats(-1e4, 1e4))
def test_an_affine_map_of_the_readings_leaves_region_and_confidence(rows, log_a, b):
    a_ = 10.0 ** log_a
    if not np.ptp(rows[:, 2]) > 0:
        return  # a flat record has no contrast, so no units to change (and the map sits at the level)
    e1 = _estimate(rows)
    moved = rows.copy()
    moved[:, 2] = a_ * rows[:, 2] + b
    e2 = _estimate(moved)
    np.testing.assert_allclose(e2.level, a_ * e1.level + b, rtol=1e-9, atol=1e-9 * (abs(b) + a_))
    clear = np.abs(e1.mu - e1.level) > 1e-6 * max(np.ptp(rows[:, 2]), 1e-300)
    np.testing.assert_array_equal(e1.mask[clear], e2.mask[clear])
    np.testing.assert_allclose(e1.p_soft[clear], e2.p_soft[clear], atol=1e-6)
    b1, b2 = e1.incision.best, e2.incision.best
    if b1 is not None and b2 is not None and b1.cut_mm == b2.cut_mm:
        assert b2.cut_confidence == pytest.approx(b1.cut_confidence, abs=1e-6)


@pytest.mark.parametrize("a, b", [(1.0, 0.0), (600.0, 200.0)])  # readings 0, 1 and readings 200, 800
def test_two_readings_recommend_no_cut_in_any_units(a, b):
    rows = np.array([[0.0, 0.0, b], [5.0, 5.0, a + b]])
    inc = _estimate(rows).incision
    assert inc.best is None and "read soft" in inc.reason


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=sessions(), scale=st.sampled_from([1.0, 1000.0]))
def test_a_handful_of_readings_is_never_sure(rows, scale):
    rows = rows.copy()
    rows[:, 2] *= scale
    inc = _estimate(rows).incision
    for z in inc.zones:
        assert z.cut_confidence <= evidence_cap(len(rows)) < 0.995  # never printed "P(soft) 1.00"
    if inc.best is not None:
        soft = rows[:, 2] > (rows[:, 2].max() + rows[:, 2].min()) / 2
        assert soft.sum() >= MIN_SIDE_READINGS and (~soft).sum() >= MIN_SIDE_READINGS


def test_the_evidence_cap():
    assert evidence_cap(2) == 0.75
    assert f"{evidence_cap(198):.2f}" == "0.99" and f"{evidence_cap(199):.2f}" == "1.00"  # as printed
