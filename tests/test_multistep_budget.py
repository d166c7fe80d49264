"""multistep's node budget bounds every search, with or without a first plan; the greedy
finish backtracks; the fallback keeps the plan's budgets; a cut search's bound_gap is valid."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from test_multistep import check_plan, patch_problem, small_state

from rasec_opt.episode import run_episode
from rasec_opt.solvers.multistep import Multistep
from rasec_opt.solvers.multistep.model import CHUNK
from rasec_opt.solvers.multistep.search import FIRST_PLAN_BUDGETS


def first_plan_cap(max_nodes: int, H: int) -> int:
    """The most nodes one horizon's search may take before it gives up without a plan."""
    return FIRST_PLAN_BUDGETS * max_nodes + H + CHUNK


def pocket_state(w: int, h: int):
    """Everything probed but a w x h pocket; the probe stands next to it; 8-neighbour steps."""
    s = small_state(10, M=1.5, N=90.0)
    s.probed[:] = True
    iy, ix = np.divmod(np.arange(len(s.grid)), 11)
    free = (ix >= 2) & (ix < 2 + w) & (iy >= 2) & (iy < 2 + h)
    s.probed[free] = False
    x = int(np.flatnonzero((ix == 1) & (iy == 2))[0])
    s.prev_mm = s.grid[x].copy()
    s.prev_base_deg = float(s.grid_base_deg[x])
    s.__dict__.pop("_dist", None), s.__dict__.pop("_rot", None)
    return s, int(free.sum())


def test_no_plan_of_the_horizon_stops_at_the_budget_then_shortens_it():
    """A 3 x 3 pocket has no plan of 10 distinct probes, and the bounds cannot see it: the search
    at H = 10 stops at the first-plan budget (not at the end of the tree) and H = 9 plans."""
    s, n = pocket_state(3, 3)
    H = n + 1
    full = Multistep(horizon=H, max_nodes=None).propose(s).diagnostics
    d = Multistep(horizon=H, max_nodes=200).propose(s).diagnostics
    assert full["horizon_used"] == d["horizon_used"] == n
    assert full["nodes"] > 2 * first_plan_cap(200, H)   # unbounded, the dead horizon costs more
    assert d["node_capped"] and not d["timed_out"]
    assert d["nodes"] <= first_plan_cap(200, H) + first_plan_cap(200, H - 1)
    plan = d["plan_index"]
    assert len(set(plan)) == n and not s.probed[plan].any()
    check_plan(s, d["plan_mm"])


def test_a_travel_budget_that_rules_out_the_horizon_costs_little():
    """Seven steps of at least 1 mm do not fit 6.5 mm: every node is cut where its remaining
    steps cannot fit the budget, and H = 6 plans well within the default budget."""
    p = patch_problem(20.0, {"max_step_mm": 3.0, "max_base_rotation_deg": 90.0})
    s = run_episode(p, "grid_exact", seed=0, n_probes=3).planner.state()
    prop = Multistep(horizon=7, budget_mm=6.5).propose(s)
    d = prop.diagnostics
    assert prop.fallback is None and d["horizon_used"] == 6 and not d["node_capped"]
    assert d["nodes"] < 5000
    check_plan(s, d["plan_mm"], budget_mm=6.5)


def test_the_greedy_finish_backtracks_out_of_dead_ends():
    """One node of budget on an unlimited patch (its reach uncapped: every bound table spans the
    grid): the first plan is finished greedily, and where the greedy descent meets the travel
    budget it backtracks instead of giving up."""
    s = run_episode(patch_problem(30.0, {}), "grid_exact", seed=0, n_probes=5).planner.state()
    for budget in (4.2, 20.0):
        prop = Multistep(horizon=5, max_nodes=1, budget_mm=budget, reach_points=None).propose(s)
        d = prop.diagnostics
        assert prop.fallback is None and d["greedy_finish"] and d["node_capped"]
        assert d["horizon_used"] >= 4 and d["bound_gap"] is None
        check_plan(s, d["plan_mm"], budget_mm=budget)


def test_the_fallback_keeps_the_plans_budgets_and_reports_the_limits():
    """No unprobed point within budget_mm: grid_exact's proposal, within budget_mm too."""
    p = patch_problem(20.0, {"max_step_mm": 3.0, "max_base_rotation_deg": 90.0})
    s = run_episode(p, "grid_exact", seed=0, n_probes=3).planner.state()
    prop = Multistep(horizon=3, budget_mm=0.5).propose(s)
    assert prop.fallback is not None
    assert float(np.hypot(*(prop.point_mm - s.prev_mm))) <= 0.5
    assert prop.diagnostics["node_capped"] is False and prop.diagnostics["timed_out"] is False


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), H=st.integers(3, 4), max_nodes=st.integers(1, 120))
@example(seed=28, H=4, max_nodes=3)     # cut where a sibling of the path had the largest bound
@example(seed=11, H=4, max_nodes=100)
def test_a_cut_searchs_gap_covers_the_optimum(seed, H, max_nodes):
    """bound_gap bounds what the unexplored nodes can still reach, siblings of the path included."""
    s = small_state(seed, M=3.0, N=10.0)
    full = Multistep(horizon=H, max_nodes=None).propose(s).diagnostics
    d = Multistep(horizon=H, max_nodes=max_nodes).propose(s).diagnostics
    assert d["plan_objective"] <= full["plan_objective"] + 1e-12
    if d["node_capped"] and d["bound_gap"] is not None and d["horizon_used"] == full["horizon_used"]:
        assert full["plan_objective"] <= d["plan_objective"] + d["bound_gap"] + 1e-9
