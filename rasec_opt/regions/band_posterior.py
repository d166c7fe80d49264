"""The posterior of one band given its soft probes and every other probe: P(point in band).

Why: the band model's box is one guess per side — half-way to the nearest
hard probe, or the family's expected size, at the max-margin angle nearest
0° — and with a few soft probes per band that guess is often off in angle
and length at once. The map the user gets should instead weigh every band
the probes still allow.

Model: a band of the family is a rectangle of length in [Lmin, Lmax] and
width in [Wmin, Wmax], rotated by θ within ±``max_angle_deg``, placed
uniformly. It holds the cluster's soft probes ``S`` and no point of ``C``
(every other probe: hard probes, and soft probes of other bands). In the
frame rotated by θ (u along the band in [a, b], v across it in [c, d]) the
sides are then uniform on the set the probes allow. The band lies inside the
grid's bounding rectangle (its corners, checked at each cell's middle).

Exact cells: for fixed θ, as the across-sides c (below the soft probes) and
d (above) move outwards they take in the constraints one by one; between two
constraints' v the slab's nearest constraint below and above the soft
probes' u-range — the bounds of a and b — are fixed, so each (c, d) cell is
a rectangle in (c, d) and one in (a, b), each cut by a size strip, and both
areas are exact (:func:`_pair_area`). A constraint over the soft probes'
u-range ends the walk. P(x in band) sums, over the angles (``step_deg``
grid) and cells, the areas of the side sets that hold x. No sampling.

Units: mm; angles in radians inside (as in :mod:`.boxes`), degrees in the arguments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..band_family import RING_FAMILY, BandFamily
from ..inert import shown
from .band_sum import pair_area as _pair_area
from .band_sum import posterior_of_cells, remembered
from .boxes import rotate

__all__ = ["STEP_DEG", "BandSpace", "Fixed", "Rates", "angle_grid_deg", "band_posterior", "check_step_deg", "edge_terms", "robust_posterior", "robust_terms"]


def _ends(th, v, lo_xy, hi_xy):
    """The range of u (mm) over which the line v = const of the frame rotated by ``th`` lies in the rectangle."""
    (x0, y0), (x1, y1) = lo_xy, hi_xy
    ct, st = np.cos(th), np.sin(th)
    amin, amax = (x0 + v * st) / ct, (x1 + v * st) / ct
    tilt = np.abs(st) > 1e-9
    sn = np.where(tilt, st, 1.0)
    ya, yb = (y0 - v * ct) / sn, (y1 - v * ct) / sn
    return (np.where(tilt, np.maximum(amin, np.minimum(ya, yb)), amin),
            np.where(tilt, np.minimum(amax, np.maximum(ya, yb)), amax))


def _side_cells(vc, uc, u0, u1, start, stop, sign):
    """The across-side's cells beyond the soft probes, for every angle at once (T x k).

    ``sign`` −1 walks down from ``start`` = v0 (the side c), +1 up from v1 (the
    side d), as far as ``stop`` or the first constraint over the soft probes'
    extent [u0, u1] (no slab may reach it). Returns the cell ends (T, k + 1)
    from ``start`` outwards (zero-width cells pad the rows) and, per cell, the
    nearest constraint below u0 and above u1 the slab then holds (T, k).
    """
    d = sign * (vc - start[:, None])                        # distance beyond the soft probes (T, m)
    reach = np.abs(stop - start)
    block = (d > 0) & (uc >= u0[:, None]) & (uc <= u1[:, None])
    reach = np.minimum(reach, np.where(block, d, np.inf).min(1, initial=np.inf))
    keep = (d > 0) & (d < reach[:, None])
    dk = np.where(keep, d, np.inf)
    o = np.argsort(dk, axis=1, kind="stable")
    k = int(keep.sum(1).max(initial=0))
    o = o[:, :k]
    ds = np.take_along_axis(dk, o, 1)
    us = np.take_along_axis(uc, o, 1)
    ok = np.isfinite(ds)
    ds = np.where(ok, ds, reach[:, None])
    ends = start[:, None] + sign * np.concatenate([np.zeros((len(d), 1)), ds, reach[:, None]], 1)
    lo = np.maximum.accumulate(np.concatenate([np.full((len(d), 1), -np.inf),
                                               np.where(ok & (us < u0[:, None]), us, -np.inf)], 1), 1)
    hi = np.minimum.accumulate(np.concatenate([np.full((len(d), 1), np.inf),
                                               np.where(ok & (us > u1[:, None]), us, np.inf)], 1), 1)
    return ends, lo, hi


#: the angle grid the band posterior sums over by default (deg): a band's P(inside) sums the exact
#: cells of every angle on it; halving the angles halves the map's cost, and the maps of the finer
#: grid were no better (docs/speed.md)
STEP_DEG: float = 2.0


def check_step_deg(step_deg: float, key: str = "step_deg") -> float:
    """``step_deg`` as a float, or a ValueError naming ``key``: the angle grid's step must be a
    finite angle in (0°, 90°]."""
    try:
        v = float(step_deg)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and 0.0 < v <= 90.0):
        raise ValueError(f"{key}: expected a finite angle step in (0, 90] (deg), got {shown(step_deg)}")
    return v


def angle_grid_deg(max_angle_deg: float, step_deg: float) -> np.ndarray:
    """The posterior's angles (deg): −a..a, both ends on it, at most ``step_deg`` apart (evenly
    spaced; exactly ``step_deg`` when 2a is a whole number of steps); 0° alone for a = 0; at any
    angle (a = 90°) without +90°, since the band at −90° is the same band."""
    step = check_step_deg(step_deg)
    a = float(max_angle_deg)
    if not (math.isfinite(a) and a >= 0.0):
        raise ValueError(f"max_angle_deg: expected a finite angle >= 0 (deg), got {shown(max_angle_deg)}")
    if a == 0.0:
        return np.zeros(1)
    n = max(1, math.ceil(2.0 * a / step - 1e-9))
    g = np.linspace(-a, a, n + 1)
    return g[:-1] if a >= 90.0 - 1e-9 else g


def _angles_rad(max_angle_deg: float, step_deg: float) -> np.ndarray:
    """:func:`angle_grid_deg` in radians (the cells' rotations)."""
    return np.deg2rad(angle_grid_deg(max_angle_deg, step_deg))


def _cells(S, C, th, lo_xy, hi_xy, min_band_mm, max_band_mm):
    """:func:`_cells_now`, remembered by its inputs (a band's volume and its posterior ask for the same cells)."""
    S, C = np.asarray(S, dtype=float), np.asarray(C, dtype=float)
    key = ("cells", S.shape, S.tobytes(), C.shape, C.tobytes(), th.tobytes(), tuple(map(float, np.ravel(lo_xy))),
           tuple(map(float, np.ravel(hi_xy))), tuple(map(float, min_band_mm)), tuple(map(float, max_band_mm)))
    return remembered(key, lambda: _cells_now(S, C, th, lo_xy, hi_xy, min_band_mm, max_band_mm))


def _cells_now(S, C, th, lo_xy, hi_xy, min_band_mm, max_band_mm):
    """Every angle's cells of the across-sides (c, d), flattened: the angle index, the soft
    probes' extent, the (a, b) rectangle's outer ends, the (c, d) cell, and its posterior volume."""
    (Lmin, Wmin), (Lmax, Wmax) = min_band_mm, max_band_mm
    us, vs = rotate(S, th)
    u0, u1, v0, v1 = us.min(1), us.max(1), vs.min(1), vs.max(1)
    uc, vc = rotate(C, th) if len(C) else (np.zeros((len(th), 0)), np.zeros((len(th), 0)))
    # a constraint no band holding S can reach at an angle (beyond the largest band around S) bounds
    # nothing there: left out (NaN), so the cells do not change when such a probe is told
    far = ((uc < (u1 - Lmax)[:, None]) | (uc > (u0 + Lmax)[:, None]) | (vc < (v1 - Wmax)[:, None])
           | (vc > (v0 + Wmax)[:, None]))
    if far.any():
        uc, vc = np.where(far, np.nan, uc), np.where(far, np.nan, vc)
    core = (vc >= v0[:, None]) & (vc <= v1[:, None])
    fits = (v1 - v0 <= Wmax) & (u1 - u0 <= Lmax) & ~(core & (uc >= u0[:, None]) & (uc <= u1[:, None])).any(1)
    if not fits.any():  # no band holds S (half of a route's calls: two bands' probes in one): no cell
        none = np.zeros(0)
        return (np.zeros(0, dtype=np.intp),) + (none,) * 9
    lo0 = np.where(core & (uc < u0[:, None]), uc, -np.inf).max(1, initial=-np.inf)
    hi0 = np.where(core & (uc > u1[:, None]), uc, np.inf).min(1, initial=np.inf)
    ce, clo, chi = _side_cells(vc, uc, u0, u1, v0, v1 - Wmax, -1.0)
    de, dlo, dhi = _side_cells(vc, uc, u0, u1, v1, v0 + Wmax, +1.0)
    c_hi, c_lo = ce[:, :-1, None], ce[:, 1:, None]           # (T, i, j): c in [c_lo, c_hi], d in [d_lo, d_hi]
    d_lo, d_hi = de[:, None, :-1], de[:, None, 1:]
    A0 = np.maximum(np.maximum(lo0[:, None, None], clo[:, :, None]), dlo[:, None, :])
    B1 = np.minimum(np.minimum(hi0[:, None, None], chi[:, :, None]), dhi[:, None, :])
    # the band's corners inside the grid's rectangle (at the cell's middle)
    c_m, d_m = 0.5 * (c_lo + c_hi), 0.5 * (d_lo + d_hi)
    amin, amax = _ends(th[:, None, None], c_m, lo_xy, hi_xy)
    a2, b2 = _ends(th[:, None, None], d_m, lo_xy, hi_xy)
    amin, amax = np.maximum(amin, a2), np.minimum(amax, b2)
    U0, U1 = u0[:, None, None], u1[:, None, None]
    # no band of the family holding S has a side beyond the largest band around S
    A0 = np.maximum(np.minimum(np.maximum(A0, amin), U0), U1 - Lmax)
    B1 = np.minimum(np.maximum(np.minimum(B1, amax), U1), U0 + Lmax)
    area = _pair_area(A0, U0, U1, B1, Lmin, Lmax) * _pair_area(c_lo, c_hi, d_lo, d_hi, Wmin, Wmax)
    area = np.where(fits[:, None, None], area, 0.0)
    k = area > 0
    shp = area.shape
    f = lambda a: np.broadcast_to(a, shp)[k]
    t_idx = f(np.arange(len(th))[:, None, None])
    return t_idx, f(U0), f(U1), f(A0), f(B1), f(c_lo), f(c_hi), f(d_lo), f(d_hi), area[k]


def band_posterior(G: np.ndarray, S: np.ndarray, C: np.ndarray, lo_xy, hi_xy, family: BandFamily = RING_FAMILY,
                   step_deg: float = STEP_DEG, min_weight: float = 1e-3) -> tuple[np.ndarray | None, float]:
    """P(grid point in the band) (N,) and the posterior mean angle (rad); ``(None, nan)`` when no band fits.

    The bands are drawn from ``family`` (its band sizes and ``max_angle_deg``).
    Exact in the four sides for each angle of a ``step_deg`` grid; cells with
    less than ``min_weight`` of the largest cell's volume are left out of P.
    """
    min_band_mm, max_band_mm, max_angle_deg = family.min_band_mm, family.max_band_mm, family.max_angle_deg
    th = _angles_rad(max_angle_deg, step_deg)
    cells = _cells(S, C, th, lo_xy, hi_xy, min_band_mm, max_band_mm)
    if not len(cells[-1]):
        return None, float("nan")
    return posterior_of_cells(np.asarray(G, dtype=float), th, cells, family, min_weight)


def band_volume(S: np.ndarray, C: np.ndarray, lo_xy, hi_xy, min_band_mm=RING_FAMILY.min_band_mm, max_band_mm=RING_FAMILY.max_band_mm,
                max_angle_deg: float = RING_FAMILY.max_angle_deg, step_deg: float = STEP_DEG) -> float:
    """The volume (mm⁴, summed over the angle grid) of the bands of the family that hold ``S`` and no point of ``C``."""
    th = _angles_rad(max_angle_deg, step_deg)
    return float(_cells(S, C, th, lo_xy, hi_xy, min_band_mm, max_band_mm)[-1].sum())


def prior_volume(lo_xy, hi_xy, min_band_mm=RING_FAMILY.min_band_mm, max_band_mm=RING_FAMILY.max_band_mm, max_angle_deg: float = RING_FAMILY.max_angle_deg,
                 step_deg: float = STEP_DEG, side_step_mm: float = 0.5) -> float:
    """The volume of every band of the family in the grid (no probe), as :func:`band_volume` counts it:
    the unit of the evidence. The across-sides on a ``side_step_mm`` grid, the along-sides exact."""
    return _prior_volume(tuple(map(float, lo_xy)), tuple(map(float, hi_xy)), tuple(map(float, min_band_mm)),
                         tuple(map(float, max_band_mm)), float(max_angle_deg), float(step_deg), float(side_step_mm))


@lru_cache(maxsize=32)
def _prior_volume(lo_xy, hi_xy, min_band_mm, max_band_mm, max_angle_deg, step_deg, side_step_mm) -> float:
    (Lmin, Wmin), (Lmax, Wmax) = min_band_mm, max_band_mm
    (x0, y0), (x1, y1) = lo_xy, hi_xy
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    W = np.arange(Wmin + 0.5 * side_step_mm, Wmax, side_step_mm)
    tot = 0.0
    for t in _angles_rad(max_angle_deg, step_deg):
        v = -math.sin(t) * corners[:, 0] + math.cos(t) * corners[:, 1]
        c = np.arange(v.min(), v.max() + 1e-9, side_step_mm)[:, None]
        a1, b1 = _ends(t, c, lo_xy, hi_xy)
        a2, b2 = _ends(t, c + W[None, :], lo_xy, hi_xy)
        amin, amax = np.maximum(a1, a2), np.minimum(b1, b2)
        tot += float(_pair_area(amin, amax, amin, amax, Lmin, Lmax).sum()) * side_step_mm * side_step_mm
    return tot


def _reach(S: np.ndarray, H: np.ndarray, th: np.ndarray, max_band_mm) -> np.ndarray:
    """Which points of ``H`` one band of the largest size at some angle of ``th`` could hold together with ``S``."""
    if not len(H):
        return np.zeros(0, dtype=bool)
    Lmax, Wmax = max_band_mm
    us, vs = rotate(S, th)
    uh, vh = rotate(H, th)
    u0, u1, v0, v1 = (a[:, None] for a in (us.min(1), us.max(1), vs.min(1), vs.max(1)))
    ok = (np.maximum(u1, uh) - np.minimum(u0, uh) <= Lmax) & (np.maximum(v1, vh) - np.minimum(v0, vh) <= Wmax)
    return ok.any(0)


def _extremes(S: np.ndarray, th: np.ndarray) -> np.ndarray:
    """Indices of the points of ``S`` outermost along u or v at some angle of ``th`` (the others lie
    inside every band that holds the rest, so they cannot be the one wrong reading)."""
    us, vs = rotate(S, th)
    return np.unique(np.concatenate([us.argmin(1), us.argmax(1), vs.argmin(1), vs.argmax(1)]))


def _none() -> np.ndarray:
    return np.zeros((0, 2))


@dataclass(frozen=True)
class BandSpace:
    """Where the bands lie: inside the rectangle ``lo_xy``..``hi_xy`` (mm), drawn from ``family``,
    angles on a ``step_deg`` grid (deg)."""

    lo_xy: tuple
    hi_xy: tuple
    family: BandFamily = RING_FAMILY
    step_deg: float = STEP_DEG

    def volume(self, S: np.ndarray, C: np.ndarray) -> float:
        """:func:`band_volume` of the bands holding ``S`` and no point of ``C``."""
        f = self.family
        return band_volume(S, C, self.lo_xy, self.hi_xy, f.min_band_mm, f.max_band_mm, f.max_angle_deg,
                           self.step_deg)

    def prior(self) -> float:
        """:func:`prior_volume` of the family."""
        f = self.family
        return prior_volume(self.lo_xy, self.hi_xy, f.min_band_mm, f.max_band_mm, f.max_angle_deg, self.step_deg)


@dataclass(frozen=True)
class Fixed:
    """Points of a band's hypotheses that are not readings of their own: soft points ``S`` and
    constraints ``C`` kept as they are, and the band's edge readings ``E`` (k x 2), each with its
    point just beyond the edge in ``E_out`` (k x 2; one of them wrong means both go)."""

    S: np.ndarray = field(default_factory=_none)
    C: np.ndarray = field(default_factory=_none)
    E: np.ndarray = field(default_factory=_none)
    E_out: np.ndarray = field(default_factory=_none)


@dataclass(frozen=True)
class Rates:
    """The reading model: ``error_rate`` ε, the probability a reading is wrong; ``band_rate`` λ,
    the bands expected (0: "no band" is not weighed)."""

    error_rate: float = 0.0
    band_rate: float = 0.0


def robust_terms(S: np.ndarray, H: np.ndarray, fixed: Fixed, space: BandSpace, rates: Rates, soft: bool = True,
                 memo: dict | None = None) -> list:
    """The band's hypotheses, each a hard-constraint problem with its weight, when readings may be wrong.

    ``S`` the band's soft readings and ``H`` the hard readings (each may be the
    wrong one); ``S_fix`` soft points and ``C_fix`` constraints that are not
    readings of their own (kept as they are). Each reading is wrong with
    probability ε = ``error_rate``, so a hypothesis with k wrong readings has
    its volume times (ε / (1 − ε))^k. Readings that agree with some band
    outweigh any hypothesis with a wrong one as ε → 0, so: the hypothesis that
    every reading is right (the exact volume of bands holding ``S`` and no
    point of ``H``) when it has volume; else every hypothesis with exactly one
    wrong reading — a soft reading outside the band (with ``soft``: only those
    outermost at some angle can change the volume) or a hard reading inside it
    (only those a band could hold with ``S``, within the largest band width of
    a soft point: a wrong reading that cuts a band lies amid its soft readings).
    Two or more wrong readings are left out. With ``band_rate`` λ > 0 (of ``rates``) and a single soft reading, "that reading
    is wrong and there is no band" competes with weight ε / (1 − ε) Z / λ
    (Z the family's volume, λ the expected number of bands): its evidence
    against a band λ V / Z. Returns ``[(weight, S', C')]`` (``C'`` None: no band).
    ``memo`` (a dict) keeps the volumes for later calls on the same probes.
    ``fixed``: the points that are no readings of their own (:class:`Fixed`, with the
    band's edge readings); ``space``: the bands' place and family (:class:`BandSpace`).
    """
    max_angle_deg, step_deg, max_band_mm = space.family.max_angle_deg, space.step_deg, space.family.max_band_mm
    error_rate, band_rate = rates.error_rate, rates.band_rate
    th = _angles_rad(max_angle_deg, step_deg)
    r = error_rate / (1.0 - error_rate)
    memo = {} if memo is None else memo

    def vol(A, B):
        key = (A.tobytes(), B.tobytes())
        if key not in memo:
            memo[key] = space.volume(A, B)
        return memo[key]

    E, E_out = fixed.E, fixed.E_out
    S_fix, C_fix = np.vstack([fixed.S, E]), np.vstack([fixed.C, E_out])
    A0, B0 = np.vstack([S, S_fix]), np.vstack([H, C_fix])
    v0 = vol(A0, B0) if len(A0) else 0.0
    out = [(v0, A0, B0)] if v0 > 0 else []
    if r > 0 and len(S) and v0 <= 0:
        cases = []
        for i in (_extremes(S, th) if soft and len(S) > 1 else ()):
            keep = np.arange(len(S)) != i
            cases.append((np.vstack([S[keep], S_fix]), np.vstack([H, S[i:i + 1], C_fix])))
        near = np.sqrt(((H[:, None, :] - A0[None, :, :]) ** 2).sum(-1)).min(1) <= max_band_mm[1]
        S_own, C_own = S_fix[:len(S_fix) - len(E)], C_fix[:len(C_fix) - len(E)]
        for e in range(len(E) if soft else 0):
            keep = np.arange(len(E)) != e
            cases.append((np.vstack([S, S_own, E[keep]]), np.vstack([H, C_own, E_out[keep]])))
        cand = np.flatnonzero(_reach(A0, H, th, max_band_mm) & near)
        # a band holding one of them is a band with none of them as constraints: if there is none, skip
        if len(cand) and vol(A0, np.vstack([np.delete(H, cand, 0), C_fix])) > 0:
            for k in cand:
                keep = np.arange(len(H)) != k
                cases.append((np.vstack([S, H[k:k + 1], S_fix]), np.vstack([H[keep], C_fix])))
        for A, B in cases:
            v = vol(A, B)
            if v > 0:
                out.append((r * v, A, B))
    if r > 0 and band_rate > 0 and len(S) == 1 and not len(S_fix):
        out.append((r * space.prior() / band_rate, np.zeros((0, 2)), None))
    return out


def edge_terms(S: np.ndarray, H: np.ndarray, fixed: Fixed, space: BandSpace, rates: Rates, edge_share: float,
               memo: dict | None = None, soft: bool = True) -> list:
    """The band's hypotheses (as :func:`robust_terms`) when its in-between readings ``fixed.E`` may be wrong too
    (``fixed.C``: constraints that are no readings of their own; ``fixed.S`` is not used).

    A genuine in-between reading is a probe whose cell an edge crosses, so it
    is likely only where a band puts its edge next to it: the hypothesis that
    it is genuine holds the bands whose boundary passes between it and its
    point ``E_out`` just beyond (a slab of the pair's distance), with the
    density of an edge at that place, ``1 / edge_share`` times the slab's
    volume (``edge_share``: the pair's distance over the width of the probe's
    cell). The hypothesis that it is wrong holds every band regardless of it,
    with ε / (1 − ε) (an in-between value is as likely from a bad contact as
    from a partial one). So an in-between reading far from every edge the
    other readings allow costs nothing, and one in an open interval between a
    band's soft and hard readings pins the edge in proportion to how likely
    an edge is there. The wrong set is the most likely one found by dropping
    one reading at a time; the mixture holds it and every set one reading
    away, each through :func:`robust_terms` (a soft, hard or in-between
    reading may still be the one wrong reading, so two wrong in-between
    readings amid a band's soft ones no longer cut it). With ``band_rate`` λ > 0, a box of in-between
    readings alone (or of one soft reading alone) competes with "they are all
    wrong and there is no band" as in :func:`robust_terms`. ``soft`` as there. Returns ``[(weight, S', C')]``.
    """
    E, E_out, C_fix = fixed.E, fixed.E_out, fixed.C
    r = rates.error_rate / (1.0 - rates.error_rate)
    rho = r * edge_share
    memo = {} if memo is None else memo
    none = np.zeros((0, 2))

    def vol(keep):
        A, B = np.vstack([S, E[keep]]), np.vstack([H, C_fix, E_out[keep]])
        if not len(A):
            return 0.0
        key = (A.tobytes(), B.tobytes())
        if key not in memo:
            memo[key] = space.volume(A, B)
        return memo[key]

    def weight(keep):
        return vol(keep) * rho ** int((~keep).sum())

    keep = np.ones(len(E), dtype=bool)
    best = weight(keep)
    while keep.any():   # drop the reading that raises the weight most, while one does
        trials = []
        for e in np.flatnonzero(keep):
            k = keep.copy()
            k[e] = False
            trials.append((weight(k), k))
        w, k = max(trials, key=lambda t: t[0])
        if w <= best:
            break
        best, keep = w, k
    sets = [keep]
    for e in range(len(E)):
        k = keep.copy()
        k[e] = not k[e]
        if weight(k) >= 1e-3 * best:
            sets.append(k)
    out = []
    for k in sets:
        if len(S) or k.any():
            out += [(rho ** int((~k).sum()) * v, A, B)
                    for v, A, B in robust_terms(S, H, Fixed(none, C_fix, E[k], E_out[k]), space,
                                                Rates(rates.error_rate), soft=soft, memo=memo)]
    if r > 0 and rates.band_rate > 0 and (len(S) == 0 or (len(S) == 1 and not len(E))):
        out.append((r ** len(S) * rho ** len(E) * space.prior() / rates.band_rate, none, None))
    return out


def robust_posterior(G: np.ndarray, terms: list, lo_xy, hi_xy, family: BandFamily = RING_FAMILY,
                     step_deg: float = STEP_DEG) -> np.ndarray | None:
    """P(grid point in the band) (N,) under the weighted hypotheses of :func:`robust_terms`
    (None when there are none): the weighted mean of their exact posteriors (bands of
    ``family``, angles on a ``step_deg`` grid), a no-band hypothesis (``C'`` None) counting with P = 0."""
    if len(terms) == 1 and terms[0][2] is not None:  # one hypothesis: its posterior as it is
        return band_posterior(G, terms[0][1], terms[0][2], lo_xy, hi_xy, family, step_deg)[0]
    P, tot = np.zeros(len(G)), 0.0
    for w, A, B in terms:
        Pj = None if B is None else band_posterior(G, A, B, lo_xy, hi_xy, family, step_deg)[0]
        if Pj is not None:
            P += w * Pj
        if Pj is not None or B is None:
            tot += w
    return P / tot if tot > 0 else None
