"""``edge``: find the soft regions, then pin their edges by bisection.

Why: the final map is {μ ≥ h} of the planner's GP, and with noise-free probes
nearly every F1 point lost is a grid point next to a ring edge (boundary
points are ~23 % of the region and honest solvers get about half of them
wrong). The GP puts the crossing μ = h roughly half-way between a soft probe
and a neighbouring hard probe, so the edge error there is up to half their
distance. The scoring solvers (RASEC, RAS, LSE, …) almost never probe next to
an edge; this one does so on purpose.

Each step compares two kinds of candidate, both measured in millimetres of
uncertainty, and takes the larger (after the energy penalties):

* **bisection** of a *straddling pair*: a soft probe a (y ≥ h) and a hard
  probe b (y < h) that are Gabriel neighbours (no other probe in the circle
  with diameter ab, so the edge crosses ab between them). The candidate is
  the grid point nearest the midpoint; its value is the edge-position
  uncertainty of the pair, sqrt(c² + (ε·u)²), with c the component of b − a
  along the estimated edge normal (the direction of ∇μ at the midpoint) and u
  the component along the edge: straight edges are interpolated well by the
  GP, so along-edge gaps count only with weight ε. Pairs closer than
  ``done_mm`` are pinned to grid resolution and drop out.
* **exploration**: the unprobed grid point farthest from every probe (the
  largest empty circle), value = w_explore · that distance. A ring 6 mm wide
  can hide only in a large empty region, so exploration wins while such
  regions remain.

Only the StepState is read (probes, values, level, posterior mean, robot
state) — never the phantom. Deterministic: ties go to the lowest grid index.

Energy: the penalty form subtracts ``K_d``·Φ3 and ``K_beta``·Φ4 (Eq. 6's
terms, normalised over the whole grid) from value / max value.

Hard limits: the candidates are the grid points of ``feasible_window``, within
M, N and what is left of the episode budgets (every point when there are
none); when no bisection midpoint is reachable the best reachable exploration
point is taken; when nothing unprobed is within the step's paced share of the
budgets, the share of the next probes is lent (``fallback = "borrow"``); when
nothing unprobed is within all that is left, a move that keeps the base angle
(``"base_fixed"``, :mod:`.fresh`), else a probed feasible point is re-probed
(``"reprobe"``), and when no grid point is feasible the probe stays (``"stay"``). So the solver is ``constrained``: the
planner guards its every proposal. ``bands`` and ``lattice`` inherit this.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..acquisition import StepState, minus_energy
from ..bounds import GridCost
from ..numerics import sqdist
from .base import Proposal, Solver, register
from .grid_exact import candidate_pool, no_fresh_point
from .kit import EnergyOptions, option

__all__ = ["Edge", "EdgeOptions", "straddling_pairs"]


def straddling_pairs(X: np.ndarray, y: np.ndarray, h: float, tol_mm: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Gabriel-neighbour pairs (soft index, hard index) of the probes ``X`` (n x 2, mm).

    Soft means y ≥ h (boundary values count as soft, like the truth).
    """
    soft = np.flatnonzero(y >= h)
    hard = np.flatnonzero(y < h)
    if len(soft) == 0 or len(hard) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    A, B = np.meshgrid(soft, hard, indexing="ij")
    A, B = A.ravel(), B.ravel()
    M = 0.5 * (X[A] + X[B])                        # p x 2
    r2 = 0.25 * ((X[A] - X[B]) ** 2).sum(-1)       # p
    d2 = sqdist(M, X)                             # p x n
    d2[np.arange(len(A)), A] = np.inf
    d2[np.arange(len(A)), B] = np.inf
    ok = d2.min(axis=1) >= r2 - tol_mm
    return A[ok], B[ok]


@dataclass(frozen=True)
class EdgeOptions(EnergyOptions):
    along_weight: float = option(0.5, "ε: weight of a pair's along-edge extent in its uncertainty", ge=0)
    w_explore: float = option(0.7, "weight of the empty-circle radius (mm) against a pair's uncertainty (mm)", ge=0)
    done_mm: float = option(1.5, "pairs at most this far apart (mm) count as pinned", ge=0)


