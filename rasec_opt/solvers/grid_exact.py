"""``grid_exact``: Eq. 1 solved exactly on the grid.

    x_t = argmax_x G(x)   s.t.   ‖x − x_{t−1}‖ ≤ M,   |β(x) − β_{t−1}| ≤ N,

with G the Eq. 6 score ``(1−θ)Φ1 − θΦ2 − K_dΦ3 − K_βΦ4`` normalised over the
*whole* grid (the objective's meaning must not depend on the feasible set; the
constraints only restrict the argmax). K_d = K_β = 0 is the pure constrained
form, positive values the hybrid that Eq. 1 writes.

Pruning: only the grid window of the travel disk around x_{t−1} is examined,
and within it only points inside the rotation wedge; Φ1..Φ4 are still
normalised with the whole grid's minima and maxima, which are computed once.

The limits are the per-step M and N capped by what is left of the episode
budgets (:attr:`StepState.step_limit_mm`, :attr:`StepState.rotation_limit_deg`).

Fallbacks when no unprobed point is within this step's paced share of the
budgets (:mod:`.fresh`): the best unprobed point within the share of the next
probes too (``fallback = "borrow"``); when none is within all that is left of the
budgets, the best move off the grid that keeps the base angle (``"base_fixed"``);
then the best feasible *probed* grid point (``"reprobe"``); when no grid point at
all is feasible (x_{t−1} off the grid, tiny limits or a spent budget), the probe
stays exactly at x_{t−1} (``"stay"``) — the one move that is always feasible.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..acquisition import StepState, minus_energy, normalize
from ..bounds import GridCost
from .base import Proposal, Solver, register, stay_proposal
from .fresh import base_fixed_move, fresh_pool, unprobed
from .kit import EnergyOptions, ThetaOptions

__all__ = ["Eq1Options", "GridExact", "candidate_pool", "eq1_objective", "feasible_window"]


def feasible_window(s: StepState, slack: float = 1e-9) -> np.ndarray:
    """Indices of grid points within both limits (budgets included), by pruning: disk window, then wedge."""
    M, N = s.step_limit_mm, s.rotation_limit_deg
    if math.isfinite(M) and s.shape is not None:
        ny, nx = s.shape
        x0, y0 = s.grid[0]
        h = s.spacing_mm
        cx, cy = (s.prev_mm[0] - x0) / h, (s.prev_mm[1] - y0) / h
        r = M / h
        ix = np.arange(max(0, math.floor(cx - r)), min(nx - 1, math.ceil(cx + r)) + 1)
        iy = np.arange(max(0, math.floor(cy - r)), min(ny - 1, math.ceil(cy + r)) + 1)
        idx = (iy[:, None] * nx + ix[None, :]).ravel()
    else:
        idx = np.arange(len(s.grid))
    P = s.grid[idx]
    d = np.hypot(P[:, 0] - s.prev_mm[0], P[:, 1] - s.prev_mm[1])
    keep = d <= M + slack
    if math.isfinite(N):
        rot = np.abs(s.grid_base_deg[idx] - s.prev_base_deg) % 360.0
        rot = np.minimum(rot, 360.0 - rot)
        keep &= rot <= N + slack
    return idx[keep]


def candidate_pool(s: StepState) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Feasible grid indices, the unprobed ones among them, and the fallback used.

    Returns ``(feasible, pool, fallback)``: ``pool`` is the feasible unprobed
    points, none within 0.5 mm of a probe (``fallback`` None); when there are none, the unprobed points within
    the paced share of the next probes too (``"borrow"``, :func:`.fresh.fresh_pool`:
    still within M, N and the budgets); when none is within all that is left,
    the feasible probed points (``"reprobe"``: re-probing a feasible point never
    violates a limit); when no grid point is feasible it is empty (``"stay"``: the
    caller proposes x_{t−1} itself, :func:`~rasec_opt.solvers.base.stay_proposal`).
    On ``"reprobe"`` and ``"stay"`` a caller first tries :func:`no_fresh_point`.
    """
    idx = feasible_window(s)
    fresh = unprobed(s, idx)
    if len(fresh):
        return idx, fresh, None
    wide, _ = fresh_pool(s, feasible_window)
    if len(wide):
        return idx, wide, "borrow"
    if len(idx):
        return idx, idx, "reprobe"
    return idx, idx, "stay"


