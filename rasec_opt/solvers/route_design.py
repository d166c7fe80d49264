"""Exploration designs for ``route``: candidate tours, costed on the robot's own metric.

Bands of the family are elongated along x (within ±20°), so a line crossing
them (roughly along y) finds every band it passes when probed every
``W`` mm (the smallest width), and such lines ``stretch`` mm apart miss none.
Three families of tours are built and each is costed as the robot would fly
it under the per-step limits: steps ``max(ceil(d / M), ceil(r / N))`` per
hop, travel d and base rotation r (the planar bearing, the UR5 shoulder pan):

* ``columns``: straight lines x = const, boustrophedon;
* ``spokes``: curves of constant base angle (lines through the planar base:
  no rotation at all along them), crossing y = 0 where the columns do;
* ``rows``: the staggered lattice (rows ``W`` apart, points 2.5 W apart,
  odd rows shifted), row by row: for robots whose cheap direction is x.

:func:`best_tour` returns the cheapest. Units: mm, degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..band_family import RING_FAMILY, BandFamily
from ..numerics import nearest_grid_index
from ..robots import rotation_deg

__all__ = ["TourCost", "TourFill", "TourGrid", "best_tour", "budget_cost", "designs", "move_steps", "tour_cost"]


def _nearest_index(grid: np.ndarray, shape: tuple[int, int], h: float, p: np.ndarray) -> int:
    return nearest_grid_index(p, grid[0], h, shape)


def designs(grid: np.ndarray, shape: tuple[int, int], h: float, beta: np.ndarray,
            min_band_mm=RING_FAMILY.min_band_mm, max_angle_deg: float = RING_FAMILY.max_angle_deg) -> dict[str, list[np.ndarray]]:
    """Candidate designs: name -> list of lines (grid index arrays, each ordered by increasing y or x)."""
    L, W = min_band_mm
    th = math.radians(max_angle_deg)
    stretch = max(W, L * math.cos(th) - W * math.sin(th))
    lo, hi = grid.min(axis=0), grid.max(axis=0)
    cx = 0.5 * (lo[0] + hi[0])
    # lines snap to the grid: a band narrower than its spacing (6 mm on a 10 m grid, or min_width_mm
    # = 1e-6) probed every W mm asked for billions of points, so W is at least one spacing
    W = max(W, h)
    ys = np.arange(lo[1] + 0.5 * W, hi[1] - 0.5 * W + 1e-9, W)
    ys = ys + 0.5 * ((hi[1] - 0.5 * W) - ys[-1]) if len(ys) else ys
    ny, nx = shape
    B = beta.reshape(ny, nx)
    xs_row = grid[:nx, 0]
    out: dict[str, list[np.ndarray]] = {}
    span = hi[0] - lo[0]
    for n in (1, 2, 3, 4):
        gap = min(stretch, (span - 2.0) / n)
        cs = cx + (np.arange(n) - 0.5 * (n - 1)) * gap
        cols = [np.array([_nearest_index(grid, shape, h, np.array([c, y])) for y in ys]) for c in cs]
        out[f"columns{n}"] = cols
        spokes = []
        jm = int(np.argmin(np.abs(grid[::nx, 1] - 0.5 * (lo[1] + hi[1]))))
        for c in cs:
            b0 = float(np.interp(c, xs_row, B[jm]))
            pts = []
            for y in ys:
                j = int(np.argmin(np.abs(grid[::nx, 1] - y)))
                row = B[j]
                inc = row[-1] >= row[0]
                if not (min(row[0], row[-1]) <= b0 <= max(row[0], row[-1])):
                    continue
                x = float(np.interp(b0, row, xs_row) if inc else np.interp(b0, row[::-1], xs_row[::-1]))
                pts.append(_nearest_index(grid, shape, h, np.array([x, y])))
            if pts:
                spokes.append(np.array(pts))
        out[f"spokes{n}"] = spokes
    # the staggered lattice, row by row
    dx = 2.5 * W
    rows = []
    for k, y in enumerate(ys):
        x = np.arange(lo[0] + 0.5 * (dx / 2) + (dx / 2) * (k % 2), hi[0] + 1e-9, dx)
        rows.append(np.array([_nearest_index(grid, shape, h, np.array([xx, y])) for xx in x]))
    out["rows"] = rows
    return out


def tour_cost(order: np.ndarray, start: int, grid: np.ndarray, beta: np.ndarray, M: float,
              N: float) -> tuple[float, float, float]:
    """(steps, travel mm, rotation deg) of visiting ``order`` from grid index ``start``."""
    path = np.concatenate([[start], order]).astype(int)
    P = grid[path]
    d = np.hypot(*np.diff(P, axis=0).T)
    r = rotation_deg(beta[path[:-1]], beta[path[1:]])
    steps = np.maximum(np.ceil(d / M - 1e-9) if math.isfinite(M) else (d > 0),
                       np.ceil(r / N - 1e-9) if math.isfinite(N) else (r > 0))
    return float(np.maximum(steps, 1).sum()), float(d.sum()), float(r.sum())


def _boustrophedon(lines: list[np.ndarray], start: int, grid, beta, M, N, w_d, w_r):
    """The cheapest boustrophedon over ``lines``: either line order, either first direction."""
    best = None
    for seq in (lines, lines[::-1]):
        for flip in (False, True):
            parts = []
            for k, ln in enumerate(seq):
                parts.append(ln[::-1] if (k % 2 == 1) != flip else ln)
            order = np.concatenate(parts) if parts else np.zeros(0, int)
            st, d, r = tour_cost(order, start, grid, beta, M, N)
            c = st + w_d * d + w_r * r
            if best is None or c < best[0]:
                best = (c, order, st, d, r)
    return best


@dataclass(frozen=True)
class TourGrid:
    """The candidate grid (N x 2, mm) of ``shape`` (rows, columns), ``h`` mm apart, and each
    point's base angle ``beta`` (N,, deg) on the robot."""

    grid: np.ndarray
    shape: tuple[int, int]
    h: float
    beta: np.ndarray


