"""What the readings' noise means for the band model: which readings are edge readings, and how
often a reading lies on the wrong side of the level.

Why: the band model reads each probe as soft (y ≥ h), hard, or, near the level, as a probe on an
edge (a noise-free probe on an edge reads the level itself; the band's boundary is then made to
pass through it). With noise σ a reading of a class falls near the level too: at σ = 0.3 of the
soft/hard contrast c, a fifth of them lie within c/4 of it, and taken for edges they drag box
sides through themselves; and one in twenty falls on the wrong side of the level, where a hard
reading inside a band stops its box from fitting. So, with σ the noise the GP is told:

- a reading near the level is an edge reading only where an edge is the likelier source of it
  than the class on its side, given how common edge readings are among these readings
  (:func:`edge_clear`). Without noise nothing changes; where a planner pins edges on a grid that
  edges follow, edge readings stay common and are kept; where they are rare, noise soon makes
  every near-level reading a class reading;
- the readings' wrong-side rate, Φ(−c / 2σ) (:func:`wrong_side_rate`), is a reading error rate
  for the band posterior. Below :data:`MIN_RATE` (under one wrong reading in a thousand, c/σ
  above about 6.2; σ = 0.1 of the contrast gives 3e-7) it is taken as none, so modest noise keeps
  the exact posterior.

Units: the readings' own.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["EM_ROUNDS", "MAX_RATE", "MIN_CLASS", "MIN_RATE", "class_mixture", "edge_clear", "reading_noise_std",
           "wrong_side_rate"]

#: a wrong-side rate below this is taken as none
MIN_RATE: float = 1e-3
#: the largest rate taken (readings this noisy say little of any band)
MAX_RATE: float = 0.25
#: EM rounds of the mixture (its shares settle within a few; 30 is ample for 1500 readings)
EM_ROUNDS: int = 30
#: readings a side of the level needs before its class value is estimated
MIN_CLASS: int = 5


def reading_noise_std(s) -> float:
    """σ of the readings of ``s`` (a StepState or RegionData): the noise std the GP is told, a
    RegionData's ``noise_std`` or the square root of a StepState's GP ``noise_var``. (The readings'
    own spread is no substitute: where edge readings outnumber a class's own, they are that
    spread.)"""
    n = getattr(s, "noise_std", None)
    if n is None:
        n = math.sqrt(max(float(getattr(s.gp, "noise_var", 0.0)), 0.0))
    return float(n) if math.isfinite(float(n)) else 0.0


def class_mixture(y: np.ndarray, level: float, sigma: float) -> tuple[tuple[float, float], np.ndarray] | None:
    """The hard and soft class values and the shares of hard, edge and soft readings:
    ((lo, hi), w (3,)), a mixture of three Gaussians of std ``sigma`` at lo, the level and hi
    fitted to ``y`` by EM (the level fixed: an edge reading is the level plus noise), started
    from the readings' 10th percentile below the level and 90th above it. Edge readings may
    outnumber a class's own where a planner pins edges; the mixture gives them their own
    component, so they move neither class value. A σ below 1e-9 of the readings' range is
    taken as that (noise-free readings; the squares stay finite). None while a side has fewer
    than :data:`MIN_CLASS` readings, a reading is not finite, or a class value is not clear of
    the level. Fitted once per readings, level and σ (a step asks for it several times)."""
    y = np.asarray(y, dtype=float)
    return _mixture(y.tobytes(), float(level), float(sigma))


@lru_cache(maxsize=16)
def _mixture(yb: bytes, level: float, sigma: float):
    y = np.frombuffer(yb, dtype=float)
    S, H = y[y >= level], y[y < level]
    if len(S) < MIN_CLASS or len(H) < MIN_CLASS or not sigma > 0 or not np.isfinite(y).all():
        return None
    sigma = max(sigma, 1e-9 * float(y.max() - y.min()), 1e-300)
    mu = np.array([np.quantile(H, 0.1), level, np.quantile(S, 0.9)])
    w = np.full(3, 1.0 / 3.0)
    col = y[:, None]
    with np.errstate(over="ignore", under="ignore"):
        for _ in range(EM_ROUNDS):
            a = -0.5 * ((col - mu[None, :]) / sigma) ** 2 + np.log(w)
            r = np.exp(a - a.max(axis=1, keepdims=True))
            r /= r.sum(axis=1, keepdims=True)
            n = r.sum(axis=0)
            w = np.maximum(n / len(y), 1e-3)
            w /= w.sum()
            for k in (0, 2):
                if n[k] > 0:
                    mu[k] = float((r[:, k] * y).sum() / n[k])
    if not (np.isfinite(mu).all() and np.isfinite(w).all()):
        return None
    lo, hi = float(mu[0]), float(mu[2])
    if not (lo < level - 1e-12 and hi > level + 1e-12):
        return None
    return (lo, hi), w


def edge_clear(y: np.ndarray, level: float, sigma: float) -> np.ndarray:
    """Readings (n,) that noise ``sigma`` still lets be edge readings: on each side of the level,
    nearer it than the point where an edge reading becomes less likely than a reading of that
    side's class, given the shares of the three (:func:`class_mixture`): d/2 + σ² ln(w_edge /
    w_class) / d from the level, d the class value's distance from it. Without noise that is d/2
    (the band model's own quarter of the contrast); where edge readings are rare it shrinks, to
    nothing once noise is large. Every reading without noise or class values."""
    y = np.asarray(y, dtype=float)
    fit = class_mixture(y, level, sigma)
    if fit is None:
        return np.ones(len(y), dtype=bool)
    (lo, hi), w = fit
    dh, ds = level - lo, hi - level
    below = 0.5 * dh + sigma ** 2 * math.log(w[1] / w[0]) / dh
    above = 0.5 * ds + sigma ** 2 * math.log(w[1] / w[2]) / ds
    t = y - level
    return (t >= -below) & (t <= above)


def wrong_side_rate(y: np.ndarray, level: float, sigma: float) -> float:
    """Φ(−c / 2σ), c the contrast of the class values (:func:`class_mixture`): the chance a
    reading of a class lies beyond the level midway between them; 0 below :data:`MIN_RATE` (at
    most :data:`MAX_RATE`), without noise, or without class values."""
    fit = class_mixture(y, level, sigma)
    if fit is None:
        return 0.0
    c = fit[0][1] - fit[0][0]
    rate = 0.5 * math.erfc(c / (2.0 * sigma) / math.sqrt(2.0))
    return min(rate, MAX_RATE) if rate >= MIN_RATE else 0.0
