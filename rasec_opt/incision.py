"""The incision recommendation: soft zones of the estimated region, ranked.

The estimated region {μ ≥ h} becomes connected soft zones, each with its
extent (mm), its confidence P(soft) and a cut point; the zones are ranked by
:func:`incision_zones`. The planner reports them from :meth:`Planner.estimate`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .numerics import normal_cdf

__all__ = ["MIN_CUT_CONFIDENCE", "MIN_SIDE_READINGS", "Incision", "Zone", "evidence_cap", "incision_zones",
           "recommend", "soft_probability"]

#: A cut is recommended only where P(soft) is above this (0.5 is a coin toss:
#: what an empty or uninformed map says everywhere).
MIN_CUT_CONFIDENCE = 0.6
#: A cut needs at least this many readings on each side of the level (soft, and hard).
MIN_SIDE_READINGS = 2


@dataclass
class Zone:
    """One soft zone: a connected component of the estimated region.

    ``centroid_mm`` (x, y) — for a non-convex zone it may lie outside the
    zone; ``extent_mm`` [x_min, x_max, y_min, y_max] of its grid points;
    ``length_mm``/``width_mm`` along its principal axes; ``area_mm2``;
    ``confidence`` = mean P(soft) = mean Φ((μ − h)/σ) over it; ``cut_mm`` the
    recommended cut point — the zone's grid point farthest from its boundary
    (nearest the centroid among equally deep points), always inside the zone —
    with ``cut_clearance_mm`` that distance and ``cut_confidence`` P(soft)
    there; ``score`` the ranking score (see :func:`incision_zones`).
    """

    rank: int
    centroid_mm: list[float]
    extent_mm: list[float]
    length_mm: float
    width_mm: float
    area_mm2: float
    confidence: float
    cut_mm: list[float]
    cut_clearance_mm: float
    cut_confidence: float
    score: float = 0.0

    def to_dict(self) -> dict:
        """JSON-able form of this zone (mm, mm², probabilities)."""
        return asdict(self)


@dataclass
class Incision:
    """Ranked zones; ``best`` the recommended one, or None with ``reason`` saying why.

    No cut is recommended without a soft zone, and (see :func:`recommend`)
    none with fewer than two soft (or hard) readings or when P(soft) at the best
    cut, capped by the evidence, is not above ``min_cut_confidence``: a
    degenerate, empty or barely probed model gives no advice.
    """

    zones: list[Zone]
    safe_clearance_mm: float = 2.0
    reason: str | None = None
    min_cut_confidence: float = MIN_CUT_CONFIDENCE

    @property
    def best(self) -> Zone | None:
        """The rank-1 zone (where to cut), or ``None`` when no zone is safe to cut (``reason`` says why)."""
        return self.zones[0] if (self.zones and self.reason is None) else None

    def to_dict(self) -> dict:
        """JSON-able form, as in ``rasec-opt run --json`` under ``"incision"``."""
        b = self.best
        return {
            "reason": self.reason if b is None else None,
            "min_cut_confidence": self.min_cut_confidence,
            "recommended": None if b is None else {
                "zone": b.rank, "cut_mm": b.cut_mm, "confidence": b.cut_confidence,
                "zone_confidence": b.confidence, "clearance_mm": b.cut_clearance_mm,
                "score": b.score,
            },
            "ranking": "score = zone confidence x min(1, clearance / safe_clearance_mm)",
            "safe_clearance_mm": self.safe_clearance_mm,
            "zones": [z.to_dict() for z in self.zones],
        }


def soft_probability(mu: np.ndarray, sigma: np.ndarray, level: float) -> np.ndarray:
    """P(S(x) ≥ h) = Φ((μ − h)/σ) under the posterior; σ = 0 gives 0 or 1."""
    mu = np.asarray(mu, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # a subnormal σ: z is ±inf, P 0 or 1
        z = (mu - level) / sigma
    z = np.where(sigma > 0, z, np.where(mu >= level, np.inf, -np.inf))
    return normal_cdf(z)


def incision_zones(
    mask: np.ndarray,
    mu: np.ndarray,
    sigma: np.ndarray,
    level: float,
    axes: tuple[np.ndarray, np.ndarray],
    min_area_mm2: float = 0.0,
    safe_clearance_mm: float = 2.0,
) -> Incision:
    """Soft zones of a grid mask (ny x nx or flat), ranked best first.

    Zones are 8-connected components of ``mask``; zones under
    ``min_area_mm2`` are dropped. Each zone's cut point is its grid point
    farthest from the zone's boundary (the workspace edge counts as boundary:
    the tissue beyond it is unknown), ties going to the point nearest the
    centroid, then to the lowest grid index.

    Ranking rule::

        score = confidence × min(1, clearance / safe_clearance_mm)

    with ``confidence`` the zone's mean P(soft) and ``clearance`` the cut
    point's distance to the boundary. A zone is a good place to cut when it is
    surely soft; once the blade has ``safe_clearance_mm`` of soft tissue on
    every side, more width earns nothing (so a wide, unexplored zone at
    P(soft) ≈ 0.5 never beats a narrower zone that the probes have confirmed),
    while a zone too narrow for that margin is discounted in proportion.
    Equal scores: larger clearance, then larger area, then lower centroid
    (y, then x) first.
    """
    xs, ys = (np.asarray(a, dtype=float) for a in axes)
    shape = (len(ys), len(xs))
    m = np.asarray(mask, dtype=bool).reshape(shape)
    mu2 = np.asarray(mu, dtype=float).reshape(shape)
    sd2 = np.asarray(sigma, dtype=float).reshape(shape)
    if not safe_clearance_mm > 0:
        raise ValueError(f"safe_clearance_mm: expected > 0, got {safe_clearance_mm}")
    dx = float(xs[1] - xs[0]) if len(xs) > 1 else 1.0
    dy = float(ys[1] - ys[0]) if len(ys) > 1 else 1.0
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.25 s at import

    labels, k = ndimage.label(m, structure=np.ones((3, 3), dtype=int))
    p_soft = soft_probability(mu2, sd2, level)
    # distance to the nearest point outside the region; beyond the workspace edge counts as outside
    padded = np.pad(m, 1, constant_values=False)
    clearance = ndimage.distance_transform_edt(padded, sampling=(dy, dx))[1:-1, 1:-1]
    X, Y = np.meshgrid(xs, ys)
    zones = []
    for lab in range(1, k + 1):
        sel = labels == lab
        area = float(sel.sum()) * dx * dy
        if area < min_area_mm2:
            continue
        px, py = X[sel], Y[sel]
        c = np.array([px.mean(), py.mean()])
        if sel.sum() > 1:
            cov = np.cov(np.vstack([px, py]))
            _, evec = np.linalg.eigh(cov)
            proj = (np.column_stack([px, py]) - c) @ evec
            width, length = (proj.max(axis=0) - proj.min(axis=0) + np.array([dx, dy]))
        else:
            length, width = dx, dy
        conf = float(p_soft[sel].mean())
        cl_max = float(clearance[sel].max())
        deepest = np.flatnonzero((sel & (clearance >= cl_max - 1e-9)).ravel())
        d2 = (X.ravel()[deepest] - c[0]) ** 2 + (Y.ravel()[deepest] - c[1]) ** 2
        j = int(deepest[int(np.argmin(d2))])  # argmin: first (lowest index) among equals
        iy, ix = np.unravel_index(j, shape)
        zones.append(
            Zone(
                rank=0,
                centroid_mm=[float(c[0]), float(c[1])],
                extent_mm=[float(px.min()), float(px.max()), float(py.min()), float(py.max())],
                length_mm=float(max(length, width)),
                width_mm=float(min(length, width)),
                area_mm2=area,
                confidence=conf,
                cut_mm=[float(xs[ix]), float(ys[iy])],
                cut_clearance_mm=float(clearance[iy, ix]),
                cut_confidence=float(p_soft[iy, ix]),
                score=conf * min(1.0, float(clearance[iy, ix]) / safe_clearance_mm),
            )
        )
    zones.sort(key=lambda z: (-z.score, -z.cut_clearance_mm, -z.area_mm2, z.centroid_mm[1], z.centroid_mm[0]))
    for i, z in enumerate(zones):
        z.rank = i + 1
    return Incision(zones, float(safe_clearance_mm), None if zones else "no soft zone in the estimated map")


def evidence_cap(n_soft: int) -> float:
    """The most confidence ``n_soft`` agreeing soft readings can give a cut: (n + 1) / (n + 2).

    The posterior's P(soft) is conditional on its model (the noise, the kernel, no wrong reading);
    a soft reading right at the cut makes it 1.00 however few readings there are. Laplace's rule of
    succession bounds it by the evidence instead: 2 soft readings give at most 0.75, 10 give 0.92,
    and "1.00" (0.995 or more) takes 199.
    """
    n = max(int(n_soft), 0)
    return (n + 1) / (n + 2)


def recommend(inc: Incision, n_probes: int, n_soft: int,
              min_cut_confidence: float = MIN_CUT_CONFIDENCE, n_hard: int | None = None) -> Incision:
    """Withhold the cut (``best`` None, ``reason`` set) unless the data support it.

    A cut is recommended only when at least :data:`MIN_SIDE_READINGS` of the ``n_probes`` probes
    read soft (``n_soft``) and, when ``n_hard`` is given, as many read hard (a contrast shown
    twice on each side, not one reading that could be a spike), and P(soft) at the best zone's cut
    point is above ``min_cut_confidence``. Every zone's confidence (and score) is first capped by
    :func:`evidence_cap` of ``n_soft``. The zones stay listed either way.
    """
    inc.min_cut_confidence = float(min_cut_confidence)
    cap = evidence_cap(n_soft)
    for z in inc.zones:
        if z.cut_confidence > cap or z.confidence > cap:
            z.score *= min(1.0, cap / z.confidence) if z.confidence > 0 else 1.0
            z.confidence, z.cut_confidence = min(z.confidence, cap), min(z.cut_confidence, cap)
    if inc.reason is not None:
        return inc
    if n_probes == 0:
        inc.reason = "no probes yet"
    elif n_soft == 0:
        inc.reason = f"no probe read soft (0 of {n_probes})"
    elif n_soft < MIN_SIDE_READINGS:
        inc.reason = f"{n_soft} probe read soft; expected at least {MIN_SIDE_READINGS} before a cut"
    elif n_hard is not None and n_hard < MIN_SIDE_READINGS:
        inc.reason = (f"{n_hard} probe(s) read hard; expected at least {MIN_SIDE_READINGS} (a contrast) "
                      "before a cut")
    elif not inc.zones[0].cut_confidence > min_cut_confidence:
        inc.reason = (f"P(soft) at the best cut is {inc.zones[0].cut_confidence:.2f}, "
                      f"not above {min_cut_confidence:g}")
    return inc
