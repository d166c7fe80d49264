"""Small numerical helpers every layer shares: one definition each.

- :func:`sqdist`: squared distances (mm²) between two point sets;
- :func:`minmax_span` / :func:`normalize`: min-max normalisation with the one
  guard for a constant vector (normalises to 0, never NaN);
- :func:`nearest_grid_index`: the grid point nearest a point, with one tie rule;
- :func:`blas_threads`: limit BLAS threads for a block of code.
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

import numpy as np

__all__ = ["blas_threads", "minmax_span", "nearest_grid_index", "normalize", "sqdist"]

#: relative size below which a span counts as zero (a constant vector)
SPAN_REL = 1e-15


def sqdist(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Squared distances (len(A) x len(B)) between point sets A, B (n x d); never negative."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    d2 = (
        np.sum(A * A, axis=1)[:, None]
        + np.sum(B * B, axis=1)[None, :]
        - 2.0 * A @ B.T
    )
    return np.maximum(d2, 0.0)


def minmax_span(v: np.ndarray) -> tuple[float, float]:
    """``(min, max − min)`` of ``v``; the span is 0.0 when ``v`` is constant (to relative 1e-15)."""
    lo, hi = float(np.min(v)), float(np.max(v))
    span = hi - lo
    if not span > SPAN_REL * max(1.0, abs(hi), abs(lo)):
        return lo, 0.0
    return lo, span


def normalize(v: np.ndarray, at: np.ndarray | None = None) -> np.ndarray:
    """Min-max normalisation to [0, 1]; a constant vector maps to 0 (never NaN).

    The minimum and maximum are always those of all of ``v``; ``at`` (indices)
    returns only those entries, so a solver that scores a feasible subset
    keeps the whole grid's normalisation.
    """
    v = np.asarray(v, dtype=float)
    lo, span = minmax_span(v)
    sub = v if at is None else v[at]
    if span == 0.0:
        return np.zeros(sub.shape)
    return (sub - lo) / span


def nearest_grid_index(point_mm: Any, origin_mm: Any, spacing_mm: float, shape: tuple[int, int]) -> int:
    """Index of the grid point nearest ``point_mm`` on a regular grid, x fastest.

    The grid starts at ``origin_mm`` (its first point), has ``spacing_mm``
    between neighbours and ``shape`` (ny, nx); points outside clamp to the
    border. Tie rule: a point half-way between two grid lines (to 1e-9 of a
    spacing) goes to the lower index.
    """
    ny, nx = shape
    x, y = (float(a) for a in np.asarray(point_mm, dtype=float).reshape(2))
    x0, y0 = (float(a) for a in np.asarray(origin_mm, dtype=float).reshape(2))
    ix = int(np.clip(math.floor((x - x0) / spacing_mm + 0.5 - 1e-9), 0, nx - 1))
    iy = int(np.clip(math.floor((y - y0) / spacing_mm + 0.5 - 1e-9), 0, ny - 1))
    return iy * nx + ix


_BLAS: Any = None  # threadpoolctl controller, built on first use (False: not installed)


def blas_threads(n: int | None, user_api: str | None = "blas") -> contextlib.AbstractContextManager:
    """Limit BLAS to ``n`` threads while the returned context is open (no-op for None).

    The linear algebra of a step is small (a matrix-vector product of n x N,
    triangular solves of n x n); a multi-threaded BLAS on a busy machine runs
    it many times slower than one thread (benchmarks/bench_planner.py).
    Results do not depend on the thread count. The limit applies as soon as
    this is called; a worker process may keep it for its whole life.
    ``user_api=None`` limits every thread pool threadpoolctl knows (BLAS and
    OpenMP). Without threadpoolctl installed it does nothing.
    """
    global _BLAS
    if n is None:
        return contextlib.nullcontext()
    if _BLAS is None:
        try:
            from threadpoolctl import ThreadpoolController

            _BLAS = ThreadpoolController()
        except ImportError:  # optional
            _BLAS = False
    if _BLAS is False:
        return contextlib.nullcontext()
    return _BLAS.limit(limits=int(n), user_api=user_api)
