"""The band model's map: each fitted box replaced by its band's exact posterior.

:func:`posterior_probability` gives P(grid point in a band) given every probe,
the boxes of :func:`~.band_map.complete_fits` steering which probes belong to
which band (:mod:`.band_posterior` for one band; boxes one band explains better
than two share one posterior); :func:`posterior_region` thresholds it for the
best expected F1 (:func:`f1_threshold`). With a reading error, a band with
one wrong reading is weighed too, and a lone soft reading competes with "no band".

Units: mm; angles in degrees in the arguments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..band_family import RING_FAMILY, BandFamily
from .band_posterior import (
    STEP_DEG,
    BandSpace,
    Fixed,
    Rates,
    band_posterior,
    band_volume,
    check_step_deg,
    edge_terms,
    prior_volume,
    robust_posterior,
    robust_terms,
)
from .boxes import box_sd, in_box, rotate

__all__ = ["BandPrior", "BoxReadings", "edge_readings", "f1_threshold", "posterior_probability", "posterior_region"]


def f1_threshold(P: np.ndarray, rounds: int = 20) -> float:
    """The threshold on P(soft) that maximises the expected F1: half the expected F1 of its own region.

    For independent pixel probabilities the F1-optimal region is {P ≥ F1*/2}
    (F1* the best expected F1); the expected F1 of {P ≥ τ} is estimated as
    2 Σ_{P≥τ} P / (|{P ≥ τ}| + Σ P), and τ iterated from 1/2 to its fixed point.
    """
    tot = float(P.sum())
    if not tot > 0:
        return 0.5
    tau = 0.5
    for _ in range(rounds):
        sel = P >= tau
        f1 = 2.0 * float(P[sel].sum()) / (float(sel.sum()) + tot) if sel.any() else 0.0
        new = max(0.5 * f1, 1e-3)
        if abs(new - tau) < 1e-4:
            break
        tau = new
    return tau


def edge_readings(y: np.ndarray, level: float, share: float) -> np.ndarray:
    """Readings within ``share`` of the soft/hard contrast of the level (either side): probes on an edge.

    The contrast is the median soft reading minus the median hard one. A
    noise-free probe on an edge reads the level itself; with noise, readings
    about half-way between the classes are still edge readings.
    """
    soft = y >= level
    if share <= 0 or soft.all() or not soft.any():
        return y == level
    c = float(np.median(y[soft])) - float(np.median(y[~soft]))
    return np.abs(y - level) <= share * c


#: how far beyond a probe on an edge its constraint lies (mm): the band's boundary passes between them
_EDGE_STEP_MM = 0.01


def _just_outside(E: np.ndarray, t: float, box, step_mm: float = _EDGE_STEP_MM) -> np.ndarray:
    """Points ``step_mm`` beyond each probe on an edge, along the outward normal of the box side nearest it.

    As constraints they make the band's boundary pass through the probe (between
    it and the point just beyond), whatever side of the band it lies on.
    """
    if not len(E):
        return E
    u, v = (a[0] for a in rotate(E, np.array([t])))
    d = np.stack([u - box[0], box[1] - u, v - box[2], box[3] - v])          # to the sides u-, u+, v-, v+
    k = np.argmin(np.abs(d), 0)
    du = np.where(k == 0, -step_mm, np.where(k == 1, step_mm, 0.0))
    dv = np.where(k == 2, -step_mm, np.where(k == 3, step_mm, 0.0))
    c, s = math.cos(t), math.sin(t)
    return E + np.stack([c * du - s * dv, s * du + c * dv], 1)


def _merge_groups(groups: list, vol, Z: float, X: np.ndarray | None = None) -> list:
    """Merge groups of soft probes while one band explains two of them better than two bands do.

    The evidence of one band holding both groups is ``vol(union) / Z`` and of two
    bands ``vol(A) vol(B) / Z²`` (``vol`` counts each group's bands with every
    other probe outside, ``Z`` every band of the family); with even prior odds
    the pair with the largest ratio above 1 is merged, and so on. With the
    probes ``X``, a pair's union also takes in every group whose soft probes lie
    within the pair's bounding rectangle (grown 1 mm), with the evidence of m
    bands against one: a band cut into several pieces (by one wrong reading)
    can only be joined whole, since each piece's probes bound the others.
    """
    V = [vol(g) for g in groups]
    while len(groups) > 1:
        best = None
        for i in range(len(groups)):
            for k in range(i + 1, len(groups)):
                members = [i, k]
                if X is not None and (groups[i][1] | groups[k][1]).any():
                    pts = X[groups[i][1] | groups[k][1]]
                    lo, hi = pts.min(0) - 1.0, pts.max(0) + 1.0
                    members += [q for q in range(len(groups)) if q not in (i, k) and groups[q][1].any()
                                and ((X[groups[q][1]] >= lo) & (X[groups[q][1]] <= hi)).all()]
                g = groups[members[0]]
                for q in members[1:]:
                    gq = groups[q]
                    g = (g[0] + gq[0], g[1] | gq[1], g[2] | gq[2], np.vstack([g[3], gq[3]]))
                v = vol(g)
                den = 1.0
                for q in members:
                    den *= V[q]
                ratio = v * Z ** (len(members) - 1) / max(den, 1e-300) if v > 0 else 0.0
                if ratio > 1.0 and (best is None or ratio > best[0]):
                    best = (ratio, members, g, v)
        if best is None:
            return groups
        _, members, g, v = best
        groups = [x for q, x in enumerate(groups) if q not in members] + [g]
        V = [x for q, x in enumerate(V) if q not in members] + [v]
    return groups


def _loose_clusters(grid: np.ndarray, X: np.ndarray, soft: np.ndarray, region: np.ndarray, fits: list,
                    shape: tuple[int, int] | None) -> list:
    """The clusters no box fits: ``[(component (N,), its soft probes (len X,))]`` for each component of
    the region outside every fitted box (grid ``shape``) that holds soft probes outside every box."""
    if shape is None or not soft.any():
        return []
    from scipy import ndimage  # lazy: keeps `import rasec_opt` light

    inside = np.zeros(len(X), dtype=bool)
    boxes = np.zeros(len(grid), dtype=bool)
    for f in fits:
        if f is not None:
            inside |= in_box(X, f[0], f[1], tol_mm=1e-6)
            boxes |= in_box(grid, f[0], f[1])
    free = soft & ~inside
    if not free.any():
        return []
    lab = ndimage.label((region & ~boxes).reshape(shape))[0].ravel()
    at = lab[[int(((grid - p) ** 2).sum(1).argmin()) for p in X[free]]]   # nearest grid point, one reading at a time
    out = []
    for c in sorted(set(at.tolist()) - {0}):
        mine = np.zeros(len(X), dtype=bool)
        mine[np.flatnonzero(free)[at == c]] = True
        out.append((lab == c, mine))
    return out


@dataclass(frozen=True)
class BandPrior:
    """The band posterior's prior and reading model: the ``family``; ``edge_mm``, how far an
    edge probe may lie from the box it belongs to (mm); ``error_rate``, the probability a
    reading is wrong; ``band_rate``, the bands expected (the prior a lone soft reading's band
    is weighed with); ``cell_mm``, the width of a probe's cell (given: a box whose only
    readings are edge readings is doubted); ``step_deg``, the angle grid the posterior sums over
    (deg; every volume the merging weighs is on the same grid)."""

    family: BandFamily = RING_FAMILY
    edge_mm: float = 2.0
    error_rate: float = 0.0
    band_rate: float = 0.0
    cell_mm: float | None = None
    step_deg: float = STEP_DEG

    def __post_init__(self) -> None:
        object.__setattr__(self, "step_deg", check_step_deg(self.step_deg, "BandPrior.step_deg"))


@dataclass(frozen=True)
class BoxReadings:
    """The readings of a box fit: probes ``X`` (n x 2, mm) and readings ``y`` (n,) with the
    ``level``, the fitted ``fits`` and the ``region`` they came with (as :func:`complete_fits`
    returns them), and the probes that read the level (``on_edge``, k x 2, mm)."""

    X: np.ndarray
    y: np.ndarray
    level: float
    region: np.ndarray
    fits: list
    on_edge: np.ndarray | None = None


def posterior_region(grid: np.ndarray, r: BoxReadings, prior: BandPrior = BandPrior(),
                     shape: tuple[int, int] | None = None) -> np.ndarray:
    """The band model's region (N,): {P ≥ τ} of :func:`posterior_probability`, τ from
    :func:`f1_threshold`: with many probes per band τ is near 1/2 and the map is the
    posterior median band; with few, τ falls and the map keeps more of the likely band."""
    P = posterior_probability(grid, r, prior, shape)
    return P >= f1_threshold(P)


def posterior_probability(grid: np.ndarray, r: BoxReadings, prior: BandPrior = BandPrior(),
                          shape: tuple[int, int] | None = None, at: np.ndarray | None = None) -> np.ndarray:
    """P(inside) (N,) of the band model: each fitted box replaced by its band's posterior.

    ``at`` (k,): grid indices; then P only at those points (k,), the same values as the
    full map's there at a fraction of the cost (the held-out readings of the evidence).

    ``region``, ``fits`` as :func:`complete_fits` returns them. For every fitted
    box, P(grid point in the band) given the box's soft probes and every other
    probe (:func:`.band_posterior.band_posterior`: the family's band sizes and
    angles, every probe as evidence); a box no band of the family explains
    keeps P = 1 inside it, and the region no box produced (the {μ ≥ h}
    fallback) P = 1. The map is {P ≥ τ} with τ from :func:`f1_threshold`: with
    many probes per band τ is near 1/2 and the map is the posterior median
    band; with few, τ falls and the map keeps more of the likely band.

    ``on_edge`` (k x 2): probes that read the level itself, so lie on a band's
    edge (the band model leaves them out). Each belongs to the box it is
    nearest, if within ``edge_mm``, and counts there as a soft probe (the truth
    counts edges as soft) and for the other bands as a constraint: a band
    through a probe on its edge cannot turn away from it.

    Boxes whose soft probes one band explains better than two
    (:func:`_merge_groups`: the evidence of each hypothesis, exact volumes)
    share one posterior: a band found at both ends by two exploration lines
    is one band, not two bands that must each stop short of the other's probes.

    With ``error_rate`` > 0 and ``cell_mm`` (the width of a probe's cell), a
    box whose only readings are edge probes weighs its band against "they are
    wrong and there is no band" (:func:`.band_posterior.edge_terms`), instead
    of keeping P = 1 inside the box.

    With ``error_rate`` > 0 and the grid's ``shape`` (rows, columns), the soft
    probes of a cluster no box fits (a component of the fallback region) are a
    group too: one wrong hard reading amid a band's soft ones leaves no box
    with no probe inside, but a band with that one reading wrong may explain
    them. Their posterior replaces the component where some hypothesis has
    volume; else the component stays.
    """
    X, y, level, region, fits, on_edge = r.X, r.y, r.level, r.region, r.fits, r.on_edge
    fam = prior.family
    min_band_mm, max_band_mm, max_angle_deg = fam.min_band_mm, fam.max_band_mm, fam.max_angle_deg
    edge_mm, error_rate, band_rate, cell_mm = prior.edge_mm, prior.error_rate, prior.band_rate, prior.cell_mm
    step = prior.step_deg
    loose = _loose_clusters(grid, X, y >= level, region, fits, shape) if error_rate > 0 else []
    lo, hi = grid.min(0), grid.max(0)
    if at is not None:
        at = np.asarray(at, dtype=int)
        grid, region = grid[at], region[at]
        loose = [(comp[at], mine) for comp, mine in loose]
    if not loose and (not fits or not any(f is not None for f in fits)):
        return region.astype(float)
    E = np.zeros((0, 2)) if on_edge is None else np.asarray(on_edge, dtype=float).reshape(-1, 2)
    owner = np.full(len(E), -1)
    if len(E) and any(f is not None for f in fits):
        sd = np.array([box_sd(E, f[0], f[1]) if f is not None else np.full(len(E), np.inf) for f in fits])
        owner = np.where(sd.min(0) <= edge_mm, sd.argmin(0), -1)
    soft = y >= level
    boxes = np.zeros(len(grid), dtype=bool)
    for f in fits:
        if f is not None:
            boxes |= in_box(grid, f[0], f[1])
    rest = region & ~boxes
    for comp, _ in loose:
        rest &= ~comp
    P = rest.astype(float)
    space = BandSpace(lo, hi, fam, step)
    groups = []          # per fitted box: [its index], its soft probes, its edge probes, points just beyond those
    E_out = np.zeros_like(E)
    for j, f in enumerate(fits):
        if f is None:
            continue
        mine = soft & in_box(X, f[0], f[1], tol_mm=1e-6)
        groups.append(([j], mine, owner == j, _just_outside(E[owner == j], f[0], f[1])))
        E_out[owner == j] = groups[-1][3]
    for k, (_, mine) in enumerate(loose):   # ids below 0: the loose clusters
        groups.append(([-1 - k], mine, np.zeros(len(E), dtype=bool), np.zeros((0, 2))))

    def parts(g):
        """A group's soft probes (with its edge probes) and its constraints (every other probe)."""
        return np.vstack([X[g[1]], E[g[2]]]), np.vstack([X[~g[1]], E[(owner >= 0) & ~g[2]], g[3]])

    cache: dict = {}
    memo: dict = {}

    doubt_edges = error_rate > 0 and cell_mm is not None

    def terms(g, merge: bool = False):
        """The group's hypotheses when one reading may be wrong (:func:`.band_posterior.robust_terms`);
        for the merge evidence only a wrong hard reading between them (dropping a group's only
        soft reading is the no-band hypothesis, not a merge)."""
        key = (g[1].tobytes(), g[2].tobytes(), merge)
        if key not in cache and doubt_edges and not g[1].any():
            cache[key] = edge_terms(X[g[1]], X[~g[1] & ~soft],
                                    Fixed(C=np.vstack([X[~g[1] & soft], E[(owner >= 0) & ~g[2]]]), E=E[g[2]],
                                          E_out=E_out[g[2]]),
                                    space, Rates(error_rate, band_rate), _EDGE_STEP_MM / cell_mm, memo=memo)
        if key not in cache:
            cache[key] = robust_terms(X[g[1]], X[~g[1] & ~soft],
                                      Fixed(C=np.vstack([X[~g[1] & soft], E[(owner >= 0) & ~g[2]]]), E=E[g[2]],
                                            E_out=E_out[g[2]]),
                                      space, Rates(error_rate, 0.0 if merge else band_rate), soft=not merge, memo=memo)
        return cache[key]

    def vol(g):
        if not g[1].any():
            return 0.0
        if error_rate > 0:
            return float(sum(t[0] for t in terms(g, merge=True)))
        return band_volume(*parts(g), lo, hi, min_band_mm, max_band_mm, max_angle_deg, step)

    groups = _merge_groups(groups, vol, prior_volume(lo, hi, min_band_mm, max_band_mm, max_angle_deg, step),
                           X if error_rate > 0 else None)
    for g in groups:
        if doubt_edges and (g[1].any() or g[2].any()):
            Pb = robust_posterior(grid, terms(g), lo, hi, fam, step)
        elif not g[1].any():
            Pb = None
        elif error_rate > 0:
            Pb = robust_posterior(grid, terms(g), lo, hi, fam, step)
        else:
            Pb = band_posterior(grid, *parts(g), lo, hi, fam, step)[0]
        if Pb is None:
            Pb = np.zeros(len(grid))
            for j in g[0]:
                Pb = np.maximum(Pb, in_box(grid, fits[j][0], fits[j][1]) if j >= 0 else loose[-1 - j][0])
        P = np.maximum(P, Pb)
    return P
