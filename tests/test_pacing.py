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
from rasec_opt.solvers.fresh import FRESH_MM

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


def _small(M, N, travel, rotation, n, start=(0.0, 0.0), robot="planar", spacing=1.0):
    c = {"max_step_mm": M, "max_base_rotation_deg": N, "total_travel_mm": travel, "total_base_rotation_deg": rotation}
    rob = {"model": "planar", "base_mm": [0.0, -30.0]} if robot == "planar" else {"model": robot}
    return problem_from_dict({
        "n_probes": n,
        "workspace": {"size_mm": [10.0, 10.0], "spacing_mm": spacing},
        "model": {"level": 0.5, "kernel": "SE", "params": {"l_mm": 2.0}},
        "robot": {**rob, "start_mm": [float(a) for a in start]},
        "constraints": c,
    }, source="<pacing>")


def _fresh_within_the_limits(pl, s, M, N, earlier, near=FRESH_MM):
    """Unprobed grid points (none within FRESH_MM of a probe) within M, N and all that is left of both
    budgets (not the pacing): a probe there would not repeat one."""
    tl, rl = max(0.0, pl.travel_left_mm), max(0.0, pl.rotation_left_deg)
    ok = (s.distance_mm <= min(M, tl) + 1e-9) & (s.rotation_deg <= min(N, rl) + 1e-9)
    if earlier:
        E = np.array(earlier)
        ok &= np.hypot(s.grid[:, None, 0] - E[None, :, 0], s.grid[:, None, 1] - E[None, :, 1]).min(axis=1) > near
    return ok


def _episode_keeps_every_limit(name, M, N, travel, rotation, n, values, start=(0.0, 0.0), robot="planar",
                               repeats=True, spacing=1.0):
    """Every step within M, N and the budgets; a move past the step's paced allowance only when it
    offered no unprobed grid point (``borrow``); and no probe within FRESH_MM of an earlier one while
    some unprobed grid point was within the limits and what was left of the budgets."""
    p = _small(M, N, travel, rotation, n, start, robot, spacing)
    near = min(FRESH_MM, spacing / 2)  # the repeat distance: half the spacing on a grid finer than 1 mm
    pl = Planner(p, name, seed=1)
    earlier: list[np.ndarray] = []
    for t in range(n):
        s = pl.state()
        fresh = _fresh_within_the_limits(pl, s, M, N, earlier, near)
        prop = pl.ask()
        d, r = prop.diagnostics["travel_mm"], prop.diagnostics["rotation_deg"]
        assert d <= M + SLACK and r <= N + SLACK
        if d > 0 and prop.fallback != "borrow":  # a move: within this step's paced allowance
            assert d <= s.step_limit_mm + SLACK and r <= s.rotation_limit_deg + SLACK
        if prop.fallback == "borrow":  # ... unless that allowance held no unprobed grid point
            assert not (s.feasible_mask() & ~s.probed).any()
        assert prop.fallback != "guard"
        x = np.asarray(prop.point_mm, dtype=float)
        if repeats and t > 0 and fresh.any():
            gap = float(np.hypot(*(np.array(earlier) - x).T).min())
            assert gap > near, (name, t, prop.fallback, gap, int(fresh.sum()))
        earlier.append(x)
        pl.tell(prop.point_mm, values[t % len(values)])
        assert pl.travel_mm <= travel + SLACK and pl.rotation_deg <= rotation + SLACK
    assert pl.violations()["any"] == 0


episodes = {
    "M": st.floats(1.0, 4.0), "N": st.sampled_from([0.5, 2.0, 5.0, 30.0]),
    "travel": st.floats(2.0, 30.0), "rotation": st.one_of(st.floats(0.01, 2.0), st.floats(0.5, 40.0)),
    "n": st.integers(3, 12), "values": st.lists(st.sampled_from([0.0, 1.0, 0.5]), min_size=1, max_size=4),
    "start": st.tuples(st.integers(-5, 5), st.integers(-5, 5)).map(lambda p: (p[0] * 1.0, p[1] * 1.0)),
}


@pytest.mark.parametrize("name", PACED)
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**episodes)
def test_every_step_keeps_M_N_the_paced_allowance_and_the_budgets(name, **kw):
    _episode_keeps_every_limit(name, **kw)


@pytest.mark.parametrize("name", PACED)
def test_on_a_half_millimetre_grid_a_neighbour_is_a_fresh_point(name):
    """Every neighbour of a probe on a 0.5 mm grid lies 0.5 mm away, which counted as repeating it:
    lattice re-probed one point 23 times of 25 with 4.5 mm of travel left and fresh neighbours in reach."""
    _episode_keeps_every_limit(name, 0.5, 0.5, 5.0, 40.0, 20, [0.0, 1.0, 1.0], start=(2.5, 2.5), spacing=0.5)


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


@pytest.mark.parametrize("name", PACED[:3] + ("casadi_joint", "boundary"))
def test_a_spent_rotation_budget_leaves_moves_that_keep_the_base_angle(name):
    """0.01° of rotation for 6 probes, 30 mm of travel: once the rotation is spent no grid point
    near the probe keeps the bearing, yet no probe repeats an earlier one: the solvers move along
    the bearing from the base (``base_fixed``), off the grid, within every limit (before, they
    re-probed in place)."""
    if name == "casadi_joint":
        pytest.importorskip("casadi")
    p = _small(3.0, 5.0, 30.0, 0.01, 6, start=(2.0, 1.0))
    pl = Planner(p, name, seed=1)
    earlier, kinds = [], []
    for t in range(6):
        prop = pl.ask()
        x = np.asarray(prop.point_mm, dtype=float)
        if t:
            assert np.hypot(*(np.array(earlier) - x).T).min() > FRESH_MM, (t, prop.fallback)
        kinds.append(prop.fallback)
        earlier.append(x)
        pl.tell(x, 1.0 if t % 2 else 0.0)
    assert "base_fixed" in kinds
    assert pl.violations()["any"] == 0 and pl.rotation_deg <= 0.01 + SLACK


@pytest.mark.parametrize("values", [[0.0], [1.0], [0.5], [0.0, 1.0]])
def test_route_moves_to_a_fresh_point_when_its_plan_offers_no_move(values):
    """Tight limits and budgets (M = 1 mm, N = 0.5°, 2 mm / 1°): route's plan values nothing in
    reach, and the probe goes to the best unprobed point in reach, not back to x_{t−1}."""
    _episode_keeps_every_limit("route", M=1.0, N=0.5, travel=2.0, rotation=1.0, n=3, values=values, start=(0.0, 1.0))


def test_a_base_fixed_move_on_the_ur5_comes_with_its_joints():
    """Off the grid (the rotation budget spent, a move that keeps the shoulder pan), the proposal
    still carries the pose a robot loop sends the arm: six joint angles."""
    pytest.importorskip("pinocchio")
    pl = Planner(_small(3.0, 5.0, 30.0, 0.001, 6, robot="ur5"), "grid_exact", seed=1)
    kinds = []
    for t in range(6):
        prop = pl.ask()
        kinds.append(prop.fallback)
        assert prop.joints_deg is not None and np.shape(prop.joints_deg) == (6,), (t, prop.fallback)
        pl.tell(prop.point_mm, 0.0)
    assert "base_fixed" in kinds and pl.violations()["any"] == 0
