"""Small numerical helpers every layer shares: one definition each.

- :func:`sqdist`: squared distances (mm²) between two point sets;
- :func:`nearest_sqdist`: each point's squared distance (mm²) to the nearest of a set, exactly;
- :func:`minmax_span` / :func:`normalize`: min-max normalisation with the one
  guard for a constant vector (normalises to 0, never NaN);
- :func:`nearest_grid_index`: the grid point nearest a point, with one tie rule;
- :func:`blas_threads`: limit BLAS threads for a block of code;
- :class:`VectorLayout`: named blocks of a flat vector (an NLP's parameters).
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

import numpy as np

__all__ = ["VectorLayout", "blas_threads", "minmax_span", "nearest_grid_index", "nearest_sqdist", "normal_cdf", "normalize",
           "sqdist"]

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


def nearest_sqdist(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Each point of ``P`` (N x 2)'s squared distance (mm²) to its nearest point of ``X`` (m ≥ 1
    x 2), as dx² + dy² (exact where :func:`sqdist`'s expanded form rounds: for thresholds)."""
    dx = P[:, 0, None] - X[None, :, 0]
    dy = P[:, 1, None] - X[None, :, 1]
    return (dx * dx + dy * dy).min(1)


def normal_cdf(z: Any) -> np.ndarray:
    """Φ(z), the standard normal CDF, elementwise (scipy's ``ndtr``).

    The one place the library reaches scipy.special; it is imported on first use.
    """
    from scipy.special import ndtr

    return ndtr(z)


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
    x, y = np.asarray(point_mm, dtype=float).reshape(2).tolist()
    x0, y0 = np.asarray(origin_mm, dtype=float).reshape(2).tolist()
    # plain int arithmetic: np.clip on Python ints costs ~10 µs, and this runs dozens of times a step
    ix = min(max(math.floor((x - x0) / spacing_mm + 0.5 - 1e-9), 0), nx - 1)
    iy = min(max(math.floor((y - y0) / spacing_mm + 0.5 - 1e-9), 0), ny - 1)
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


class VectorLayout:
    """Named blocks of a flat vector, in one declared order: the one source of truth for
    where each block sits (an NLP's parameter vector, its constraint rows).

    >>> lay = VectorLayout(("level", 1), ("x_prev_mm", 2))
    >>> lay.size, lay["x_prev_mm"]
    (3, slice(1, 3, None))
    >>> lay.pack(level=0.5, x_prev_mm=[1.0, 2.0]).tolist()
    [0.5, 1.0, 2.0]
    """

    def __init__(self, *blocks: tuple[str, int]):
        self.blocks = tuple((str(n), int(k)) for n, k in blocks)
        self._slices: dict[str, slice] = {}
        at = 0
        for name, k in self.blocks:
            if name in self._slices or k < 0:
                raise ValueError(f"VectorLayout: block {name!r} repeated or of negative size {k}")
            self._slices[name] = slice(at, at + k)
            at += k
        self.size = at

    def __getitem__(self, name: str) -> slice:
        return self._slices[name]

    def index(self, name: str) -> int:
        """Position of a one-element block."""
        sl = self._slices[name]
        if sl.stop - sl.start != 1:
            raise ValueError(f"VectorLayout: block {name!r} has {sl.stop - sl.start} elements, not one")
        return sl.start

    def split(self, vec: Any) -> dict[str, Any]:
        """Each block of ``vec`` (a numpy array or a CasADi symbol) by name."""
        return {name: vec[sl] for name, sl in self._slices.items()}

    def pack(self, **values: Any) -> np.ndarray:
        """A float vector from every block's values (each given exactly once)."""
        missing = sorted(set(self._slices) - set(values))
        extra = sorted(set(values) - set(self._slices))
        if missing or extra:
            raise ValueError(f"VectorLayout.pack: missing {missing}, unknown {extra}")
        out = np.zeros(self.size)
        for name, sl in self._slices.items():
            v = np.asarray(values[name], dtype=float).ravel()
            if v.size != sl.stop - sl.start:
                raise ValueError(f"VectorLayout.pack: {name}: expected {sl.stop - sl.start} values, got {v.size}")
            out[sl] = v
        return out
