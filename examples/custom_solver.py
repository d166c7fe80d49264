"""A solver of your own: options declared once, registered by name, run like any other.

This one keeps the hard limits itself (``constrained = True``): among the grid
points within M, N and what is left of the episode budgets it takes the
unprobed one of largest σ − w·|μ − h| (uncertain and near the level h), and
stays in place when no such point is left.
"""

from dataclasses import dataclass

import numpy as np

from rasec_opt import Planner, Proposal, Solver, load_problem, register, run_episode
from rasec_opt.solvers.base import stay_proposal
from rasec_opt.solvers.kit import SolverOptions, option


@dataclass(frozen=True)
class NearLevelOptions(SolverOptions):
    w: float = option(1.0, "weight of |μ − h| (softness units) against σ", ge=0)


@register("near_level")
class NearLevel(Solver):
    """Uncertain points near the level h, within the hard limits."""

    Options = NearLevelOptions
    constrained = True   # every proposal keeps M, N and the budgets; the planner guards it

    def propose(self, s):
        score = s.sigma - self.w * np.abs(s.mu - s.level)
        allowed = s.feasible_mask() & ~s.probed          # within M, N and the budgets left
        if not allowed.any():
            return stay_proposal(s)                      # zero travel, zero rotation
        i = int(np.argmax(np.where(allowed, score, -np.inf)))
        return Proposal(point_mm=s.grid[i].copy(), index=i, objective=float(score[i]))


# By name, with its options as keywords, in the simulator ...
problem = load_problem("paper_two_rings").with_overrides(max_step_mm=10.0, max_base_rotation_deg=5.0)
result = run_episode(problem, "near_level", seed=0, n_probes=30, solver_options={"w": 0.5})
print(f"near_level: F1 {result.f1[-1]:.3f} after 30 probes, {result.travel_mm[-1]:.0f} mm travel, "
      f"{int(result.violations['steps'])} steps over M or N")

# ... or in your own robot loop.
planner = Planner(problem, "near_level", seed=0, w=0.5)
print("first proposal:", planner.ask().point_mm, "mm")
