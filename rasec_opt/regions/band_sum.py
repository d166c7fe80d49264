"""The band posterior's sums: exact areas of side sets, and P(point in band) summed over the cells.

:mod:`.band_posterior` finds, for each angle, the cells of the four sides a band may take
given the probes; here each cell's side sets that hold a grid point are measured
(:func:`pair_area`) and summed over the cells (:func:`posterior_of_cells`). These sums are
most of a band map's time, so they are done one angle at a time where that saves work, and
a posterior asked again with the same cells is remembered; the numbers are the same bit for
bit either way.

Units: mm; angles in radians.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np

from ..band_family import BandFamily
from .boxes import rotate

__all__ = ["pair_area", "posterior_of_cells", "remembered"]


def _q(t: np.ndarray, w: np.ndarray) -> np.ndarray:
    """∫_0^t clip(s, 0, w) ds (elementwise; w ≥ 0)."""
    t = np.maximum(t, 0.0)
    m = np.minimum(t, w)
    r = t - m
    r *= w
    m *= m
    m *= 0.5
    m += r  # 0.5 m² + w (t − m), in place: these arrays are the map's largest
    return m


def pair_area(A0, A1, B0, B1, Lmin: float, Lmax: float) -> np.ndarray:
    """Area of {(a, b): A0 ≤ a ≤ A1, B0 ≤ b ≤ B1, Lmin ≤ b − a ≤ Lmax} (elementwise; 0 if empty)."""
    ok = (A1 >= A0) & (B1 >= B0)
    w = np.where(ok, B1 - B0, 0.0)

    def F(L):  # area with b − a ≥ L: ∫_{A0}^{A1} clip(B1 − L − a, 0, w) da
        k = B1 - L
        f = _q(k - A0, w)
        f -= _q(k - A1, w)
        return f

    f = F(Lmin)
    f -= F(Lmax)
    return np.where(ok, np.maximum(f, 0.0), 0.0)


#: the last answers computed, by their inputs' bytes (a few per band model per step are asked again)
_SEEN: OrderedDict = OrderedDict()
_SEEN_MAX = 128
_LOCK = threading.Lock()


def remembered(key: tuple, compute):
    """``compute()``, or its answer for ``key`` when it was computed lately (the same answer, not a
    copy: for arrays nobody writes into). ``key`` holds every input, as bytes where arrays."""
    with _LOCK:
        hit = _SEEN.get(key)
        if hit is not None:
            _SEEN.move_to_end(key)
    if hit is None:
        hit = compute()
        with _LOCK:
            _SEEN[key] = hit
            while len(_SEEN) > _SEEN_MAX:
                _SEEN.popitem(last=False)
    return hit


def posterior_of_cells(G: np.ndarray, th: np.ndarray, cells: tuple, family: BandFamily,
                       min_weight: float) -> tuple[np.ndarray, float]:
    """P(grid point ``G`` in the band) (N,) and the posterior mean angle (rad) from the cells of
    :func:`.band_posterior._cells` (at least one) over the angles ``th`` (rad).

    The posterior depends on the probes only through the cells, so one whose cells are those
    of a posterior computed lately (a probe told since then moved no cell: it lies far from
    this band) is that posterior again, bit for bit (a copy)."""
    key = ("posterior", G.shape, G.tobytes(), th.tobytes(), family, float(min_weight)) + tuple(
        a.tobytes() for a in cells)
    P, mean = remembered(key, lambda: _posterior(G, th, cells, family, min_weight))
    return P.copy(), mean


def _posterior(G: np.ndarray, th: np.ndarray, cells: tuple, family: BandFamily,
               min_weight: float) -> tuple[np.ndarray, float]:
    Wmax = family.max_band_mm[1]
    t, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi, w = cells
    mean = float((th[t] * w).sum() / w.sum())
    k = w >= min_weight * w.max()
    t, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi, w = (a[k] for a in (t, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi, w))
    tu = np.unique(t)
    ug, vg = rotate(G, th[tu])
    row = np.searchsorted(tu, t)
    # grid points some cell's box may hold
    lo_u, hi_u = np.full(len(tu), np.inf), np.full(len(tu), -np.inf)
    lo_v, hi_v = lo_u.copy(), hi_u.copy()
    np.minimum.at(lo_u, row, A0)
    np.maximum.at(hi_u, row, B1)
    np.minimum.at(lo_v, row, np.maximum(c_lo, d_lo - Wmax))
    np.maximum.at(hi_v, row, np.minimum(d_hi, c_hi + Wmax))
    near = ((ug >= lo_u[:, None]) & (ug <= hi_u[:, None]) & (vg >= lo_v[:, None]) & (vg <= hi_v[:, None])).any(0)
    P = np.zeros(len(G))
    if not near.any():
        return P, mean
    cells = (row, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi)
    P[near] = _cell_sum(ug[:, near], vg[:, near], cells, family) / w.sum()
    return P, mean


#: cells x points above which :func:`_cell_sum` works one angle at a time
_BY_ANGLE_MIN = 20_000


def _cell_sum(ug: np.ndarray, vg: np.ndarray, cells: tuple, family: BandFamily) -> np.ndarray:
    """Σ over the cells, in order, of the volume of the cell's side sets that hold each point
    (``ug``, ``vg``: the points in each angle's frame, angles x n; ``cells``: each cell's angle
    row, sorted, and its bounds).

    A cell's term is exactly 0 where the point lies outside its box [A0, B1] x [c_lo, d_hi]
    (a side set is empty there), so for many cells and points the terms are computed one
    angle at a time, only at the points inside the box of some cell of that angle, and added
    in the same order: the same sums, bit for bit, with a fraction of the work.
    """
    (Lmin, Wmin), (Lmax, Wmax) = family.min_band_mm, family.max_band_mm
    row, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi = cells
    col = lambda a: a[:, None]

    def terms(u, v, k):  # the cells k's terms at the points (u, v)
        pv = pair_area(col(c_lo[k]), np.minimum(col(c_hi[k]), v), np.maximum(col(d_lo[k]), v), col(d_hi[k]),
                        Wmin, Wmax)
        ab = pair_area(col(A0[k]), np.minimum(u, col(u0[k])), np.maximum(u, col(u1[k])), col(B1[k]), Lmin, Lmax)
        return ab * pv  # a <= u <= b

    n = ug.shape[1]
    if len(row) * n < _BY_ANGLE_MIN or n < 2:  # (one point: numpy sums a column pairwise, not in order)
        return terms(ug[row], vg[row], slice(None)).sum(0)
    acc = np.zeros(n)
    ends = np.searchsorted(row, np.arange(len(ug) + 1))
    for g in range(len(ug)):
        k = slice(ends[g], ends[g + 1])
        if k.start == k.stop:
            continue
        u, v = ug[g], vg[g]
        at = np.flatnonzero((u >= A0[k].min()) & (u <= B1[k].max()) & (v >= c_lo[k].min()) & (v <= d_hi[k].max()))
        if not len(at):
            continue
        a = acc[at]
        for t in terms(u[at][None, :], v[at][None, :], k):
            a += t
        acc[at] = a
    return acc
