"""The robust statistics the outlier screen judges readings by (:mod:`rasec_opt.screen`).

Medians and median absolute deviations only, so that a good share of wrong
readings does not move them, and scale-free: positive affine maps of the
readings change no verdict. ``loo_prediction`` is the exact leave-one-out
posterior of a GP at each of its probes.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

from .gp import GridGP

__all__ = ["class_values", "contrast_shown", "half_contrast", "loo_prediction", "never_repeats"]


def half_contrast(y: np.ndarray, h: float, min_side: int = 3) -> float:
    """Median distance of the readings from the level — about |λ − γ|/2 for clean two-class
    data — or half the distance between the medians of the readings above and below h if
    larger (early on, when in-between readings at an edge can be half of them) and both
    sides have ``min_side`` readings. Medians only: a wrong reading in the record does not
    move it (not even a lone spike on one side of h)."""
    y = np.asarray(y, dtype=float)
    if not len(y):
        return 0.0
    c = float(np.median(np.abs(y - h)))
    soft = y >= h
    if soft.sum() >= min_side and (~soft).sum() >= min_side:
        c = max(c, 0.5 * float(np.median(y[soft]) - np.median(y[~soft])))
    return c


def contrast_shown(y: np.ndarray, h: float, ratio: float = 10.0, min_readings: int = 5) -> bool:
    """The readings show two classes about the level h: the medians of the readings at or above h
    and below h lie more than ``ratio`` noise-σ apart (σ: 1.4826 × the median absolute deviation
    of every reading from its side's median: robust to in-between readings, edges, as long as
    they are fewer than half), with at least ``min_readings`` readings.

    A level taken from the readings themselves (the adaptive level, their mid-range) lies inside
    the one class a record of one tissue holds: there the half-contrast is the sensor's noise,
    and every judgement made against it ("in between", "a spike", "disagrees") is a judgement of
    noise. Scale-free: positive affine maps of the readings do not change it."""
    y = np.asarray(y, dtype=float)
    soft = y >= h
    if len(y) < min_readings or soft.all() or not soft.any():
        return False
    ms, mh = float(np.median(y[soft])), float(np.median(y[~soft]))
    dev = np.r_[np.abs(y[soft] - ms), np.abs(y[~soft] - mh)]
    return bool(ms - mh > ratio * 1.4826 * float(np.median(dev)))


def class_values(y: np.ndarray, h: float, min_class: int = 3) -> tuple[float, float, float] | None:
    """The two classes' typical readings and the readings' noise, robustly: the medians of the
    readings at or above h and below h, and the pooled median absolute deviation from them
    (× 1.4826: a std for Gaussian noise). None while a class has fewer than ``min_class``.

    In-between readings (edges, partial contacts) would pull a class median towards h and
    distort the noise; so each side keeps only its readings at least halfway from h to the
    side's median, and the medians and the noise are taken of what is left. Clean two-class
    readings lose nothing, in-between readings, as long as they are fewer than a side's own,
    do not move it, and neither do values beyond it (the median anchors the trim)."""
    y = np.asarray(y, dtype=float)
    soft = y >= h
    if soft.sum() < min_class or (~soft).sum() < min_class:
        return None
    S, H = y[soft], y[~soft]
    S, H = S[S >= 0.5 * (h + np.median(S))], H[H <= 0.5 * (h + np.median(H))]
    lam, gam = float(np.median(S)), float(np.median(H))
    dev = np.r_[np.abs(S - lam), np.abs(H - gam)]
    return lam, gam, 1.4826 * float(np.median(dev))


def never_repeats(told: np.ndarray, min_readings: int = 3) -> bool:
    """The sensor's readings never repeat exactly (a noisy, unquantised record): the told
    readings, apart from exact zeros and exact repeats of the one before (the very readings a
    stuck or lost contact gives), are all different, and there are at least ``min_readings``."""
    v = np.asarray(told, dtype=float)
    keep = v != 0.0
    keep[1:] &= v[1:] != v[:-1]
    v = v[keep]
    return len(v) >= min_readings and len(np.unique(v)) == len(v)


def loo_prediction(gp: GridGP) -> tuple[np.ndarray, np.ndarray]:
    """Leave-one-out posterior mean and std (with the model noise) at every probe of ``gp``.

    Exact for a GP: with K⁻¹ = (K + σ_n² I)⁻¹ and α = K⁻¹ (y − m₀),
    μ₋ᵢ = yᵢ − αᵢ / [K⁻¹]ᵢᵢ and σ²₋ᵢ = 1 / [K⁻¹]ᵢᵢ.
    """
    n = gp.n
    if n == 0:
        return np.zeros(0), np.zeros(0)
    Li = solve_triangular(gp.L, np.eye(n), lower=True, check_finite=False)
    dinv = np.sum(Li * Li, axis=0)
    alpha, _ = gp.weights()
    return gp.y - alpha / dinv, np.sqrt(1.0 / dinv)