def no_fresh_point(s: StepState, fallback: str | None, score: Callable[[np.ndarray], np.ndarray],
                   t0: float | None = None, **diagnostics: Any) -> Proposal | None:
    """What a grid solver proposes when :func:`candidate_pool` found nothing unprobed within the
    budgets (``fallback`` ``"reprobe"`` or ``"stay"``): a move that keeps the base angle, the best
    by ``score`` (:func:`.fresh.base_fixed_move`), else on ``"stay"`` x_{t−1} again; None when the
    caller's pool stands (fresh, borrowed, or the probed points to re-probe). ``diagnostics`` go
    into the proposal, with ``time_ms`` since ``t0`` (:func:`time.perf_counter`) when given."""
    if fallback not in ("reprobe", "stay"):
        return None
    moved = base_fixed_move(s, score)
    if t0 is not None:
        diagnostics["time_ms"] = 1e3 * (time.perf_counter() - t0)
    if moved is not None:
        moved.diagnostics.update(diagnostics)
        return moved
    return stay_proposal(s, **diagnostics) if fallback == "stay" else None


def fresh_or_stay(s: StepState, score: Callable[[np.ndarray], np.ndarray], **diagnostics: Any) -> Proposal:
    """A solver's way out when its own plan offers no move: the unprobed grid point of
    :func:`candidate_pool` with the largest ``score`` (grid indices → values; ties: the lowest
    index), else a move that keeps the base angle (:func:`.fresh.base_fixed_move`), else x_{t−1}
    again. Within M, N and the budgets, as the pool is."""
    _, pool, fallback = candidate_pool(s)
    if fallback in (None, "borrow"):
        g = np.asarray(score(pool), dtype=float)
        k = int(np.argmax(g))  # pool ascending: the lowest index wins ties
        i = int(pool[k])
        return Proposal(s.grid[i].copy(), i, float(g[k]), True, diagnostics=dict(diagnostics),
                        fallback=fallback or "fresh")
    return no_fresh_point(s, "stay", score, **diagnostics)


def eq1_objective(
    s: StepState, idx: np.ndarray, theta: float, K_d: float, K_beta: float
) -> np.ndarray:
    """G at grid indices ``idx``, with Φ1..Φ4 normalised over the whole grid."""

    def norm_at(v_all: np.ndarray) -> np.ndarray:
        return normalize(v_all, at=idx)

    dev = np.abs(s.mu - s.level)
    g = (1.0 - theta) * norm_at(s.sigma) - theta * norm_at(dev)
    return minus_energy(g, s, K_d, K_beta, at=idx)


@dataclass(frozen=True)
class Eq1Options(EnergyOptions, ThetaOptions):
    """The Eq. 1 objective: θ, and K_d, K_β (0: the pure constrained form; > 0: the hybrid)."""


@register("grid_exact")
class GridExact(Solver):
    """Exact argmax of the Eq. 1 objective over the feasible grid points."""

    grid_cost = GridCost(bytes_per_point=100, us_per_point=7)  # per grid point (rasec_opt.bounds)

    constrained = True
    Options = Eq1Options

    def propose(self, s: StepState) -> Proposal:
        t0 = time.perf_counter()
        _, pool, fallback = candidate_pool(s)
        out = no_fresh_point(s, fallback, lambda at: eq1_objective(s, at, self.theta, self.K_d, self.K_beta), t0,
                             feasible_count=0)
        if out is not None:
            return out
        fresh = pool if fallback in (None, "borrow") else pool[:0]
        g = eq1_objective(s, pool, self.theta, self.K_d, self.K_beta)
        # ties: lowest grid index (pool is sorted ascending)
        order = np.argsort(pool, kind="stable")
        k = order[int(np.argmax(g[order]))]
        i = int(pool[k])
        return Proposal(
            point_mm=s.grid[i].copy(),
            index=i,
            objective=float(g[k]),
            feasible=True,
            diagnostics={
                "time_ms": 1e3 * (time.perf_counter() - t0),
                "feasible_count": len(fresh),
            },
            fallback=fallback,
        )

