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
space), within the hard limits when M, N are finite (``feasible_window``).
Energy: the penalty form subtracts ``K_d``·Φ3 and ``K_beta``·Φ4 (normalised
over the whole grid as in Eq. 6) from the normalised gain.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.special import ndtr

from ..acquisition import StepState, minus_energy, normalize
from ..numerics import sqdist
from .base import Proposal, Solver, check_nonneg, register, stay_proposal
from .grid_exact import candidate_pool

__all__ = ["Boundary", "class_values", "misclassification_risk"]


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


def _nearest_class_distances(G: np.ndarray, X: np.ndarray, y: np.ndarray, h: float):
    """Distance (mm) from every grid point to the nearest soft (y ≥ h) and nearest hard probe (inf if none)."""
    N = len(G)
    d_in = np.full(N, np.inf)
    d_out = np.full(N, np.inf)
    if len(X):
        D = np.sqrt(((G[:, None, :] - X[None, :, :]) ** 2).sum(-1))
        soft = y >= h
        if soft.any():
            d_in = D[:, soft].min(axis=1)
        if (~soft).any():
            d_out = D[:, ~soft].min(axis=1)
    return d_in, d_out


def _nn_belief(d_in, d_out, a: float, cap: float = 10.0):
    """P(soft) = d_out^a / (d_in^a + d_out^a), distances capped at ``cap`` mm.

    The cap is the prior: a class not seen within ``cap`` mm may still be
    there, so far from all probes the belief is 1/2.
    """
    di = np.minimum(d_in, cap)
    do = np.minimum(d_out, cap)
    if a != 1.0:
        di, do = di**a, do**a
    tot = di + do
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.where(tot > 0, do / np.where(tot > 0, tot, 1.0), 0.5)
    return q


def misclassification_risk(mu: np.ndarray, var: np.ndarray, h: float, kappa: float) -> np.ndarray:
    """min(p, 1 − p) with p = Φ((μ − h)/(κσ)), elementwise (any shape)."""
    z = np.abs(mu - h) / (kappa * np.sqrt(np.maximum(var, 1e-18)))
    return ndtr(-z)


@register("boundary")
class Boundary(Solver):
    """Lookahead on the expected misclassification of {μ ≥ h} (see the module docstring).

    Parameters
    ----------
    kappa : float
        Belief widening κ > 0 (1 = the GP's own σ).
    candidates : int
        How many ambiguous points get the exact lookahead each step.
    K_d, K_beta : float
        Energy penalties on Φ3 (travel) and Φ4 (base rotation), as in Eq. 6.
    """

    def __init__(self, belief: str = "gp", sharpness: float = 1.0, cap_mm: float = 10.0, kappa: float = 1.0, candidates: int = 300,
                 K_d: float = 0.0, K_beta: float = 0.0):
        if belief not in ("nn", "gp"):
            raise ValueError(f"belief: expected 'nn' or 'gp', got {belief!r}")
        self.belief = belief
        self.sharpness = float(sharpness)
        self.cap_mm = float(cap_mm)
        self.kappa = float(kappa)
        if not (math.isfinite(self.kappa) and self.kappa > 0):
            raise ValueError(f"kappa: expected a number > 0, got {kappa}")
        self.candidates = int(candidates)
        if self.candidates < 1:
            raise ValueError(f"candidates: expected an integer >= 1, got {candidates}")
        self.K_d = check_nonneg("K_d", K_d)
        self.K_beta = check_nonneg("K_beta", K_beta)

    def options(self):
        return {"kappa": self.kappa, "candidates": self.candidates, "K_d": self.K_d, "K_beta": self.K_beta}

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
        if self.belief == "gp":
            kappa = self.kappa
            base = misclassification_risk(mu, var, h, kappa)
            var_new = var[:, None] - C * C / s2[None, :]
            sd_new = kappa * np.sqrt(np.maximum(var_new, 1e-18))
            p_soft = ndtr((mu[cand] - h) / (kappa * np.sqrt(np.maximum(var[cand], 1e-18))))
            exp_risk = np.zeros(len(cand))
            for y, w in ((lam, p_soft), (gam, 1.0 - p_soft)):
                mu_new = mu[:, None] + gain_c * (y - mu[cand])[None, :]
                exp_risk += w * ndtr(-np.abs(mu_new - h) / sd_new).sum(axis=0)
            return base.sum() - exp_risk
        # belief "nn": P(soft at g) from the distances to the nearest soft and hard probe
        d_in, d_out = _nearest_class_distances(G, gp.X, gp.y, h)
        q = _nn_belief(d_in, d_out, self.sharpness, self.cap_mm)
        est = mu >= h
        base = np.where(est, 1.0 - q, q).sum()
        D = np.sqrt(sqdist(G, G[cand]))
        q_x = q[cand]
        exp_risk = np.zeros(len(cand))
        for y, w, soft in ((lam, q_x, True), (gam, 1.0 - q_x, False)):
            mu_new = mu[:, None] + gain_c * (y - mu[cand])[None, :]
            if soft:
                qn = _nn_belief(np.minimum(d_in[:, None], D), d_out[:, None], self.sharpness, self.cap_mm)
            else:
                qn = _nn_belief(d_in[:, None], np.minimum(d_out[:, None], D), self.sharpness, self.cap_mm)
            exp_risk += w * np.where(mu_new >= h, 1.0 - qn, qn).sum(axis=0)
        return base - exp_risk

    def current_risk(self, s: StepState) -> np.ndarray:
        """Per grid point risk now (used to pick candidates)."""
        if self.belief == "gp":
            return misclassification_risk(s.mu, s.sigma**2, s.level, self.kappa)
        d_in, d_out = _nearest_class_distances(s.grid, s.gp.X, s.gp.y, s.level)
        q = _nn_belief(d_in, d_out, self.sharpness, self.cap_mm)
        return np.minimum(q, 1.0 - q)

    def propose(self, s: StepState) -> Proposal:
        t0 = time.perf_counter()
        _, fresh, fallback = candidate_pool(s)
        if fallback == "stay":
            return stay_proposal(s, time_ms=1e3 * (time.perf_counter() - t0))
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
            feasible=bool(s.feasible_mask()[i]),
            diagnostics={
                "time_ms": 1e3 * (time.perf_counter() - t0),
                "gain": float(g[k]),
                "candidates": int(m),
            },
            fallback=fallback,
        )
