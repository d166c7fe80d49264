"""The band model's boxes: one rotated rectangle per cluster of soft probes.

Estimator (reads only the probes X, y, the level h and the GP mean μ):

1. *clusters*: soft probes (y ≥ h) grouped by the connected component of
   {μ ≥ h} they lie in;
2. *orientation*: for a cluster, every angle θ in [−90°, 90°) (step
   ``angle_step_deg``) gives the soft probes' bounding box I_θ in the rotated
   frame; θ* maximises the soft-min (temperature ``tau_mm``) of the hard
   probes' box distance to I_θ — the max-margin box, which puts a straddled
   edge's angle half-way between its pairs;
3. *edges*: each side of the box lies half-way between the outermost soft
   probe and the nearest constraint (hard probe, or soft probe of another
   cluster) in that side's slab; with no constraint it is ``open_mm`` beyond;
4. *repair / fallback*: a constraint that still falls inside the box moves the
   nearest side half-way towards it; when the soft probes cannot be boxed at
   any angle without a hard probe inside (a non-rectangular region), the
   cluster falls back to its component of {μ ≥ h}.

With a family prior (``max_angle_deg`` < 90, ``merge_mm`` > 0, ``split``) the
clusters are merged and split as :func:`band_estimate` says. Units: mm, degrees.
"""

from __future__ import annotations

import numpy as np

from ..acquisition import StepState
from ..band_family import RING_FAMILY, BandFamily
from ..numerics import sqdist
from .base import RegionData
from .boxes import BoxSettings, fit_box, in_box, rotate

__all__ = ["BoxSettings", "band_estimate", "lattice_estimate", "split_cluster"]


#: the band family at any angle (the default of :func:`band_estimate`: no prior on the angle)
ANY_BAND = BandFamily()


def band_estimate(s: StepState | RegionData, box: BoxSettings = BoxSettings(), family: BandFamily = ANY_BAND,
                  split=None, E: np.ndarray | None = None) -> tuple[np.ndarray, list]:
    """Boolean region (N,) from the rectangle model, and the fitted boxes [(theta, box, margin) | None].

    ``box``: the fit's settings; ``family``: the prior on the layout (its ``max_angle_deg``
    < 90 limits the box angle). With ``box.merge_mm`` > 0, clusters (components of {μ ≥ h}) whose soft probes
    are within ``merge_mm`` are merged when their union still fits one box
    with no other probe inside and at most the family's largest band (+2 mm) in size:
    the GP's mean fragments a band along a pinned edge (a row of soft probes
    1 mm inside it forms its own component), which the box model repairs.
    ``split(S, H) -> [index arrays]``, when given, partitions the soft probes of
    a cluster that no box fits; the parts are used if every part fits a box.
    ``E`` (e x 2, mm): readings on an edge, not among the probes; a box side pins
    through them (:func:`~rasec_opt.regions.boxes.fit_box`).
    """
    angle_step_deg, min_soft, merge_mm = box.angle_step_deg, box.min_soft, box.merge_mm
    max_angle_deg, max_band_mm = family.max_angle_deg, family.max_band_mm
    X, y, h = s.gp.X, s.gp.y, s.level
    N = len(s.grid)
    mu_reg = s.mu >= h
    if len(X) == 0:
        return mu_reg, []
    soft = y >= h
    if not soft.any():
        return np.zeros(N, dtype=bool), []
    if s.shape is None:
        return mu_reg, []
    ny, nx = s.shape
    from scipy import ndimage  # lazy: keeps `import rasec_opt` light

    lab, _ = ndimage.label(mu_reg.reshape(ny, nx))
    lab = lab.ravel()
    idx = np.array([s.nearest_index(p) for p in X], dtype=int)
    cl = lab[idx].copy()
    # soft probes outside every component get their own cluster
    nxt = int(lab.max()) + 1
    for i in np.flatnonzero(soft & (cl == 0)):
        cl[i] = nxt
        nxt += 1
    if merge_mm > 0:
        cl = _merge_clusters(X, soft, cl, merge_mm, max_band_mm, max_angle_deg, max(angle_step_deg, 1.0))
    region = np.zeros(N, dtype=bool)
    fits = []
    for c in sorted(set(cl[soft].tolist())):
        mine = soft & (cl == c)
        rows = np.flatnonzero(mine)
        fit = fit_box(X[mine], X[~mine], box, max_angle_deg, E=E) if len(rows) >= min_soft else None
        if fit is None and split is not None and len(rows) >= 2:
            parts = [rows[q] for q in split(X[mine], X[~mine])]
            if len(parts) > 1:
                pf = []
                for q in parts:
                    m = np.zeros(len(X), dtype=bool)
                    m[q] = True
                    pf.append(fit_box(X[m], X[~m], box, max_angle_deg, E=E) if len(q) >= min_soft else None)
                if all(f is not None or len(q) < min_soft for f, q in zip(pf, parts)):
                    for f, q in zip(pf, parts):
                        fits.append(f)
                        if f is None:
                            region[idx[q]] = True
                        else:
                            region |= in_box(s.grid, f[0], f[1])
                    continue
        fits.append(fit)
        if fit is None:
            if 0 < c <= lab.max():
                region |= lab == c
            else:
                region[idx[mine]] = True
            continue
        region |= in_box(s.grid, fit[0], fit[1])
    return region, fits


