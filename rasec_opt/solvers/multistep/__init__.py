"""``multistep``: non-myopic receding-horizon planning under the hard limits of Eq. 1.

At step t the solver plans H probes x_1..x_H (x_0 = x_{t−1}, the robot's
current position) and executes only x_1; the next step replans::

    max  Σ_k w_k G_k(x_k)        w_k = discount^(k−1)
    s.t. ‖x_k − x_{k−1}‖ ≤ M,   |β(x_k) − β(x_{k−1})| ≤ N      (every k)
         Σ_k ‖x_k − x_{k−1}‖ ≤ budget_mm,  Σ_k |Δβ_k| ≤ budget_deg   (optional)

with G_k the Eq. 1 / Eq. 6 score (1−θ)Φ1 − θΦ2 − K_dΦ3 − K_βΦ4 at step k:

- Φ1 uses σ_k, the posterior std after the *fantasised* probes x_1..x_{k−1}.
  The GP variance does not depend on the unseen values, so this is exact: one
  rank-one update per planned probe, done only at the candidate points.
- Φ2 uses μ held at its current value: E[μ_k | data] = μ_t (the posterior
  mean is a martingale), so the current mean is the expected mean along the
  plan; it also keeps Φ2 deterministic and the bound simple. (E|μ_k − h| is
  larger than |μ_t − h| by Jensen; ignoring that is the usual "kriging
  believer" simplification.)
- Φ3, Φ4 are the travel and rotation of step k *from the planned waypoint*
  x_{k−1}.
- Normalisation constants (the whole grid's min and max of σ, |μ − h|,
  distance and rotation) are **frozen at the current step**, so every planned
  step is scored on the same scale and the objective of a plan is one
  consistent number. With H = 1 the objective is exactly ``grid_exact``'s.

Planned points are distinct unprobed grid points (as in ``grid_exact``).

Variants
--------
``variant="exact"`` — depth-first branch and bound on the pruned feasible grid
graph (travel disk and rotation wedge around each waypoint; a neighbour table
per (M, N) is built once). Valid upper bound: fantasised σ can only decrease
and −K_dΦ3 − K_βΦ4 ≤ K_d·min(d)/span + K_β·min(rot)/span (0 when x_{t−1} is
on the grid), so ``G0 = (1−θ)Φ1(σ_t) − θΦ2 + that constant`` bounds every
future step's G, so

    bound(node at depth k) = value so far + Σ_{j=1..H−k} w_{k+j} · A_j(x_k)

with A_j(x) the largest G0 over the unprobed points reachable from x in j
feasible steps (the neighbour table: disk ∩ wedge; computed lazily). The
last two levels are evaluated in vectorised batches. Ties: the larger
objective wins, then the lexicographically smallest tuple of grid indices.
The search is anytime under ``max_nodes`` (default 5000 nodes per step, so a
long horizon never runs unbounded; None lifts it): once it has a plan, past the
budget it returns its best plan and ``bound_gap`` = (largest bound of any
unexplored node, the unexplored siblings along the path included) − (best
objective). Before its first plan the depth-first search backtracks out of dead
ends (budgets spent, neighbours probed) for up to ``FIRST_PLAN_BUDGETS`` (4) times
the budget, plus H nodes so that the first descent always reaches its last level;
past that it gives up this horizon and H − 1 is tried, down to H = 1 (the best
feasible point, scored once), so one step expands at most
(H − 1) · (4 · max_nodes + H + 24) nodes before it.
A node whose remaining steps cannot fit the travel budget (every step after the
first joins two grid points, at least one spacing apart) is not expanded. The
budget counts nodes, not time, so the plan is the same on every machine (same
seed, same result). The bounds of the first plan are charged to it too; when they
alone exceed it, the plan is finished greedily (backtracking within the same
first-plan limit) and the gap is unknown. ``time_limit_ms`` (off by default) adds
a wall-clock limit that acts the same way (before a first plan: 4 times the limit,
at least 0.1 s each), but then the plan depends on the machine's speed and load.

``variant="scp"`` — sequential convex programming over H continuous
waypoints, warm-started from the exact discrete plan: the summed objective is
linearised (central finite differences of the exact continuous objective,
fantasised σ and all), travel is the second-order cone ‖p_k − p_{k−1}‖ ≤ M,
rotation is linearised around the current plan (finite differences on
``robot.base_angle_deg``), and a box trust region; cvxpy + Clarabel, the
Problem built once per (H, M, N, budgets) with Parameters (DPP) and re-solved.
A candidate is accepted only if it satisfies *every* constraint exactly
(distance, ``robot.base_angle_deg`` rotation, workspace, budgets) *and*
improves the true summed objective, so the SCP plan is never worse (in the
planning objective) than the discrete one; if the convex solver fails, the
discrete plan is used and ``fallback = "discrete"``.

Diagnostics: ``plan_mm`` (H x 2), ``plan_index``, ``plan_objective``,
``bound_gap``, ``nodes``, ``time_ms``, ``horizon_used``,
``timed_out``, ``node_capped`` (and ``scp_status``, ``scp_iterations``, ``scp_gain`` for SCP).

Modules: :mod:`.model` (the plan objective, the neighbour table),
:mod:`.search` (branch and bound), :mod:`.scp` (the continuous variant),
:mod:`.solver` (the registered solver). Speed and the measured value of the
SCP polish: docs/solvers.md.

Episode budgets: the whole plan must fit what is left of them (the travel and
rotation summed over the H steps, as ``budget_mm``/``budget_deg`` do over the
horizon; the tighter of the two binds), so a plan never relies on a move the
budget cannot pay for.

When no plan of length H exists (the feasible unprobed neighbourhood is
exhausted), or none was found within the first-plan limit, the horizon is
shortened (``node_capped``/``timed_out`` then say that a limit gave up the longer
horizon); when not even one unprobed point is feasible, the proposal is
``grid_exact``'s (re-probe, or stay exactly at x_{t−1}) with its travel and
rotation limits capped by ``budget_mm``/``budget_deg`` as well, so it keeps them.
"""

from .model import PlanModel
from .scp import ContinuousObjective
from .solver import Multistep, MultistepOptions

__all__ = ["ContinuousObjective", "Multistep", "MultistepOptions", "PlanModel"]
