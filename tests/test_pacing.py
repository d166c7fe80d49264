"""Both budgets are paced: no constrained solver spends one early and then re-probes in place.

The rule (:func:`rasec_opt.limits.paced_allowance`) is checked on its own
(never more than is left, a reserve of one small move for every later probe),
then on episodes of every constrained solver: each step within M, N, the paced
allowance of that step and the budgets. Last, the case that showed the
problem: the paper's two rings at RASEC's own travel and rotation (400 mm,
190°), where ``grid_exact`` used to run its travel dry and ``lattice`` its
rotation, then re-probed in place for 7 and 9 of the 60 probes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt.limits import PACE, paced_allowance
from rasec_opt.planner import Planner
from rasec_opt.problem import load_problem, problem_from_dict

SLACK = 1e-6
PACED = ("grid_exact", "lattice", "multistep", "route")


@settings(max_examples=200, deadline=None)
@given(left=st.floats(0.0, 1e4), R=st.integers(1, 200), q=st.floats(0.0, 5.0), k=st.integers(1, 10))
def test_the_allowance_never_exceeds_what_is_left_and_keeps_a_reserve(left, R, q, k):
    a = paced_allowance(left, R, q, steps=k)
    assert 0.0 <= a <= left + 1e-9
    assert a <= max(min(k, R) * q, PACE * min(k, R) * left / R) + 1e-9
    if left >= q * R:  # affordable: every later probe keeps at least q
        assert left - a >= q * (R - min(k, R)) - 1e-9
        assert a >= min(min(k, R) * q, left) - 1e-9


@settings(max_examples=50, deadline=None)
@given(left=st.floats(1.0, 1e3), R=st.integers(2, 120), q=st.floats(0.01, 2.0))
def test_spending_the_whole_allowance_every_probe_never_runs_dry_early(left, R, q):
    """Greedy spending: the budget lasts the episode, and each probe can still make a q-move."""
    left = max(left, q * R)
    spent = []
    for r in range(R, 0, -1):
        a = paced_allowance(left, r, q)
        spent.append(a)
        left -= a
    assert left >= -1e-9 and min(spent) >= q - 1e-9


def test_no_budget_no_pacing():
    assert paced_allowance(math.inf, 3, 1.0) == math.inf


def _small(M, N, travel, rotation, n):
    c = {"max_step_mm": M, "max_base_rotation_deg": N, "total_travel_mm": travel, "total_base_rotation_deg": rotation}
    return problem_from_dict({
        "n_probes": n,
        "workspace": {"size_mm": [10.0, 10.0], "spacing_mm": 1.0},
        "model": {"level": 0.5, "kernel": "SE", "params": {"l_mm": 2.0}},
        "robot": {"model": "planar", "start_mm": [0.0, 0.0], "base_mm": [0.0, -30.0]},
        "constraints": c,
    }, source="<pacing>")


def _episode_keeps_every_limit(name, M, N, travel, rotation, n, values):
    p = _small(M, N, travel, rotation, n)
    pl = Planner(p, name, seed=1)
    for t in range(n):
        s = pl.state()
        prop = pl.ask()
        d, r = prop.diagnostics["travel_mm"], prop.diagnostics["rotation_deg"]
        assert d <= M + SLACK and r <= N + SLACK
        if d > 0:  # a move: within this step's paced allowance
            assert d <= s.step_limit_mm + SLACK and r <= s.rotation_limit_deg + SLACK
        assert prop.fallback != "guard"
        pl.tell(prop.point_mm, values[t % len(values)])
        assert pl.travel_mm <= travel + SLACK and pl.rotation_deg <= rotation + SLACK
    assert pl.violations()["any"] == 0


episodes = {
    "M": st.floats(1.0, 4.0), "N": st.sampled_from([0.5, 2.0, 5.0, 30.0]),
    "travel": st.floats(2.0, 30.0), "rotation": st.floats(0.5, 40.0), "n": st.integers(3, 9),
    "values": st.lists(st.sampled_from([0.0, 1.0, 0.5]), min_size=1, max_size=4),
}


@pytest.mark.parametrize("name", PACED)
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**episodes)
def test_every_step_keeps_M_N_the_paced_allowance_and_the_budgets(name, **kw):
    _episode_keeps_every_limit(name, **kw)


@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**{**episodes, "n": st.just(3)})
def test_casadi_joint_keeps_M_N_the_paced_allowance_and_the_budgets(**kw):
    pytest.importorskip("casadi")
    _episode_keeps_every_limit("casadi_joint", **kw)


def test_a_state_without_the_probe_count_is_not_paced():
    pl = Planner(_small(3.0, 5.0, 20.0, 10.0, 40), "grid_exact")
    s = pl.state()
    assert s.probes_left == 40
    assert s.allowance() == (pytest.approx(paced_allowance(20.0, 40, 1.0)),
                             pytest.approx(paced_allowance(10.0, 40, s.rotation_quantum_deg)))
    from dataclasses import replace

    assert replace(s, probes_left=None).allowance() == (20.0, 10.0)


@pytest.mark.parametrize("name", PACED)
def test_no_re_probing_in_place_while_a_budget_remains(name):
    """Two rings at RASEC's own consumption (400 mm, 190°), M = 10 mm, N = 5°, seed 1: before the
    rule, grid_exact re-probed in place on its last 7 probes (0.3 mm of travel left, 15° of rotation)
    and lattice on its last 9 (0.02° of rotation left, 48 mm of travel)."""
    from rasec_opt.episode import run_episode

    p = load_problem("paper_two_rings").with_overrides(max_step_mm=10.0, max_base_rotation_deg=5.0,
                                                       total_travel_mm=400.0, total_base_rotation_deg=190.0)
    r = run_episode(p, name, seed=1, record_every_step=False)
    in_place = np.flatnonzero(r.step_travel_mm[1:-1] == 0.0) + 1  # the start and the last probe aside
    assert len(in_place) == 0, (name, in_place.tolist())
    assert r.violations["any"] == 0
    assert r.final["travel_mm"] > 0.9 * 400.0 or name == "route"  # the budgets are used, not hoarded
