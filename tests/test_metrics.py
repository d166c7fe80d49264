import numpy as np
import pytest

from rasec_opt.acquisition import normalize
from rasec_opt.metrics import incision_zones, prf1


def test_prf1_hand_made():
    truth = np.array([1, 1, 1, 1, 0, 0, 0, 0], bool)
    est = np.array([1, 1, 0, 0, 1, 0, 0, 0], bool)
    p, r, f = prf1(est, truth)
    assert (p, r) == (pytest.approx(2 / 3), pytest.approx(0.5))
    assert f == pytest.approx(2 * (2 / 3) * 0.5 / (2 / 3 + 0.5))
    assert prf1(np.zeros(8, bool), truth) == (0.0, 0.0, 0.0)


def test_normalize_constant_is_zero_not_nan():
    assert np.array_equal(normalize(np.full(5, 3.0)), np.zeros(5))
    v = normalize(np.array([1.0, 3.0, 2.0]))
    assert v.tolist() == [0.0, 1.0, 0.5]


def test_incision_zones_on_hand_made_map():
    xs = ys = np.arange(-10.0, 11.0)
    m = np.zeros((21, 21), bool)
    m[2:6, 3:18] = True       # big zone: y in [-8,-5], x in [-7, 7]
    m[14:16, 8:11] = True     # small zone
    mu = np.where(m, 1.0, 0.0)
    sd = np.full(m.shape, 0.2)
    inc = incision_zones(m, mu, sd, 0.5, (xs, ys))
    assert len(inc.zones) == 2
    big = inc.best
    assert big.area_mm2 == 60.0
    assert big.centroid_mm == pytest.approx([0.0, -6.5])
    assert big.extent_mm == [-7.0, 7.0, -8.0, -5.0]
    assert big.length_mm == pytest.approx(15.0) and big.width_mm == pytest.approx(4.0)
    # the cut point is deepest inside the zone
    assert -8.0 < big.cut_mm[1] < -5.0 and big.cut_clearance_mm == 2.0
    assert big.confidence == pytest.approx(0.99379, abs=1e-4)
    assert inc.zones[1].rank == 2


def test_no_zone():
    xs = ys = np.arange(5.0)
    inc = incision_zones(np.zeros((5, 5), bool), np.zeros(25), np.ones(25), 0.5, (xs, ys))
    assert inc.best is None and inc.to_dict()["recommended"] is None
