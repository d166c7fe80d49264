"""Quality and energy metrics, and the incision recommendation.

Precision, recall and F1 compare the estimated region {μ ≥ h} with the true
region {S ≥ h} on the grid. The incision recommendation turns the estimated
region into ranked soft zones (connected components) with a cut point.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import ndimage
from scipy.special import ndtr

__all__ = ["Incision", "Zone", "incision_zones", "prf1"]


def prf1(estimated: np.ndarray, truth: np.ndarray, where: np.ndarray | None = None) -> tuple[float, float, float]:
    """Precision, recall, F1 of boolean masks (optionally restricted to ``where``).

    An empty estimate has precision 0; an empty truth recall 0; F1 is 0 when
    precision + recall is 0 (no division by zero).
    """
    est = np.asarray(estimated, dtype=bool)
    tru = np.asarray(truth, dtype=bool)
    if where is not None:
        est, tru = est[where], tru[where]
    tp = float(np.sum(est & tru))
    n_est, n_true = float(np.sum(est)), float(np.sum(tru))
    p = tp / n_est if n_est else 0.0
    r = tp / n_true if n_true else 0.0
    f = 2 * p * r / (p + r) if p + r > 0 else 0.0
    return p, r, f


@dataclass
class Zone:
    """One soft zone: a connected component of the estimated region.

    ``centroid_mm`` (x, y); ``extent_mm`` [x_min, x_max, y_min, y_max] of its
    grid points; ``length_mm``/``width_mm`` along its principal axes;
    ``area_mm2``; ``confidence`` = mean P(soft) = mean Φ((μ − h)/σ) over it;
    ``cut_mm`` the zone's point farthest from its boundary, with
    ``cut_clearance_mm`` that distance and ``cut_confidence`` P(soft) there.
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

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Incision:
    """Ranked zones; ``best`` is the recommended one (or None without any zone)."""

    zones: list[Zone]

    @property
    def best(self) -> Zone | None:
        return self.zones[0] if self.zones else None

    def to_dict(self) -> dict:
        b = self.best
        return {
            "recommended": None if b is None else {
                "zone": b.rank, "cut_mm": b.cut_mm, "confidence": b.cut_confidence,
                "zone_confidence": b.confidence, "clearance_mm": b.cut_clearance_mm,
            },
            "zones": [z.to_dict() for z in self.zones],
        }


def soft_probability(mu: np.ndarray, sigma: np.ndarray, level: float) -> np.ndarray:
    """P(S(x) ≥ h) under the posterior; σ = 0 gives 0 or 1."""
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (np.asarray(mu) - level) / np.asarray(sigma)
    z = np.where(np.asarray(sigma) > 0, z, np.where(np.asarray(mu) >= level, np.inf, -np.inf))
    return ndtr(z)


def incision_zones(
    mask: np.ndarray,
    mu: np.ndarray,
    sigma: np.ndarray,
    level: float,
    axes: tuple[np.ndarray, np.ndarray],
    min_area_mm2: float = 0.0,
) -> Incision:
    """Soft zones of a grid mask (ny x nx or flat), ranked best first.

    Zones are 8-connected components. Ranking: confidence x clearance — a
    zone is a good place to cut when it is surely soft and wide enough to
    keep the blade away from its edges. Zones under ``min_area_mm2`` are
    dropped.
    """
    xs, ys = axes
    shape = (len(ys), len(xs))
    m = np.asarray(mask, dtype=bool).reshape(shape)
    mu2 = np.asarray(mu, dtype=float).reshape(shape)
    sd2 = np.asarray(sigma, dtype=float).reshape(shape)
    dx = float(xs[1] - xs[0]) if len(xs) > 1 else 1.0
    dy = float(ys[1] - ys[0]) if len(ys) > 1 else 1.0
    labels, k = ndimage.label(m, structure=np.ones((3, 3), dtype=int))
    p_soft = soft_probability(mu2, sd2, level)
    # distance to the nearest point outside the region; the workspace edge counts as outside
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
            ev, evec = np.linalg.eigh(cov)
            proj = (np.column_stack([px, py]) - c) @ evec
            width, length = (proj.max(axis=0) - proj.min(axis=0) + np.array([dx, dy]))
        else:
            length = width = dx
        conf = float(p_soft[sel].mean())
        cl = np.where(sel, clearance, -1.0)
        j = int(np.argmax(cl))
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
            )
        )
    zones.sort(key=lambda z: (-(z.confidence * z.cut_clearance_mm), -z.area_mm2, z.centroid_mm))
    for i, z in enumerate(zones):
        z.rank = i + 1
    return Incision(zones)
