"""The band posterior's sums over cells: angle by angle or at once, remembered or not, the same bits."""

from __future__ import annotations

import numpy as np
import pytest

from rasec_opt.band_family import RING_FAMILY
from rasec_opt.regions import band_sum
from rasec_opt.regions.band_posterior import band_posterior

g = np.arange(-25.0, 25.01, 1.0)
GRID = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
LO, HI = GRID.min(0), GRID.max(0)


def _cases():
    rng = np.random.default_rng(3)
    for n_soft, n_hard in ((1, 0), (1, 6), (2, 9), (4, 20)):
        S = rng.uniform(-6, 6, (n_soft, 2))
        C = rng.uniform(-25, 25, (n_hard, 2))
        C = C[np.abs(C - S.mean(0)).max(1) > 4.0]  # no constraint on the soft probes
        yield S, C


def _plain(G, S, C, step_deg=None, min_weight=1e-3):
    """P(point in band) as the plain sum over every cell at every point, with pair_area's masks."""
    from rasec_opt.regions.band_posterior import STEP_DEG, _angles_rad, _cells
    from rasec_opt.regions.boxes import rotate

    (Lmin, Wmin), (Lmax, Wmax) = RING_FAMILY.min_band_mm, RING_FAMILY.max_band_mm
    th = _angles_rad(RING_FAMILY.max_angle_deg, STEP_DEG if step_deg is None else step_deg)
    t, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi, w = _cells(S, C, th, LO, HI, RING_FAMILY.min_band_mm,
                                                          RING_FAMILY.max_band_mm)
    ug, vg = rotate(G, th)
    P = np.zeros(len(G))
    for k in np.flatnonzero(w >= min_weight * w.max()):
        u, v = ug[t[k]], vg[t[k]]
        pv = band_sum.pair_area(c_lo[k], np.minimum(c_hi[k], v), np.maximum(d_lo[k], v), d_hi[k], Wmin, Wmax)
        ab = band_sum.pair_area(A0[k], np.minimum(u, u0[k]), np.maximum(u, u1[k]), B1[k], Lmin, Lmax)
        P += ab * pv
    return P / w[w >= min_weight * w.max()].sum()


@pytest.mark.parametrize("case", list(range(4)))
def test_the_sums_are_the_plain_sum_and_the_same_bits_by_angle_or_at_once(case, monkeypatch):
    """Remembered angle by angle or summed at once, cold or warm, the same bits; and the plain sum
    over every cell at every point (which adds rounding noise where no band of a cell reaches)."""
    S, C = list(_cases())[case]
    results = []
    for threshold, clear, batch in ((10**9, True, 1 << 14), (0, True, 1 << 14), (0, False, 1 << 14), (0, True, 64)):
        monkeypatch.setattr(band_sum, "_BY_ANGLE_POINTS", threshold)
        monkeypatch.setattr(band_sum, "_BATCH", batch)
        band_sum._SEEN.clear()
        if clear:
            band_sum._ANGLES.clear()
        P, mean = band_posterior(GRID, S, C, LO, HI)
        results.append((P.tobytes(), mean))
    # the small path rotates with np.cos, the angle-by-angle one with math.cos: equal here, not promised
    np.testing.assert_allclose(np.frombuffer(results[0][0]), np.frombuffer(results[1][0]), rtol=0, atol=1e-12)
    assert results[1] == results[2] == results[3]
    P = np.frombuffer(results[0][0])
    plain = _plain(GRID, S, C)
    assert P.max() > 0 and np.abs(P - plain).max() <= 1e-12 * plain.max()
    assert np.all(P[plain <= 1e-12 * plain.max()] <= 1e-12 * plain.max())


