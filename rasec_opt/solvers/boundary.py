"""``boundary``: one-step lookahead on the expected misclassification of the final map.

The planner's final answer is the region {μ ≥ h} of *its own* GP. Every F1
point lost is a grid point on the wrong side of h, and those sit almost all on
the ring edges. So this solver scores a candidate probe x by how much it is
expected to shrink the number of misclassified grid points of that very
estimator:

    risk(μ, σ²)   = Σ_g min(p_g, 1 − p_g),       p_g = Φ((μ_g − h) / (κ σ_g))
    gain(x)       = risk(μ, σ²) − E_y[ risk(μ⁺ʸ, σ²⁺) ]

where μ⁺ʸ, σ²⁺ are the exact one-probe GP updates (rank one, through the
posterior covariance c(g, x) = k(g, x) − V_gᵀ V_x) and the fantasy y is one of
the two class values, "soft" with probability p_x. The class values are read
from the data (the softest and hardest values seen; the one not yet seen is
mirrored about h, which is legitimate because h is the given level). κ > 1
widens the belief where the GP (a smooth model of a step field) is
over-confident next to an edge.

Only the StepState is read: the GP's probes and values, the level, the robot
state — never the phantom.

Candidates: the ``candidates`` unprobed points with the largest current
risk contribution min(p, 1 − p) (ambiguous points: edges and unexplored
space) among those within the hard limits — M, N and what is left of the
episode budgets (``feasible_window``), the next probes' share lent when this
step's holds none (``"borrow"``); with none within all that is left, a move
off the grid that keeps the base angle (``"base_fixed"``, :mod:`.fresh`),
then a probed feasible point, then the stay. So the solver is ``constrained``: the
planner guards its every proposal.
Energy: the penalty form subtracts ``K_d``·Φ3 and ``K_beta``·Φ4 (normalised
over the whole grid as in Eq. 6) from the normalised gain.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..acquisition import StepState, minus_energy, normalize
from ..bounds import GridCost
from ..numerics import normal_cdf
from .base import Proposal, Solver, register
from .grid_exact import candidate_pool, no_fresh_point
from .kit import EnergyOptions, option

__all__ = ["Boundary", "BoundaryOptions", "class_values", "misclassification_risk"]


def class_values(y: np.ndarray, h: float, k0: float) -> tuple[float, float]:
    """The soft and hard values (λ̂, γ̂) as the data show them, mirrored about h when one is unseen."""
    y = np.asarray(y, dtype=float)
    up, lo = y[y > h], y[y < h]
    if len(up) and len(lo):
        return float(up.max()), float(lo.min())
    if len(up):
        lam = float(up.max())
        return lam, 2.0 * h - lam
    if len(lo):
        gam = float(lo.min())
        return 2.0 * h - gam, gam
    d = math.sqrt(max(k0, 1e-12))
    return h + d, h - d


def misclassification_risk(mu: np.ndarray, var: np.ndarray, h: float, kappa: float) -> np.ndarray:
    """min(p, 1 − p) with p = Φ((μ − h)/(κσ)), elementwise (any shape)."""
    z = np.abs(mu - h) / (kappa * np.sqrt(np.maximum(var, 1e-18)))
    return normal_cdf(-z)


@dataclass(frozen=True)
class BoundaryOptions(EnergyOptions):
    kappa: float = option(1.0, "belief widening κ (1: the GP's own σ)", gt=0)
    candidates: int = option(300, "how many ambiguous points get the exact lookahead each step", ge=1)


@register("boundary")
class Boundary(Solver):
    """Lookahead on the expected misclassification of {μ ≥ h}.

    How: the module docstring. Options: :class:`BoundaryOptions`.
    """

    grid_cost = GridCost(bytes_per_point=25000, us_per_point=130)  # per grid point (rasec_opt.bounds)

    Options = BoundaryOptions
    constrained = True   # candidates from candidate_pool: within M, N and the budgets' remainder

    # ------------------------------------------------------------------ core
    def gains(self, s: StepState, cand: np.ndarray) -> np.ndarray:
        """Expected reduction of the summed risk for a probe at each grid index in ``cand``."""
        gp, h = s.gp, s.level
        mu = s.mu
        var = s.sigma**2
        G = s.grid
        C = gp.kernel(G, G[cand])  # N x c
        V = gp.grid_rows()
        if len(V):
            C -= V.T @ V[:, cand]
        s2 = var[cand] + gp.noise_var
        lam, gam = class_values(gp.y, h, gp.k0)
        gain_c = C / s2[None, :]
        kappa = self.kappa
        base = misclassification_risk(mu, var, h, kappa)
        var_new = var[:, None] - C * C / s2[None, :]
        sd_new = kappa * np.sqrt(np.maximum(var_new, 1e-18))
        p_soft = normal_cdf((mu[cand] - h) / (kappa * np.sqrt(np.maximum(var[cand], 1e-18))))
        exp_risk = np.zeros(len(cand))
        for y, w in ((lam, p_soft), (gam, 1.0 - p_soft)):
            mu_new = mu[:, None] + gain_c * (y - mu[cand])[None, :]
            exp_risk += w * normal_cdf(-np.abs(mu_new - h) / sd_new).sum(axis=0)
        return base.sum() - exp_risk

    def current_risk(self, s: StepState) -> np.ndarray:
        """Per grid point risk now (used to pick candidates)."""
        return misclassification_risk(s.mu, s.sigma**2, s.level, self.kappa)

    def propose(self, s: StepState) -> Proposal:
        t0 = time.perf_counter()
        _, fresh, fallback = candidate_pool(s)
        out = no_fresh_point(s, fallback, lambda at: self.current_risk(s)[at], t0)
        if out is not None:
            return out
        amb = self.current_risk(s)[fresh]
        m = min(self.candidates, len(fresh))
        # most ambiguous first; ties by larger σ, then by lower index (deterministic)
        order = np.lexsort((fresh, -s.sigma[fresh], -amb))
        cand = np.sort(fresh[order[:m]])
        g = self.gains(s, cand)
        score = normalize(g)
        score = minus_energy(score, s, self.K_d, self.K_beta, at=cand)
        k = int(np.argmax(score))
        i = int(cand[k])
        return Proposal(
            point_mm=s.grid[i].copy(),
            index=i,
            objective=float(score[k]),
            feasible=bool(s.feasible_mask()[i]) or fallback == "borrow",
            diagnostics={
                "time_ms": 1e3 * (time.perf_counter() - t0),
                "gain": float(g[k]),
                "candidates": int(m),
            },
            fallback=fallback,
        )
