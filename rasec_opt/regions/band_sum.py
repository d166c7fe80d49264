"""The band posterior's sums: exact areas of side sets, and P(point in band) summed over the cells.

:mod:`.band_posterior` finds, for each angle, the cells of the four sides a band may take
given the probes; here each cell's side sets that hold a grid point are measured
(:func:`pair_area`) and summed over the cells (:func:`posterior_of_cells`). These sums are
most of a band map's time. A cell's term is 0 wherever no band of the cell holds the point,
outside the cell's *reach* (below), so only the (cell, point) pairs within reach are
computed. Each angle's pairs and terms are remembered by that angle's cells: a probe told
far from a band leaves the cells of many angles as they were. A posterior asked again with
the same cells is remembered too. The sums are a pure function of their inputs (the same
bits whatever was remembered).

Units: mm; angles in radians.
"""

from __future__ import annotations

import math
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
    gk = (G.shape, G.tobytes())  # the grid's key, one copy for this posterior and its angles
    key = ("posterior", gk, th.tobytes(), family, float(min_weight)) + tuple(a.tobytes() for a in cells)
    P, mean = remembered(key, lambda: _posterior(G, gk, th, cells, family, min_weight))
    return P.copy(), mean


#: grid points from which a posterior's terms are remembered angle by angle (fewer: the held-out
#: points of a cross-validation, new each time)
_BY_ANGLE_POINTS = 1000

#: (cell, point) pairs whose terms are computed in one batch (their arrays stay in cache)
_BATCH = 1 << 14


def _posterior(G: np.ndarray, gk: tuple, th: np.ndarray, cells: tuple, family: BandFamily,
               min_weight: float) -> tuple[np.ndarray, float]:
    t, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi, w = cells
    mean = float((th[t] * w).sum() / w.sum())
    k = w >= min_weight * w.max()
    t, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi, w = (a[k] for a in (t, u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi, w))
    bounds = (u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi)
    if len(G) >= _BY_ANGLE_POINTS:
        parts = _by_angle(G, gk, th, t, bounds, family)
    else:
        ug, vg = rotate(G, th[np.unique(t)])
        parts = [_pairs(ug, vg, np.searchsorted(np.unique(t), t), bounds, family)[:2]]
    at = np.concatenate([p[0] for p in parts])
    terms = np.concatenate([p[1] for p in parts])
    # bincount adds each point's terms in the cells' order (an int array when there are none)
    return np.bincount(at, weights=terms, minlength=len(G)) / w.sum(), mean


def reach(bounds: tuple, family: BandFamily) -> tuple[np.ndarray, ...]:
    """Each cell's reach ``(u_lo, u_hi, v_lo, v_hi)`` in its angle's frame: the points some band of
    the cell may hold. A band of the cell spans a ≤ u ≤ b, c ≤ v ≤ d with A0 ≤ a, b ≤ B1,
    a ≤ u0, b ≥ u1, b − a ≤ Lmax, c ≤ c_hi, d ≥ d_lo and d − c ≤ Wmax, so
    max(A0, u1 − Lmax) ≤ u ≤ min(B1, u0 + Lmax) and max(c_lo, d_lo − Wmax) ≤ v ≤ min(d_hi, c_hi + Wmax)."""
    Lmax, Wmax = family.max_band_mm
    u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi = bounds
    return (np.maximum(A0, u1 - Lmax), np.minimum(B1, u0 + Lmax), np.maximum(c_lo, d_lo - Wmax),
            np.minimum(d_hi, c_hi + Wmax))


def _pairs(ug: np.ndarray, vg: np.ndarray, row: np.ndarray, bounds: tuple, family: BandFamily) -> tuple:
    """The (point, term, cell) triples of the cells (``row``: each cell's row of ``ug``, ``vg``, the
    points in the frames of its angle) at every point within the cell's :func:`reach`, cell by
    cell, points in order."""
    u_lo, u_hi, v_lo, v_hi = reach(bounds, family)
    at, terms, cell = [], [], []
    step = max(1, 8 * _BATCH // max(1, ug.shape[1]))  # cells whose reach is tested at once
    for s in range(0, len(row), step):
        sl = slice(s, s + step)
        u, v = ug[row[sl]], vg[row[sl]]
        ci, pi = np.nonzero((u >= u_lo[sl, None]) & (u <= u_hi[sl, None]) & (v >= v_lo[sl, None])
                            & (v <= v_hi[sl, None]))
        x, y = u[ci, pi], v[ci, pi]
        ci += s
        for b in range(0, len(ci), _BATCH):
            c = ci[b:b + _BATCH]
            terms.append(_terms(x[b:b + _BATCH], y[b:b + _BATCH], tuple(a[c] for a in bounds), family))
            at.append(pi[b:b + _BATCH])
            cell.append(c)
    if not at:
        return np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0, dtype=np.intp)
    return np.concatenate(at), np.concatenate(terms), np.concatenate(cell)


#: each angle's pairs lately computed (:func:`_angle_pairs`), by their inputs; bounded in bytes
_ANGLES: OrderedDict = OrderedDict()
_ANGLES_BYTES = [0]
_ANGLES_MAX_BYTES = 32 << 20


