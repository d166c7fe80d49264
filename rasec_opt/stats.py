"""Summary statistics of seeded trials: the one place a mean ± std is computed.

Every table of the project (bench, reproduce, the studies, the figures' bands)
reports the spread over trials as the *sample* standard deviation, ``ddof = 1``
(the unbiased variance estimator), and a paired difference as its mean ± the
standard error ``sd(d, ddof=1) / sqrt(n)``. One trial has neither a standard
deviation nor a standard error (``nan``, ``null`` in JSON): the tables print
``n = 1`` in their place (:func:`plus_minus`) and give no verdict (:func:`verdict`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = ["DDOF", "NO_VERDICT", "mean_se", "mean_std", "paired_diff", "plus_minus", "std", "verdict"]

#: the delta degrees of freedom of every std the project reports
DDOF = 1

#: what :func:`verdict` says when there is no standard error to judge by (fewer than two trials)
NO_VERDICT = "no verdict"


def std(values: Iterable[float] | np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Sample standard deviation (``ddof = 1``); 0 for a single value (a figure's band of no width)."""
    v = np.asarray(values, dtype=float)
    n = v.size if axis is None else v.shape[axis]
    if n < 2:
        return 0.0 if axis is None else np.zeros(np.delete(v.shape, axis))
    s = v.std(axis=axis, ddof=DDOF)
    return float(s) if axis is None else s


def mean_std(values: Iterable[float] | np.ndarray) -> tuple[float, float]:
    """(mean, sample std with ``ddof = 1``) of the values; the std is ``nan`` below two values."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), (float(std(v)) if v.size >= 2 else math.nan)


def mean_se(values: Iterable[float] | np.ndarray) -> tuple[float, float]:
    """(mean, standard error ``sd(ddof = 1) / sqrt(n)``); the error is ``nan`` below two values."""
    v = np.asarray(values, dtype=float).ravel()
    if len(v) < 2:
        return (float(v.mean()) if len(v) else math.nan), math.nan
    return float(v.mean()), float(v.std(ddof=DDOF) / math.sqrt(len(v)))


def paired_diff(a: Iterable[float], b: Iterable[float]) -> tuple[float, float]:
    """Mean of ``a − b`` (paired by position, e.g. by seed) ± its standard error."""
    return mean_se(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def plus_minus(mean: float, spread: float, nd: int = 3, signed: bool = False) -> str:
    """``"0.873 ± 0.042"``; ``"0.873 (n = 1)"`` when there is no spread (fewer than two trials).

    ``spread`` is a std or a standard error from this module (``nan`` below two values);
    ``signed`` prints the mean with its sign (a difference).
    """
    if mean is None or not math.isfinite(mean):
        return "—"
    m = f"{mean:+.{nd}f}" if signed else f"{mean:.{nd}f}"
    if spread is None or not math.isfinite(spread):
        return f"{m} (n = 1)"
    return f"{m} ± {spread:.{nd}f}"


def verdict(diff: float, se: float) -> str:
    """"higher" / "lower" when ``diff`` exceeds two standard errors, else "no clear difference".

    With no standard error (fewer than two pairs) there is nothing to judge by:
    :data:`NO_VERDICT`. A standard error of exactly 0 (every pair differs by the same
    amount) judges by the sign.
    """
    if se is None or not math.isfinite(se) or diff is None or not math.isfinite(diff):
        return NO_VERDICT
    if se == 0:
        return "higher" if diff > 0 else ("lower" if diff < 0 else "equal")
    if diff > 2 * se:
        return "higher"
    if diff < -2 * se:
        return "lower"
    return "no clear difference"
