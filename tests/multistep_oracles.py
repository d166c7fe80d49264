"""Brute-force references for the ``multistep`` tests: a plan's objective computed
independently (a whole-grid fantasy per step) and the exhaustive best plan."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from rasec_opt.acquisition import StepState
from rasec_opt.robots import rotation_deg
from rasec_opt.solvers.grid_exact import feasible_window
from rasec_opt.solvers.multistep.model import SLACK, PlanModel, better

__all__ = ["exhaustive_plan", "plan_objective"]


def plan_objective(s: StepState, plan, theta=0.5, K_d=0.0, K_beta=0.0, discount=1.0) -> float:
    """The summed objective of a grid plan, computed independently with ``gp.variance_after``.

    Slow (a fantasy of the whole grid per step); the reference for tests.
    """
    plan = [int(i) for i in plan]
    m = PlanModel(s, theta, K_d, K_beta)
    total = 0.0
    prev_mm, prev_b = np.asarray(s.prev_mm, float), float(s.prev_base_deg)
    for k, i in enumerate(plan):
        var = s.gp.variance_after(s.grid[plan[:k]]) if k else s.sigma ** 2
        d = float(np.hypot(*(s.grid[i] - prev_mm)))
        r = float(rotation_deg(prev_b, m.gb[i]))
        g = m.a1 * math.sqrt(max(var[i], 0.0)) + m.b1 + m.static[i] - m.cD * (d - m.Dlo) - m.cR * (r - m.Rlo)
        total += discount ** k * g
        prev_mm, prev_b = s.grid[i], m.gb[i]
    return total


def exhaustive_plan(s: StepState, H: int, theta=0.5, K_d=0.0, K_beta=0.0, discount=1.0,
                    budget_mm=None, budget_deg=None):
    """Enumerate every feasible plan (brute force, for tests): (objective, plan)."""
    best_obj, best_plan = -math.inf, None
    bmm = math.inf if budget_mm is None else budget_mm
    bdeg = math.inf if budget_deg is None else budget_deg

    def rec(state, plan, cd, cr):
        nonlocal best_obj, best_plan
        if len(plan) == H:
            o = plan_objective(s, plan, theta, K_d, K_beta, discount)
            if better(o, tuple(plan), best_obj, best_plan):
                best_obj, best_plan = o, tuple(plan)
            return
        for i in feasible_window(state):
            i = int(i)
            if s.probed[i] or i in plan:
                continue
            d = float(np.hypot(*(s.grid[i] - state.prev_mm)))
            r = float(rotation_deg(state.prev_base_deg, s.grid_base_deg[i]))
            if cd + d > bmm + SLACK or cr + r > bdeg + SLACK:
                continue
            nxt = replace(state, prev_mm=s.grid[i].copy(), prev_base_deg=float(s.grid_base_deg[i]))
            rec(nxt, plan + [i], cd + d, cr + r)

    rec(s, [], 0.0, 0.0)
    return best_obj, best_plan
