"""``route``'s map: the band model's boxes completed with the family's band sizes.

The max-margin box of a cluster puts each side half-way between its outermost
soft probe and the nearest hard probe beyond, or ``open_mm`` beyond the soft
probes when nothing bounds it. With few probes per band (a short episode, or
a band only just found) that box is far smaller than any band of the family:
a band found by one or two probes of an exploration line becomes a sliver.

:func:`complete_box` keeps the fitted angle and re-estimates the four sides
from what the probes allow: each side lies somewhere between the outermost
soft probe and the nearest constraint beyond it (a probe of another cluster or
a hard probe in the side's slab, else the workspace), and the band's width
and length lie within the family's ranges. Each side is put at its mean under
a uniform prior on that set — the width first (constraints in the slab of the
soft probes), then the length (constraints in the slab of the new width) —
and a constraint still inside the box pulls the nearest side half-way back.
With many probes both estimates agree (the interval is short); with few,
the box has the family's expected size. The long axis is the one nearer the
x axis (the family's bands run along x within the angle prior).

Only probe positions, readings and the level are read. Units: mm; the box
angle in radians (as in :mod:`.boxes`).
"""

from __future__ import annotations

import math

import numpy as np

from ..band_family import RING_FAMILY, BandFamily
from .boxes import in_box, pull_back, rotate

__all__ = ["box_of", "complete_box", "complete_fits", "prior_angle"]


def _interval_means(lo: float, s0: float, s1: float, hi: float, dmin: float, dmax: float,
                    step: float = 0.25) -> tuple[float, float] | None:
    """Means of a in [lo, s0] and b in [s1, hi] under a uniform prior with dmin <= b - a <= dmax."""
    if not (lo <= s0 and s1 <= hi):
        return None
    A = np.arange(s0, lo - 1e-9, -step)
    B = np.arange(s1, hi + 1e-9, step)
    if not len(A) or not len(B):
        return None
    L = B[None, :] - A[:, None]
    ok = (L >= dmin - 1e-9) & (L <= dmax + 1e-9)
    n = int(ok.sum())
    if n == 0:
        return None
    Ag, Bg = np.broadcast_to(A[:, None], ok.shape), np.broadcast_to(B[None, :], ok.shape)
    return float(Ag[ok].sum() / n), float(Bg[ok].sum() / n)


def complete_box(t: float, box, S: np.ndarray, C: np.ndarray, G: np.ndarray,
                 min_band_mm=RING_FAMILY.min_band_mm, max_band_mm=RING_FAMILY.max_band_mm, tol_mm: float = 1.0):
    """The fitted box ``(t, box)`` of soft probes ``S`` re-estimated against constraints ``C``
    (every other probe) within the grid ``G`` (module docstring). Returns the new box."""
    th = np.array([t])
    su, sv = (a[0] for a in rotate(S, th))
    cu, cv = (a[0] for a in rotate(C, th)) if len(C) else (np.zeros(0), np.zeros(0))
    gu, gv = (a[0] for a in rotate(G, th))
    long_u = abs(math.degrees(t)) <= 45.0
    if not long_u:                        # work in (long, across) coordinates
        su, sv, cu, cv, gu, gv = sv, su, cv, cu, gv, gu
    (Lmin, Wmin), (Lmax, Wmax) = min_band_mm, max_band_mm
    u0, u1, v0, v1 = float(su.min()), float(su.max()), float(sv.min()), float(sv.max())
    old = list(box) if long_u else [box[2], box[3], box[0], box[1]]

    def bounds(nc, ac, ng, ag, lo_a, hi_a, s0, s1):
        """Nearest constraint (or grid end) below s0 and above s1 along n, in the slab [lo_a, hi_a] of a."""
        sl = (ac >= lo_a - tol_mm) & (ac <= hi_a + tol_mm)
        gs = (ag >= lo_a - tol_mm) & (ag <= hi_a + tol_mm)
        lo = float(ng[gs].min()) if gs.any() else s0
        hi = float(ng[gs].max()) if gs.any() else s1
        below, above = sl & (nc < s0), sl & (nc > s1)
        if below.any():
            lo = max(lo, float(nc[below].max()))
        if above.any():
            hi = min(hi, float(nc[above].min()))
        return min(lo, s0), max(hi, s1)

    lo, hi = bounds(cv, cu, gv, gu, u0, u1, v0, v1)
    m = _interval_means(lo, v0, v1, hi, Wmin, Wmax)
    c, d = m if m is not None else (old[2], old[3])
    lo, hi = bounds(cu, cv, gu, gv, max(c, v0 - 0.5 * Wmin) + tol_mm, min(d, v1 + 0.5 * Wmin) - tol_mm, u0, u1)
    m = _interval_means(lo, u0, u1, hi, Lmin, Lmax)
    a, b = m if m is not None else (old[0], old[1])
    nb = [min(a, u0), max(b, u1), min(c, v0), max(d, v1)]
    pull_back(nb, cu, cv, u0, u1, v0, v1)  # a constraint still inside pulls the nearest side half-way back
    return tuple(nb) if long_u else (nb[2], nb[3], nb[0], nb[1])


