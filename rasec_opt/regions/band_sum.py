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
    row = np.searchsorted(tu, t)
    # grid points some cell's box may hold
    lo_u, hi_u = np.full(len(tu), np.inf), np.full(len(tu), -np.inf)
    lo_v, hi_v = lo_u.copy(), hi_u.copy()
    np.minimum.at(lo_u, row, A0)
    np.maximum.at(hi_u, row, B1)
    np.minimum.at(lo_v, row, np.maximum(c_lo, d_lo - Wmax))
    np.maximum.at(hi_v, row, np.minimum(d_hi, c_hi + Wmax))
    # only the points in the boxes' (x, y) bounding rectangle, grown by a margin far above rounding,
    # are rotated (a point's rotated coordinates do not depend on the others')
    cs, sn = np.cos(th[tu]), np.sin(th[tu])
    cu = np.stack([lo_u, lo_u, hi_u, hi_u])
    cv = np.stack([lo_v, hi_v, lo_v, hi_v])
    x, y = cs * cu - sn * cv, sn * cu + cs * cv
    pad = 1e-6 * (1.0 + float(np.abs(G).max(initial=0.0)))
    cand = np.flatnonzero((G[:, 0] >= x.min() - pad) & (G[:, 0] <= x.max() + pad)
                          & (G[:, 1] >= y.min() - pad) & (G[:, 1] <= y.max() + pad))
    P = np.zeros(len(G))
    if not len(cand):
        return P, mean
    ug, vg = rotate(G[cand], th[tu])
    near = ((ug >= lo_u[:, None]) & (ug <= hi_u[:, None]) & (vg >= lo_v[:, None]) & (vg <= hi_v[:, None])).any(0)
    if not near.any():
        return P, mean
    cells = (row, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi)
    P[cand[near]] = _cell_sum(ug[:, near], vg[:, near], cells, family) / w.sum()
    return P, mean


#: cells x points above which :func:`_cell_sum` works one angle at a time
_BY_ANGLE_MIN = 20_000

#: (cell, point) pairs whose terms :func:`_cell_sum` computes in one batch (their arrays stay in cache)
_BATCH = 1 << 14


def _terms(u, v, cells: tuple, family: BandFamily) -> np.ndarray:
    """Each cell's term at each point: the volume of its side sets that hold (u, v) (arrays of one
    shape, or cell columns against point rows)."""
    (Lmin, Wmin), (Lmax, Wmax) = family.min_band_mm, family.max_band_mm
    u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi = cells
    pv = pair_area(c_lo, np.minimum(c_hi, v), np.maximum(d_lo, v), d_hi, Wmin, Wmax)
    ab = pair_area(A0, np.minimum(u, u0), np.maximum(u, u1), B1, Lmin, Lmax)
    return ab * pv  # a <= u <= b


def _cell_sum(ug: np.ndarray, vg: np.ndarray, cells: tuple, family: BandFamily) -> np.ndarray:
    """Σ over the cells, in order, of the volume of the cell's side sets that hold each point
    (``ug``, ``vg``: the points in each angle's frame, angles x n; ``cells``: each cell's angle
    row, sorted, and its bounds).

    A cell's term is exactly 0 where the point lies outside its box [A0, B1] x [c_lo, d_hi]
    (a side set is empty there), so for many cells and points the terms are computed only at
    the points inside the box of some cell of the same angle. An angle holds a few cells, so
    the (cell, point) pairs of many angles are laid out flat and their terms computed in
    batches of :data:`_BATCH`, then summed per point in the cells' order (``np.bincount`` adds
    in order): the same sums, bit for bit, with a fraction of the work.
    """
    row, bounds = cells[0], cells[1:]
    n = ug.shape[1]
    if len(row) * n < _BY_ANGLE_MIN or n < 2:  # (one point: numpy sums a column pairwise, not in order)
        return _terms(ug[row], vg[row], tuple(a[:, None] for a in bounds), family).sum(0)
    _, _, A0, B1, c_lo, _, _, d_hi = bounds  # the cells' boxes [A0, B1] x [c_lo, d_hi]
    rows, st = np.unique(row, return_index=True)
    en = np.append(st[1:], len(row))
    u, v = ug[rows], vg[rows]
    box = ((u >= np.minimum.reduceat(A0, st)[:, None]) & (u <= np.maximum.reduceat(B1, st)[:, None])
           & (v >= np.minimum.reduceat(c_lo, st)[:, None]) & (v <= np.maximum.reduceat(d_hi, st)[:, None]))
    cnt = box.sum(1)
    size = cnt * (en - st)
    total = int(size.sum())
    if not total:
        return np.zeros(n)
    par = np.stack(bounds)
    t, at_all = np.empty(total), np.empty(total, dtype=np.intp)
    todo = np.flatnonzero(cnt)
    pos = 0
    while len(todo):  # a batch: the next angles up to _BATCH pairs (at least one angle)
        m = max(1, int(np.searchsorted(np.cumsum(size[todo]), _BATCH, side="right")))
        batch, todo = todo[:m], todo[m:]
        nb = int(size[batch].sum())
        buf, x, y = np.empty((len(par), nb)), np.empty(nb), np.empty(nb)
        s = 0
        for i in batch:
            at = np.flatnonzero(box[i])
            c, k = len(at), en[i] - st[i]
            sl = slice(s, s + k * c)
            buf[:, sl].reshape(len(par), k, c)[:] = par[:, st[i]:en[i], None]
            x[sl].reshape(k, c)[:] = u[i, at]
            y[sl].reshape(k, c)[:] = v[i, at]
            at_all[pos + s:pos + s + k * c].reshape(k, c)[:] = at
            s += k * c
        t[pos:pos + nb] = _terms(x, y, tuple(buf), family)
        pos += nb
    return np.bincount(at_all, weights=t, minlength=n)
