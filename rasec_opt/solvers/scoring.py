"""The scoring solvers: score every grid point, take the best unprobed one.

RASEC and RAS (paper Eq. 6) and the paper's baselines. None of them knows the
hard limits M, N; their moves are checked against the limits afterwards (the
episode counts violations) so the penalty form's violations are measured.
"""

from __future__ import annotations

import time

import numpy as np

from ..acquisition import StepState, ei_score, evr_score, ils_ucb_score, rasec_score
from .base import Proposal, Solver, argmax_first, check_nonneg, check_unit, register

__all__ = ["Ei", "Evr", "IlsUcb", "Lse", "RandomSolver", "Ras", "Rasec", "ScoreSolver", "Unc"]


class ScoreSolver(Solver):
    """Argmax of :meth:`score` over the unprobed grid points."""

    def score(self, s: StepState) -> np.ndarray:
        raise NotImplementedError

    def propose(self, s: StepState) -> Proposal:
        t0 = time.perf_counter()
        score = self.score(s)
        allowed = ~s.probed if not s.probed.all() else None
        i = argmax_first(score, allowed)
        feasible = bool(s.feasible_mask()[i])
        return Proposal(
            point_mm=s.grid[i].copy(),
            index=i,
            objective=float(score[i]),
            feasible=feasible,
            diagnostics={"time_ms": 1e3 * (time.perf_counter() - t0)},
        )


@register("rasec")
class Rasec(ScoreSolver):
    """RASEC, paper Eq. 6: argmax (1−θ)Φ1 − θΦ2 − K_dΦ3 − K_βΦ4 (θ = K_d = K_β = 0.5)."""

    def __init__(self, theta: float = 0.5, K_d: float = 0.5, K_beta: float = 0.5):
        self.theta = check_unit("theta", theta)
        self.K_d = check_nonneg("K_d", K_d)
        self.K_beta = check_nonneg("K_beta", K_beta)

    def score(self, s):
        return rasec_score(s, self.theta, self.K_d, self.K_beta)

    def options(self):
        return {"theta": self.theta, "K_d": self.K_d, "K_beta": self.K_beta}


@register("ras")
class Ras(Rasec):
    """RAS: Eq. 6 without the energy terms (K_d = K_β = 0)."""

    def __init__(self, theta: float = 0.5):
        super().__init__(theta=theta, K_d=0.0, K_beta=0.0)

    def options(self):
        return {"theta": self.theta}


@register("random")
class RandomSolver(ScoreSolver):
    """Uniformly random unprobed grid point (the paper's baseline), seeded per episode."""

    def reset(self, problem, rng):
        self._rng = rng

    def score(self, s):
        rng = getattr(self, "_rng", None) or s.rng
        return rng.random(len(s.grid))


@register("unc")
class Unc(ScoreSolver):
    """Uncertainty sampling (Dragiev et al. 2013): argmax σ(x)."""

    def score(self, s):
        return s.sigma


@register("evr")
class Evr(ScoreSolver):
    """Expected variance reduction: the probe that most reduces Σ_grid Var."""

    def score(self, s):
        return evr_score(s)


@register("ei")
class Ei(ScoreSolver):
    """Expected improvement (Ayvali et al. 2016) over the softest value seen."""

    def __init__(self, xi: float = 0.0):
        self.xi = check_nonneg("xi", xi)

    def score(self, s):
        return ei_score(s, self.xi)

    def options(self):
        return {"xi": self.xi}


@register("ils-ucb")
class IlsUcb(ScoreSolver):
    """ILS-UCB (Garg et al. 2016): argmax (1−θ)σ − θ|μ − h|, unnormalised."""

    def __init__(self, theta: float = 0.5):
        self.theta = check_unit("theta", theta)

    def score(self, s):
        return ils_ucb_score(s, self.theta)

    def options(self):
        return {"theta": self.theta}


@register("lse")
class Lse(ScoreSolver):
    """Level-set estimation (Gotovos et al. 2013).

    Confidence intervals Q_t(x) = [μ − β^½σ, μ + β^½σ] are intersected over
    time; a point is classified (above or below h) once its interval clears
    h ∓ ε, and the next probe is the unclassified point of largest
    ambiguity a(x) = min(max C(x) − h, h − min C(x)). With every point
    classified it falls back to the largest ambiguity overall.
    """

    def __init__(self, beta_sqrt: float = 3.0, epsilon: float = 0.0):
        self.beta_sqrt = check_nonneg("beta_sqrt", beta_sqrt)
        self.epsilon = check_nonneg("epsilon", epsilon)
        self._lo = self._hi = None

    def reset(self, problem, rng):
        self._lo = self._hi = None

    def score(self, s):
        lo = s.mu - self.beta_sqrt * s.sigma
        hi = s.mu + self.beta_sqrt * s.sigma
        if self._lo is None or len(self._lo) != len(lo):
            self._lo, self._hi = lo, hi
        else:
            nlo, nhi = np.maximum(self._lo, lo), np.minimum(self._hi, hi)
            # an empty intersection (model misfit) restarts from the new interval
            bad = nlo > nhi
            nlo[bad], nhi[bad] = lo[bad], hi[bad]
            self._lo, self._hi = nlo, nhi
        h = s.level
        amb = np.minimum(self._hi - h, h - self._lo)
        unclassified = (self._lo <= h - self.epsilon) & (self._hi >= h + self.epsilon)
        if np.any(unclassified & ~s.probed):
            return np.where(unclassified, amb, -np.inf)
        return amb

    def options(self):
        return {"beta_sqrt": self.beta_sqrt, "epsilon": self.epsilon}