@register("edge")
class Edge(Solver):
    """Explore, then bisect straddling pairs across the estimated edges.

    How: the module docstring. Options: :class:`EdgeOptions`.
    """

    grid_cost = GridCost(bytes_per_point=100, us_per_point=6)  # per grid point (rasec_opt.bounds)

    Options = EdgeOptions
    constrained = True   # candidates from candidate_pool: within M, N and the budgets' remainder

    # ---------------------------------------------------------------- values
    def values(self, s: StepState) -> tuple[np.ndarray, np.ndarray]:
        """Value (mm) of probing each grid point (N,), and a kind flag (1 = bisection).

        Subclasses refine this; :meth:`pair_values` stays the plain edge rule.
        """
        return self.pair_values(s)

    def pair_values(self, s: StepState) -> tuple[np.ndarray, np.ndarray]:
        """Straddling-pair bisection against the empty-circle exploration baseline (N,), kind (1 = bisection)."""
        G = s.grid
        N = len(G)
        X, y = s.gp.X, s.gp.y
        value = np.zeros(N)
        kind = np.zeros(N, dtype=int)
        if len(X):
            d_near = np.sqrt(sqdist(G, X).min(axis=1))
        else:
            d_near = np.full(N, 1.0)
        value[:] = self.w_explore * d_near
        a, b = straddling_pairs(X, y, s.level)
        if len(a):
            D = X[b] - X[a]
            length = np.hypot(D[:, 0], D[:, 1])
            mid = 0.5 * (X[a] + X[b])
            idx = np.array([s.nearest_index(m) for m in mid], dtype=int)
            nrm = _normals(s, idx, D)
            c = np.abs((D * nrm).sum(-1))
            u = np.sqrt(np.maximum(length**2 - c**2, 0.0))
            unc = np.sqrt(c**2 + (self.along_weight * u) ** 2)
            live = (length > self.done_mm) & ~s.probed[idx]
            bis = np.zeros(N)
            np.maximum.at(bis, idx[live], unc[live])
            kind = ((bis > 0) & (bis >= value)).astype(int)
            value = np.maximum(value, bis)
        return value, kind

    def propose(self, s: StepState) -> Proposal:
        t0 = time.perf_counter()
        _, fresh, fallback = candidate_pool(s)
        if fallback in ("reprobe", "stay"):  # nothing unprobed within the budgets: keep the base angle
            value, kind = self.values(s)
            top = max(float(value.max()), 0.0)

            def score_at(at):
                return minus_energy(value[at] / top if top > 0 else np.zeros(len(at)), s, self.K_d, self.K_beta,
                                    at=at)

            out = no_fresh_point(s, fallback, score_at, t0)
            if out is not None:
                return out
        value, kind = self.values(s)
        v = value[fresh]
        top = float(v.max())
        score = v / top if top > 0 else np.zeros(len(fresh))
        score = minus_energy(score, s, self.K_d, self.K_beta, at=fresh)
        k = int(np.argmax(score))  # fresh is sorted: ties go to the lowest index
        i = int(fresh[k])
        return Proposal(
            point_mm=s.grid[i].copy(),
            index=i,
            objective=float(score[k]),
            feasible=bool(s.feasible_mask()[i]) or fallback == "borrow",
            diagnostics={
                "time_ms": 1e3 * (time.perf_counter() - t0),
                "kind": "bisect" if kind[i] else "explore",
                "value_mm": float(value[i]),
            },
            fallback=fallback,
        )


def _normals(s: StepState, idx: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Unit edge normals at grid indices: ∇μ there (central differences), else the pair direction."""
    L = np.hypot(D[:, 0], D[:, 1])[:, None]
    fallback = D / np.maximum(L, 1e-12)
    if s.shape is None:
        return fallback
    ny, nx = s.shape
    img = s.mu.reshape(ny, nx)
    gy, gx = np.gradient(img, s.spacing_mm)
    g = np.column_stack([gx.ravel()[idx], gy.ravel()[idx]])
    gn = np.hypot(g[:, 0], g[:, 1])[:, None]
    return np.where(gn > 1e-9, g / np.maximum(gn, 1e-12), fallback)