def _by_angle(G: np.ndarray, gk: tuple, th: np.ndarray, t: np.ndarray, bounds: tuple, family: BandFamily) -> list:
    """Each angle's (point, term) pairs (:func:`_angle_pairs`), remembered by the angle's cells
    (``gk``: the grid's shape and bytes)."""
    tu, st = np.unique(t, return_index=True)
    en = np.append(st[1:], len(t))
    keys, parts = [], []
    with _LOCK:
        for a, i, j in zip(tu, st, en):
            key = (gk, float(th[a]), family) + tuple(b[i:j].tobytes() for b in bounds)
            hit = _ANGLES.get(key)
            if hit is not None:
                _ANGLES.move_to_end(key)
            keys.append(key)
            parts.append(hit)
    missed = [m for m, p in enumerate(parts) if p is None]
    if missed:
        new = _angle_pairs(G, th[tu[missed]], [(st[m], en[m]) for m in missed], bounds, family)
        with _LOCK:
            for m, hit in zip(missed, new):
                old = _ANGLES.pop(keys[m], None)
                if old is not None:
                    _ANGLES_BYTES[0] -= sum(x.nbytes for x in old)
                parts[m] = _ANGLES[keys[m]] = hit
                _ANGLES_BYTES[0] += sum(x.nbytes for x in hit)
            while _ANGLES_BYTES[0] > _ANGLES_MAX_BYTES and len(_ANGLES) > 1:
                _ANGLES_BYTES[0] -= sum(x.nbytes for x in _ANGLES.popitem(last=False)[1])
    return parts


def _angle_pairs(G: np.ndarray, th: np.ndarray, spans: list, bounds: tuple, family: BandFamily) -> list:
    """The (point, term) pairs of each angle ``th[k]``'s cells (``bounds[spans[k][0]:spans[k][1]]``),
    as :func:`_pairs` gives them; only the grid points in the (x, y) bounding rectangle of the
    cells' reach (grown by a margin far above rounding) are rotated. The pairs of an angle are the
    same bits whichever angles are computed with it (its sines and cosines one angle at a time)."""
    sel = np.concatenate([np.arange(i, j) for i, j in spans])
    cells = tuple(b[sel] for b in bounds)
    n_cells = np.array([j - i for i, j in spans])
    row = np.repeat(np.arange(len(spans)), n_cells)
    u_lo, u_hi, v_lo, v_hi = reach(cells, family)
    cs = np.array([math.cos(a) for a in th])[:, None]
    sn = np.array([math.sin(a) for a in th])[:, None]
    cu, cv = np.stack([u_lo, u_lo, u_hi, u_hi], 1), np.stack([v_lo, v_hi, v_lo, v_hi], 1)
    x, y = cs[row] * cu - sn[row] * cv, sn[row] * cu + cs[row] * cv
    pad = 1e-6 * (1.0 + float(np.abs(G).max(initial=0.0)))
    idx = np.flatnonzero((G[:, 0] >= x.min() - pad) & (G[:, 0] <= x.max() + pad)
                         & (G[:, 1] >= y.min() - pad) & (G[:, 1] <= y.max() + pad))
    P = G[idx]
    ug, vg = cs * P[:, 0] + sn * P[:, 1], -sn * P[:, 0] + cs * P[:, 1]  # as boxes.rotate
    at, terms, cell = _pairs(ug, vg, row, cells, family)
    at = idx[at].astype(np.int32)
    cut = np.concatenate([[0], np.cumsum(np.bincount(row[cell], minlength=len(spans)))])
    return [(at[cut[k]:cut[k + 1]].copy(), terms[cut[k]:cut[k + 1]].copy()) for k in range(len(spans))]


def _area_inside(A0, A1, B0, B1, Lmin: float, Lmax: float) -> np.ndarray:
    """:func:`pair_area` where A1 ≥ A0 and B1 ≥ B0 everywhere: the same operations on the same
    numbers (its masks select everything there), so the same bits."""
    w = B1 - B0
    k = B1 - Lmin
    f = _q(k - A0, w)
    f -= _q(k - A1, w)
    k = B1 - Lmax
    g = _q(k - A0, w)
    g -= _q(k - A1, w)
    f -= g
    return np.maximum(f, 0.0, out=f)


def _terms(u, v, cells: tuple, family: BandFamily) -> np.ndarray:
    """Each cell's term at each point within its reach (flat pairs): the volume of its side sets
    that hold (u, v). There both side sets are non-empty rectangles (the soft probes' extent lies
    in [A0, B1] and c_lo ≤ c_hi ≤ d_lo ≤ d_hi), so :func:`_area_inside` is :func:`pair_area`."""
    (Lmin, Wmin), (Lmax, Wmax) = family.min_band_mm, family.max_band_mm
    u0, u1, A0, B1, c_lo, c_hi, d_lo, d_hi = cells
    pv = _area_inside(c_lo, np.minimum(c_hi, v), np.maximum(d_lo, v), d_hi, Wmin, Wmax)
    ab = _area_inside(A0, np.minimum(u, u0), np.maximum(u, u1), B1, Lmin, Lmax)
    ab *= pv
    return ab
