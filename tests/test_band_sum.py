"""The band posterior's sums over cells: one angle at a time, or remembered, they are the same bits."""

from __future__ import annotations

import numpy as np
import pytest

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


@pytest.mark.parametrize("case", list(range(4)))
def test_summing_one_angle_at_a_time_gives_the_same_bits(case, monkeypatch):
    S, C = list(_cases())[case]
    results = []
    for threshold in (10**12, 0):  # every cell at every point at once / one angle at a time
        monkeypatch.setattr(band_sum, "_BY_ANGLE_MIN", threshold)
        band_sum._SEEN.clear()
        P, mean = band_posterior(GRID, S, C, LO, HI)
        results.append((P.tobytes(), mean))
    assert results[0] == results[1]
    assert np.frombuffer(results[0][0]).max() > 0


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


def _random_cells(rng, n_angles: int, n_cells: int):
    """Cells as :func:`.band_posterior._cells` gives them: sorted angle rows, the soft probes'
    extent [u0, u1] inside the (a, b) rectangle [A0, B1], c_lo <= c_hi <= d_lo <= d_hi."""
    row = np.sort(rng.integers(0, n_angles, n_cells))
    u0 = rng.uniform(-8, 0, n_angles)[row]
    u1 = u0 + rng.uniform(0, 10, n_angles)[row]
    A0, B1 = u0 - rng.uniform(0, 12, n_cells), u1 + rng.uniform(0, 12, n_cells)
    c_hi = rng.uniform(-4, 0, n_angles)[row] - rng.uniform(0, 3, n_cells)
    c_lo = c_hi - rng.uniform(0, 3, n_cells)
    d_lo = c_hi + rng.uniform(4, 10, n_cells)
    d_hi = d_lo + rng.uniform(0, 3, n_cells)
    return row, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi


@pytest.mark.parametrize("seed", range(4))
def test_the_batched_cell_sum_is_the_plain_sum_in_order(seed, monkeypatch):
    """The flat batches (pairs of many angles, in batches smaller than one angle's pairs too) add
    the same terms in the same order as the plain loop over every cell at every point."""
    from rasec_opt.band_family import RING_FAMILY

    rng = np.random.default_rng(seed)
    n_angles, n = 7, 400
    cells = _random_cells(rng, n_angles, 60)
    ug, vg = rng.uniform(-25, 25, (n_angles, n)), rng.uniform(-12, 12, (n_angles, n))
    plain = np.zeros(n)
    for k in range(len(cells[0])):
        one = tuple(a[k:k + 1, None] for a in cells[1:])
        plain += band_sum._terms(ug[cells[0][k]], vg[cells[0][k]], one, RING_FAMILY)[0]
    assert (plain > 0).sum() > n // 4  # many points inside some cell's box
    monkeypatch.setattr(band_sum, "_BY_ANGLE_MIN", 0)
    monkeypatch.setattr(band_sum, "_BATCH", 500)
    assert np.array_equal(band_sum._cell_sum(ug, vg, cells, RING_FAMILY), plain)
