"""The cluster split: all angles at once it takes the split the loop over angles and axes takes."""

from __future__ import annotations

import numpy as np
import pytest

from rasec_opt.regions import band_fit
from rasec_opt.regions.band_fit import split_cluster
from rasec_opt.regions.boxes import rotate


def _first_split(S, H, max_angle_deg, angle_step_deg=2.0, min_gap_mm=1.0):
    """The loop's choice, written plainly: over angles, then the u and v axes, the gap leaving the
    fewest hard points inside the two halves' bounding boxes, then the widest, then the first."""
    th = np.deg2rad(np.arange(-max_angle_deg, max_angle_deg + 1e-9, angle_step_deg))
    us, vs = rotate(S, th)
    uh, vh = rotate(H, th) if len(H) else (np.zeros((len(th), 0)), np.zeros((len(th), 0)))
    best = None
    for j in range(len(th)):
        for ps, ph, qs, qh in ((us[j], uh[j], vs[j], vh[j]), (vs[j], vh[j], us[j], uh[j])):
            o = np.argsort(ps, kind="stable")
            sp, sq = ps[o], qs[o]
            for g in range(len(sp) - 1):
                gap = sp[g + 1] - sp[g]
                if not gap > min_gap_mm:
                    continue
                a, b = sq[:g + 1], sq[g + 1:]
                n_in = int(((ph > sp[0]) & (ph < sp[g]) & (qh > a.min()) & (qh < a.max())).sum()
                           + ((ph > sp[g + 1]) & (ph < sp[-1]) & (qh > b.min()) & (qh < b.max())).sum())
                if best is None or (n_in, -gap) < best[0]:
                    best = ((n_in, -gap), ps <= 0.5 * (sp[g] + sp[g + 1]))
    return None if best is None else best[1]


@pytest.mark.parametrize("seed", range(6))
def test_the_split_is_the_loops_split(seed, monkeypatch):
    if seed >= 3:  # a few rows at a time
        monkeypatch.setattr(band_fit, "_SPLIT_CELLS", 50)
    rng = np.random.default_rng(seed)
    checked = 0
    for _ in range(12):
        centers = rng.uniform(-30, 30, (rng.integers(2, 4), 2))
        S = np.vstack([c + rng.uniform([-12, -3], [12, 3], (rng.integers(2, 9), 2)) for c in centers])
        H = rng.uniform(-40, 40, (rng.integers(0, 40), 2))
        if seed % 2:  # ties between projections and gaps
            S, H = np.round(S), np.round(H)
        parts = split_cluster(S, H, 45.0, depth=1)
        A = _first_split(S, H, 45.0)
        if len(parts) == 1:
            continue
        checked += 1
        assert A is not None
        assert np.array_equal(parts[0], np.flatnonzero(A)) and np.array_equal(parts[1], np.flatnonzero(~A))
    assert checked >= 3
