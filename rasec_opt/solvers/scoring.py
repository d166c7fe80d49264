"""The scoring solvers: score every grid point, take the best unprobed one.

RASEC and RAS (paper Eq. 6) and the paper's baselines. None of them knows the
hard limits M, N; their moves are checked against the limits afterwards (the
episode counts violations) so the penalty form's violations are measured.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..acquisition import StepState, ei_score, evr_score, ils_ucb_score, rasec_score
from ..bounds import GridCost
from .base import Proposal, Solver, argmax_first, register
from .kit import SolverOptions, ThetaOptions, option

__all__ = ["Ei", "Evr", "IlsUcb", "Lse", "RandomSolver", "Ras", "Rasec", "ScoreSolver", "Unc"]



@dataclass(frozen=True)
class RasecOptions(ThetaOptions):
    K_d: float = option(0.5, "travel penalty: weight of Φ3", ge=0)
    K_beta: float = option(0.5, "base-rotation penalty: weight of Φ4", ge=0)


@dataclass(frozen=True)
class EiOptions(SolverOptions):
    xi: float = option(0.0, "exploration margin ξ of expected improvement (softness units)", ge=0)


@dataclass(frozen=True)
class LseOptions(SolverOptions):
    beta_sqrt: float = option(3.0, "confidence-interval half-width β^½ in posterior standard deviations", ge=0)
    epsilon: float = option(0.0, "accuracy ε: a point is classified once its interval clears h ∓ ε", ge=0)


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

    grid_cost = GridCost(bytes_per_point=100, us_per_point=8)  # per grid point (rasec_opt.bounds)

    Options = RasecOptions

    def score(self, s):
        return rasec_score(s, self.theta, self.K_d, self.K_beta)


@register("ras")
class Ras(Rasec):
    """RAS: Eq. 6 without the energy terms (K_d = K_β = 0)."""

    grid_cost = GridCost(bytes_per_point=100, us_per_point=7)  # per grid point (rasec_opt.bounds)

    Options = ThetaOptions
    K_d = 0.0
    K_beta = 0.0


@register("random")
class RandomSolver(ScoreSolver):
    """Uniformly random unprobed grid point (the paper's baseline), seeded per episode."""

    grid_cost = GridCost(bytes_per_point=100, us_per_point=6)  # per grid point (rasec_opt.bounds)

    def reset(self, context, rng):
        self._rng = rng

    def score(self, s):
        rng = getattr(self, "_rng", None) or s.rng
        return rng.random(len(s.grid))


@register("unc")
class Unc(ScoreSolver):
    """Uncertainty sampling (Dragiev et al. 2013): argmax σ(x)."""

    grid_cost = GridCost(bytes_per_point=100, us_per_point=5)  # per grid point (rasec_opt.bounds)

    def score(self, s):
        return s.sigma


@register("evr")
class Evr(ScoreSolver):
    """Expected variance reduction: the probe that most reduces Σ_grid Var."""

    grid_cost = GridCost(bytes_per_point=900, us_per_point=11)  # per grid point (rasec_opt.bounds)

    def score(self, s):
        return evr_score(s)


@register("ei")
class Ei(ScoreSolver):
    """Expected improvement (Ayvali et al. 2016) over the softest value seen."""

    grid_cost = GridCost(bytes_per_point=100, us_per_point=7)  # per grid point (rasec_opt.bounds)

    Options = EiOptions

    def score(self, s):
        return ei_score(s, self.xi)


@register("ils-ucb")
class IlsUcb(ScoreSolver):
    """ILS-UCB (Garg et al. 2016): argmax (1−θ)σ − θ|μ − h|, unnormalised."""

    grid_cost = GridCost(bytes_per_point=100, us_per_point=5)  # per grid point (rasec_opt.bounds)

    Options = ThetaOptions

    def score(self, s):
        return ils_ucb_score(s, self.theta)


@register("lse")
class Lse(ScoreSolver):
    """Level-set estimation (Gotovos et al. 2013).

    Confidence intervals Q_t(x) = [μ − β^½σ, μ + β^½σ] are intersected over
    time; a point is classified (above or below h) once its interval clears
    h ∓ ε, and the next probe is the unclassified point of largest
    ambiguity a(x) = min(max C(x) − h, h − min C(x)). With every point
    classified it falls back to the largest ambiguity overall.
    """

    grid_cost = GridCost(bytes_per_point=100, us_per_point=6)  # per grid point (rasec_opt.bounds)

    Options = LseOptions

    def __init__(self, **options):
        super().__init__(**options)
        self._lo = self._hi = None

    def reset(self, context, rng):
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