def test_a_posterior_asked_again_is_the_same_and_a_copy():
    S, C = list(_cases())[2]
    band_sum._SEEN.clear()
    P1, _ = band_posterior(GRID, S, C, LO, HI)
    far = np.vstack([C, [[24.9, 24.9]]])  # one more probe, in a corner: remembered or not, the fresh answer
    P1[:] = -1.0  # the caller's copy: changing it changes nothing remembered
    P2, m2 = band_posterior(GRID, S, C, LO, HI)
    band_sum._SEEN.clear()
    P3, m3 = band_posterior(GRID, S, C, LO, HI)
    assert P2.tobytes() == P3.tobytes() and m2 == m3 and P2.min() >= 0.0
    Pf, _ = band_posterior(GRID, S, far, LO, HI)
    band_sum._SEEN.clear()
    Pf_fresh, _ = band_posterior(GRID, S, far, LO, HI)
    assert Pf.tobytes() == Pf_fresh.tobytes()


@pytest.mark.parametrize("case", [1, 2, 3])
def test_a_probe_beyond_the_largest_band_leaves_the_cells_as_they_were(case):
    """A constraint the largest band around the soft probes cannot reach at any angle bounds no
    cell: the cells with it are those without it, bit for bit, remembered or computed afresh."""
    from rasec_opt.regions.band_posterior import _cells, _cells_now

    S, C = list(_cases())[case]
    th = np.deg2rad(np.arange(-20.0, 20.0 + 1e-9, 2.0))
    far = np.vstack([C, S[0] + [40.0, 3.0], S[0] + [-2.0, -39.0]])  # beyond the 35 x 12 mm diagonal
    args = (th, LO, HI, RING_FAMILY.min_band_mm, RING_FAMILY.max_band_mm)
    base = _cells_now(S, C, *args)
    for got in (_cells_now(S, far, *args), _cells(S, far, *args)):
        assert all(a.tobytes() == b.tobytes() for a, b in zip(base, got))
    assert len(base[-1]) > 0


def test_a_posterior_partly_remembered_is_the_one_computed_afresh(monkeypatch):
    """After a probe that moves the cells of some angles only, the angles remembered and those
    computed anew together give the bits of a posterior computed with nothing remembered."""
    monkeypatch.setattr(band_sum, "_BY_ANGLE_POINTS", 0)
    S, C = list(_cases())[2]
    moved = np.vstack([C, S.mean(0) + [20.0, 8.0]])  # the cells of about half the angles change
    band_sum._SEEN.clear()
    band_sum._ANGLES.clear()
    band_posterior(GRID, S, C, LO, HI)
    n_before = len(band_sum._ANGLES)
    warm, _ = band_posterior(GRID, S, moved, LO, HI)
    assert 0 < len(band_sum._ANGLES) - n_before < n_before  # some angles new, some remembered
    band_sum._SEEN.clear()
    band_sum._ANGLES.clear()
    cold, _ = band_posterior(GRID, S, moved, LO, HI)
    assert warm.tobytes() == cold.tobytes()


@pytest.mark.parametrize("a, step", [(20.0, 2.0), (20.5, 2.0), (0.5, 2.0), (23.0, 2.0), (90.0, 2.0), (90.0, 0.7), (7.3, 1.0)])
def test_the_angle_grid_is_symmetric_with_both_ends_and_one_band_per_orientation(a, step):
    """Both ends of −a..a on the grid, steps at most ``step_deg``; at any angle −90° without +90°."""
    from rasec_opt.regions.band_posterior import angle_grid_deg

    g = angle_grid_deg(a, step)
    assert g[0] == -a and np.all(np.diff(g) <= step + 1e-12) and np.all(np.diff(g) > 0)
    if a >= 90:
        assert g[-1] < 90 and 90 - g[-1] <= step + 1e-12
    else:
        assert g[-1] == a and np.allclose(g, -g[::-1])


@pytest.mark.parametrize("bad", [0, -2.0, float("nan"), float("inf"), 91.0, "two"])
def test_a_bad_angle_step_is_an_error_naming_the_key(bad):
    from rasec_opt.regions.band_region import BandPrior

    with pytest.raises(ValueError, match=r"BandPrior\.step_deg: expected a finite angle step"):
        BandPrior(step_deg=bad)