def box_of(S: np.ndarray, t: float, open_mm: float = 1.0):
    """The bounding box of ``S`` in the frame rotated by ``t`` (rad), grown by ``open_mm``."""
    u, v = (a[0] for a in rotate(S, np.array([t])))
    return (float(u.min()) - open_mm, float(u.max()) + open_mm, float(v.min()) - open_mm, float(v.max()) + open_mm)


def prior_angle(S: np.ndarray, C: np.ndarray, max_angle_deg: float = RING_FAMILY.max_angle_deg, step_deg: float = 0.5,
                tau_mm: float = 0.3, cap_mm: float = 1.0) -> float:
    """The box angle (rad) of soft probes ``S`` among constraints ``C``, or NaN when none fits.

    Of the angles within ±``max_angle_deg`` whose capped soft-min margin (as in
    :func:`.boxes.fit_box`) is the largest, the one nearest 0, the family's
    mean angle. The margin is capped, so it is flat over a range of angles
    whenever no constraint is close; :func:`.boxes.fit_box` then takes the
    most compact box, which aligns the box with the line of its few soft
    probes (an exploration line) rather than with the band.
    """
    if not len(C):
        return 0.0
    a = np.arange(-max_angle_deg, max_angle_deg + 1e-9, step_deg)
    th = np.deg2rad(a)
    us, vs = rotate(S, th)
    uh, vh = rotate(C, th)
    m = np.maximum(np.maximum(np.maximum(uh - us.max(1)[:, None], us.min(1)[:, None] - uh), vh - vs.max(1)[:, None]),
                   vs.min(1)[:, None] - vh)
    z = -np.minimum(m, cap_mm) / tau_mm
    zmax = z.max(1, keepdims=True)
    soft = np.where(m.min(1) > 0, -tau_mm * (zmax[:, 0] + np.log(np.exp(z - zmax).sum(1))), -np.inf)
    if not np.isfinite(soft).any():
        return float("nan")
    best = np.flatnonzero(soft >= soft.max() - 1e-9)
    return float(th[best[np.argmin(np.abs(a[best]))]])


def complete_fits(grid: np.ndarray, X: np.ndarray, y: np.ndarray, level: float, region: np.ndarray, fits: list,
                  family: BandFamily = RING_FAMILY, prior_angle_deg: float | None = None) -> tuple[np.ndarray, list]:
    """``(region, fits)`` of the band model with every fitted box completed by :func:`complete_box`
    to a band of ``family`` (its smallest and largest band).

    A fit's soft probes are the soft probes inside its box; the region keeps
    what the boxes did not produce (the {μ ≥ h} fallback of unfitted clusters).
    With ``prior_angle_deg``, each box first takes :func:`prior_angle` within
    ± that angle.
    """
    if not fits or not any(f is not None for f in fits):
        return region, fits
    soft = y >= level
    e = 1e-6
    old = np.zeros(len(grid), dtype=bool)
    out = []
    for f in fits:
        if f is None:
            out.append(None)
            continue
        t, box = f[0], f[1]
        old |= in_box(grid, t, box)
        u, v = (a[0] for a in rotate(X, np.array([t])))
        mine = soft & (u >= box[0] - e) & (u <= box[1] + e) & (v >= box[2] - e) & (v <= box[3] + e)
        if not mine.any():
            out.append(f)
            continue
        if prior_angle_deg is not None:
            t2 = prior_angle(X[mine], X[~mine], prior_angle_deg)
            if np.isfinite(t2):
                t, box = t2, box_of(X[mine], t2)
        nb = complete_box(t, box, X[mine], X[~mine], grid, family.min_band_mm, family.max_band_mm)
        out.append((t, nb) + tuple(f[2:]))
    new = region & ~old
    for f in out:
        if f is not None:
            new |= in_box(grid, f[0], f[1])
    return new, out