def _merge_clusters(X, soft, cl, merge_mm, max_band_mm, max_angle_deg, angle_step_deg):
    """Merge neighbouring clusters whose union still fits one band-sized box (see band_estimate)."""
    cl = cl.copy()
    tried: set = set()
    L, W = max_band_mm
    for _ in range(20):
        labs = sorted(set(cl[soft].tolist()))
        best = None
        for i, a in enumerate(labs):
            A = X[soft & (cl == a)]
            for b in labs[i + 1:]:
                if (a, b) in tried:
                    continue
                B = X[soft & (cl == b)]
                d = float(np.sqrt(sqdist(A, B).min()))
                if d <= merge_mm and (best is None or d < best[0]):
                    best = (d, a, b)
        if best is None:
            break
        _, a, b = best
        tried.add((a, b))
        union = soft & ((cl == a) | (cl == b))
        fit = fit_box(X[union], X[~union], BoxSettings(angle_step_deg, open_mm=0.0), max_angle_deg)
        if fit is None:
            continue
        u0, u1, v0, v1 = fit[1]
        du, dv = u1 - u0, v1 - v0
        if min(du, dv) > W + 2.0 or max(du, dv) > L + 2.0:
            continue
        cl[cl == b] = a
        tried = {p for p in tried if b not in p}
    return cl


#: (row, gap, hard point) triples :func:`split_cluster` tests at once
_SPLIT_CELLS = 1 << 20


def _rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows a[0], b[0], a[1], b[1], ... (the angles' two axes in turn)."""
    out = np.empty((2 * len(a),) + a.shape[1:], dtype=a.dtype)
    out[0::2], out[1::2] = a, b
    return out


def split_cluster(S: np.ndarray, H: np.ndarray, max_angle_deg: float = RING_FAMILY.max_angle_deg, angle_step_deg: float = 2.0,
                  min_gap_mm: float = 1.0, depth: int = 3) -> list[np.ndarray]:
    """Partition soft points ``S`` into groups that each fit a box with no point of ``H`` inside.

    ``S`` fits -> [all]. Otherwise, over angles within ±``max_angle_deg`` (mod 90°) and
    both rotated axes, every gap (> ``min_gap_mm``) between consecutive sorted
    projections splits S in two; the split leaving the fewest points of H inside
    the two halves' bounding boxes (ties: the widest gap) is taken and each half
    is split again (``depth`` levels). Returns index arrays into S; a part that
    still cannot be boxed is returned as it is.
    """
    idx = np.arange(len(S))
    if len(S) < 2 or fit_box(S, H, BoxSettings(max(angle_step_deg, 1.0)), max_angle_deg) is not None:
        return [idx]
    if depth <= 0:
        return [idx]
    a = np.arange(-max_angle_deg, max_angle_deg + 1e-9, angle_step_deg)
    th = np.deg2rad(a)
    us, vs = rotate(S, th)
    uh, vh = rotate(H, th) if len(H) else (np.zeros((len(th), 0)), np.zeros((len(th), 0)))
    # every angle and both rotated axes at once, rows in the order (angle, axis): each row's
    # projections sorted, its gaps, and the hard points inside the halves' bounding boxes
    PS, QS = _rows(us, vs), _rows(vs, us)
    PH, QH = _rows(uh, vh), _rows(vh, uh)
    o = np.argsort(PS, axis=1, kind="stable")
    SP, SQ = np.take_along_axis(PS, o, 1), np.take_along_axis(QS, o, 1)
    gaps = np.diff(SP, axis=1)
    ok = gaps > min_gap_mm
    if not ok.any():
        return [idx]
    pmin, pmax = np.minimum.accumulate(SQ, 1), np.maximum.accumulate(SQ, 1)
    smin, smax = np.minimum.accumulate(SQ[:, ::-1], 1)[:, ::-1], np.maximum.accumulate(SQ[:, ::-1], 1)[:, ::-1]
    n_in = np.empty(gaps.shape, dtype=np.intp)
    step = max(1, _SPLIT_CELLS // max(1, gaps.shape[1] * PH.shape[1]))  # rows at a time: bounded memory
    for i in range(0, len(PS), step):
        k = slice(i, i + step)
        ph, qh = PH[k, None, :], QH[k, None, :]
        e = lambda a, k=k: a[k, :, None]
        inA = (ph > SP[k, :1, None]) & (ph < e(SP[:, :-1])) & (qh > e(pmin[:, :-1])) & (qh < e(pmax[:, :-1]))
        inB = (ph > e(SP[:, 1:])) & (ph < SP[k, -1:, None]) & (qh > e(smin[:, 1:])) & (qh < e(smax[:, 1:]))
        n_in[k] = inA.sum(2) + inB.sum(2)
    # fewest hard points inside, then the widest gap, then the first (angle, axis, gap)
    r, g = np.nonzero(ok)
    k = int(np.lexsort((np.arange(len(r)), -gaps[r, g], n_in[r, g]))[0])
    r, g = int(r[k]), int(g[k])
    A = PS[r] <= 0.5 * (SP[r, g] + SP[r, g + 1])
    out = []
    for part in (A, ~A):
        rest = np.vstack([H, S[~part]]) if len(H) else S[~part]
        for sub in split_cluster(S[part], rest, max_angle_deg, angle_step_deg, min_gap_mm, depth - 1):
            out.append(idx[part][sub])
    return out


def lattice_estimate(s: StepState | RegionData, box: BoxSettings = BoxSettings(merge_mm=6.0, split=True),
                     family: BandFamily = RING_FAMILY) -> tuple[np.ndarray, list]:
    """:func:`band_estimate` with one more step: a cluster whose soft probes cannot be boxed
    (two bands joined by the GP mean across a gap that hard probes already show) is split by
    :func:`split_cluster` (when ``box.split``) before falling back to its component of
    {μ ≥ h}; edge points are ``s.gp.edge_mm``. Returns (region (N,), fits)."""
    splitter = (lambda S, H: split_cluster(S, H, family.max_angle_deg)) if box.split else None
    return band_estimate(s, box, family, split=splitter, E=getattr(s.gp, "edge_mm", None))