@dataclass(frozen=True)
class TourCost:
    """A tour's limits and price: ``M`` mm and ``N`` deg per step; ``w_d``, ``w_r`` probes per mm
    and per degree of the tour's travel and rotation."""

    M: float
    N: float
    w_d: float = 0.0
    w_r: float = 0.0


@dataclass(frozen=True)
class TourFill:
    """What a tour may use: ``steps``, ``travel_mm`` and ``rotation_deg`` (inf: no bound)."""

    steps: float = math.inf
    travel_mm: float = math.inf
    rotation_deg: float = math.inf


def best_tour(g: TourGrid, start: int, cost: TourCost, family: BandFamily = RING_FAMILY, covers=None,
              residual=None, fill: TourFill = TourFill()):
    """The exploration tour: (name, grid indices in visiting order, steps).

    Among the designs for the smallest band of ``family`` whose probes close every
    hypothesis (``covers(order)``), the one with the most lines that fits in
    ``fill`` (ties: the cheapest, ``steps + w_d · travel + w_r · rotation``); when
    none fits, the cheapest with ``residual(order)`` (the cost of covering what it
    leaves open) added.
    """
    grid, shape, h, beta = g.grid, g.shape, g.h, g.beta
    M, N, w_d, w_r = cost.M, cost.N, cost.w_d, cost.w_r
    min_band_mm, max_angle_deg = family.min_band_mm, family.max_angle_deg
    fill_steps, fill_travel_mm, fill_rotation_deg = fill.steps, fill.travel_mm, fill.rotation_deg
    cands = []
    for name, lines in designs(grid, shape, h, beta, min_band_mm, max_angle_deg).items():
        lines = [ln for ln in lines if len(ln)]
        if not lines:
            continue
        c, order, st, d, r = _boustrophedon(lines, start, grid, beta, M, N, w_d, w_r)
        _, keep = np.unique(order, return_index=True)
        order = order[np.sort(keep)]
        fits = st <= fill_steps and d <= fill_travel_mm and r <= fill_rotation_deg
        cands.append((name, order, st, c, len(lines), fits))
    if not cands:
        return None
    fit = [x for x in cands if x[5] and (covers is None or covers(x[1]))]
    if fit:
        best = min(fit, key=lambda x: (-x[4], x[3]))
    else:
        best = min(cands, key=lambda x: x[3] + (residual(x[1]) if residual is not None else 0.0))
    return best[0], best[1], best[2]


def move_steps(a: np.ndarray, lim: float) -> np.ndarray:
    """Steps of at most ``lim`` to cover ``a`` (one step when there is no limit)."""
    if math.isinf(lim):
        return np.ones_like(a)
    return np.ceil(a / lim - 1e-9)


def budget_cost(a: np.ndarray, per_probe: float, w: float) -> np.ndarray | float:
    """``w a / per_probe``: a move's share of what is left per remaining probe (0 without a budget)."""
    if not math.isfinite(per_probe) or w == 0:
        return 0.0
    if per_probe <= 0:
        return np.where(a > 0, np.inf, 0.0)
    return w * a / per_probe
