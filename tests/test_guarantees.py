"""Hard limits hold from any position: property tests over every constrained solver.

Every registered solver but the penalty forms (:data:`PENALTY`, whose limits are
soft by design) must say ``constrained = True``, so that the planner guards it;
each of them (found through ``solver_names()``, so a new one is covered without
editing this file) is run from random, mostly off-grid positions with tiny or no
M and N and random episode budgets, drawn as what is left once the robot's own
told moves are paid (so that most asks reach the solver, which the test
checks). The planner must never return a move over a limit, and the solver
itself must never need the planner's guard (zero replacements). With only the
rotation budget spent a solver is still asked and moves where the base angle
stays. A toy solver that forgets the budgets shows the property fails on a
solver that breaks a limit, guarded or not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from rasec_opt.planner import Planner, PlannerError
from rasec_opt.problem import ProblemError, load_problem, problem_from_dict
from rasec_opt.robots import rotation_deg
from rasec_opt.solvers import Proposal, Solver, make_solver, solver_names
from rasec_opt.solvers.base import stay_proposal

#: The paper's penalty forms and the acquisition baselines: they do not plan within M, N or
#: the budgets (their violations are counted, not prevented). Every other solver does.
PENALTY = {"rasec", "ras", "random", "unc", "evr", "ei", "ils-ucb", "lse"}
HARD = [n for n in solver_names() if n not in PENALTY]
CONSTRAINED = [n for n in solver_names() if make_solver(n).constrained]
SLOW = {"casadi_joint"}  # IPOPT: a few examples only
SLACK = 1e-6
SIZE = 8.0  # mm: a small patch keeps every solver fast


def test_every_solver_but_the_penalty_forms_is_constrained():
    assert PENALTY <= set(solver_names())
    assert set(CONSTRAINED) == set(HARD)
    assert {"grid_exact", "multistep", "casadi_joint", "route", "edge", "boundary", "bands", "lattice"} <= set(HARD)


def _problem(M, N, travel, rotation, base_y):
    c = {k: v for k, v in (("max_step_mm", M), ("max_base_rotation_deg", N), ("total_travel_mm", travel),
                           ("total_base_rotation_deg", rotation)) if v is not None and math.isfinite(v)}
    return problem_from_dict({
        "workspace": {"size_mm": [SIZE, SIZE], "spacing_mm": 1.0},
        "model": {"level": 0.5, "kernel": "SE", "params": {"l_mm": 2.0}},
        "robot": {"model": "planar", "start_mm": [0.0, 0.0], "base_mm": [0.0, base_y]},
        "constraints": c,
    }, source="<property>")


def _told_spends(told, base_y):
    """Travel (mm) and base rotation (deg) the robot's own told moves spend."""
    pl = Planner(_problem(None, None, None, None, base_y), "grid_exact")
    for x, y, v in told:
        pl.tell((x, y), v)
    return pl.travel_mm, pl.rotation_deg


def _budget(spent, left):
    """A budget with ``left`` still unspent after ``spent`` (None: no budget; a spent one is positive)."""
    return None if left is None else max(spent + left, SLACK / 2)


coord = st.one_of(st.floats(-SIZE / 2, SIZE / 2, allow_nan=False), st.integers(-4, 4).map(float))
#: M and N sometimes inf (no per-step limit: feasible_window has no disk window, lattice its
#: no-limits branch); the budgets are drawn as what is left once the robot's own told moves are
#: paid, so that every first ask reaches the solver (rotation 0: spent before it, travel left)
limits = {
    "M": st.one_of(st.floats(1.0, 3.0), st.floats(1.0, 3.0), st.just(math.inf)),
    "N": st.sampled_from([1e-6, 1e-3, 0.5, 5.0, 90.0, math.inf]),
    "travel": st.one_of(st.none(), st.floats(0.01, 20.0)),
    "rotation": st.one_of(st.none(), st.none(), st.floats(1e-4, 60.0), st.just(0.0)),
    "base_y": st.sampled_from([-6.0, -50.0]),
    "told": st.lists(st.tuples(coord, coord, st.floats(0, 1)), min_size=1, max_size=4),
    "steps": st.integers(2, 5),
}


def _check_episode(name, M, N, travel, rotation, base_y, told, steps):
    """``name``: a registered solver's name, or a solver instance; ``travel``, ``rotation``: what is
    left of the budgets after the told moves (None: no budget). Returns (asks, asks the solver answered)."""
    d0, r0 = _told_spends(told, base_y)
    problem = _problem(M, N, _budget(d0, travel), _budget(r0, rotation), base_y)
    opts = {"horizon": 2, "max_nodes": 2000} if name == "multistep" else {}
    pl = Planner(problem, name, **opts)
    calls = []
    propose = pl.solver.propose
    pl.solver.propose = lambda s: calls.append(1) or propose(s)
    for x, y, v in told:               # where the robot reports it landed (off the grid)
        pl.tell((x, y), v)
    assert (pl.travel_mm, pl.rotation_deg) == (d0, r0)
    c = problem.constraints
    robot = problem.robot
    for _ in range(steps):
        before_d, before_r = pl.travel_mm, pl.rotation_deg
        prev, prev_b = pl.position_mm, pl._base
        prop = pl.ask()
        d = float(np.hypot(*(prop.point_mm - prev)))
        b = prev_b if np.array_equal(prop.point_mm, prev) else float(robot.base_angle_deg(prop.point_mm[None, :])[0])
        r = float(rotation_deg(prev_b, b))
        assert prop.fallback != "guard", f"{name} proposed a move over a limit: {prop.diagnostics['guard']}"
        assert prop.feasible, f"{name}: the planner returned a move over a limit: {prop.diagnostics['broken']}"
        assert d <= M + SLACK and r <= N + SLACK
        assert d <= max(0.0, c.total_travel_mm - before_d) + SLACK
        assert r <= max(0.0, c.total_base_rotation_deg - before_r) + SLACK
        pl.tell(prop.point_mm, 0.3)
    v = pl.limits.violations([s.travel_mm for s in pl.steps[len(told):]], [s.rotation_deg for s in pl.steps[len(told):]])
    assert v["steps"] == 0 and v["step_mm"] == 0 and v["rotation_deg"] == 0
    return steps, len(calls)


def _run_property(name, examples, strategies):
    """Run the limit property; returns (examples, examples that asked the solver, asks, asks it answered)."""
    counts = np.zeros(4, dtype=int)

    @settings(max_examples=examples, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(**strategies)
    def prop(**kw):
        asks, answered = _check_episode(name, **kw)
        counts[:] += (1, answered > 0, asks, answered)

    prop()
    return counts.tolist()


@pytest.mark.parametrize("name", [n for n in HARD if n not in SLOW])
def test_constrained_solver_never_breaks_a_limit(name):
    # travel is left at the first ask of every example, so the solver must answer it; a travel
    # budget spent later skips it (about a quarter of the asks): the property cannot pass by never calling it
    examples, asked, asks, answered = _run_property(name, 25, limits)
    assert asked == examples and answered > asks / 2


@pytest.mark.parametrize("name", [n for n in HARD if n in SLOW])
def test_slow_constrained_solver_never_breaks_a_limit(name):
    examples, asked, _, _ = _run_property(name, 4, {**limits, "steps": st.just(2)})
    assert asked == examples


#: Solvers that stay when nothing within reach is worth a probe to them: route does the same with
#: N = 1e-6 deg and no budget, so its staying says nothing about the spent budget.
VALUE_OR_STAY = {"route"}
ray = {   # planar, the base at (0, base_y): the column x = 0 of the grid is a ray from the base
    "M": st.one_of(st.floats(1.0, 3.0), st.just(math.inf)),
    "N": st.sampled_from([1e-6, 0.5, 5.0, math.inf]),
    "base_y": st.sampled_from([-6.0, -50.0]),
    "told": st.lists(st.tuples(coord, coord, st.floats(0, 1)), max_size=3),
    "off": st.tuples(st.floats(0.5, SIZE / 2), st.sampled_from([-1.0, 1.0]), coord),
    "on_ray_y": coord,
    "rotation_share": st.floats(0.01, 1.0),
    "travel": st.one_of(st.none(), st.floats(2.0, 20.0)),
    "steps": st.integers(2, 4),
}


@pytest.mark.parametrize("name", [n for n in HARD if n not in SLOW])
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**ray)
def test_spent_rotation_budget_leaves_the_moves_that_keep_the_base_angle(name, **kw):
    _check_ray(name, **kw)


@pytest.mark.parametrize("name", [n for n in HARD if n in SLOW])
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**{**ray, "steps": st.just(2)})
def test_slow_spent_rotation_budget_leaves_the_moves_that_keep_the_base_angle(name, **kw):
    _check_ray(name, **kw)


def _check_ray(name, M, N, base_y, told, off, on_ray_y, rotation_share, travel, steps):
    """The robot's own moves overspend the rotation budget and end on a ray from the base, travel
    left: the solver is still asked (no ``budget_spent``), moves along the ray where an unprobed
    grid point on it is within reach, and never rotates the base or breaks a limit."""
    told = [*told, (off[0] * off[1], off[2], 0.2), (0.0, on_ray_y, 0.4)]
    d0, r0 = _told_spends(told, base_y)
    assert r0 > 0   # the off-ray point and the ray point have different base angles
    problem = _problem(M, N, _budget(d0, travel), r0 * rotation_share, base_y)
    opts = {"horizon": 2, "max_nodes": 2000} if name == "multistep" else {}
    pl = Planner(problem, name, **opts)
    for x, y, v in told:
        pl.tell((x, y), v)
    assert pl.limits.spent(pl.travel_mm, pl.rotation_deg) == ["total_base_rotation_deg"]
    for t in range(steps):
        s = pl.state()
        fresh = s.feasible_mask() & ~s.probed     # unprobed grid points within reach, base angle kept
        before_d, before_r = pl.travel_mm, pl.rotation_deg
        travel_left = not pl.limits.no_move_left(before_d, before_r)
        prop = pl.ask()
        assert prop.fallback != "guard" and prop.feasible
        assert (prop.fallback == "budget_spent") != travel_left, prop.fallback   # only a spent travel stops it
        d, r = prop.diagnostics["travel_mm"], prop.diagnostics["rotation_deg"]
        assert r <= SLACK and not pl.limits.broken(d, r, before_d, before_r)
        if t == 0 and fresh.any() and name not in VALUE_OR_STAY:
            assert d > 0, f"{name} stayed though {int(fresh.sum())} grid points on the ray were within reach"
        pl.tell(prop.point_mm, 0.3)
    assert pl.limits.violations([q.travel_mm for q in pl.steps[len(told):]],
                                [q.rotation_deg for q in pl.steps[len(told):]])["any"] == 0


class _ForgetsBudgets(Solver):
    """A broken solver: the farthest unprobed grid point within M and N, the budgets forgotten
    (it reads ``max_step_mm`` where ``step_limit_mm`` is meant)."""

    name = "forgets_budgets"

    def propose(self, s):
        ok = (s.distance_mm <= s.max_step_mm) & (s.rotation_deg <= s.max_base_rotation_deg) & ~s.probed
        if not ok.any():
            return stay_proposal(s)
        i = int(np.argmax(np.where(ok, s.distance_mm, -1.0)))
        return Proposal(s.grid[i].copy(), i, 0.0, True)


@pytest.mark.parametrize("constrained", [True, False], ids=["guarded", "unguarded"])
def test_the_property_fails_on_a_solver_that_breaks_a_limit(constrained):
    """Guarded, the planner replaces its moves (the solver needed the guard); unguarded, they break a budget."""
    toy = type("Toy", (_ForgetsBudgets,), {"constrained": constrained})
    # every example can expose it: less than half a grid spacing of travel is left, M >= 1 mm and
    # N wide, so the farthest unprobed grid point within M (always more than 0.5 mm away, and
    # there are unprobed ones: 1 to 4 told points, 81 grid points) is over the travel budget
    breaks = {**limits, "M": st.one_of(st.floats(1.0, 3.0), st.just(math.inf)), "N": st.sampled_from([90.0, math.inf]),
              "travel": st.floats(0.01, 0.49)}

    @settings(max_examples=20, deadline=None, database=None, derandomize=True, phases=[Phase.generate],
              report_multiple_bugs=False)
    @given(**breaks)
    def prop(**kw):
        _check_episode(toy(), **kw)

    with pytest.raises(AssertionError, match="proposed a move over a limit" if constrained else "returned a move over a limit"):
        prop()


class _Creeps(Solver):
    """A constrained solver that turns the base by 0.9e-6 deg a step, off the grid: each step is
    within the per-move slack, but the steps add up."""

    name = "creeps"
    constrained = True

    def propose(self, s):
        base = np.array([0.0, -50.0])
        v = np.asarray(s.prev_mm, dtype=float) - base
        a = math.radians(0.9e-6)
        x = base + np.array([v[0] * math.cos(a) - v[1] * math.sin(a), v[0] * math.sin(a) + v[1] * math.cos(a)])
        return Proposal(x, None, 0.0, True)


@pytest.mark.parametrize("budget_deg", [2e-6, 1e-7])
def test_a_budget_is_kept_in_total_not_move_by_move(budget_deg):
    """The slack is given once: moves each within it cannot add up past the budget."""
    pl = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0], "base_mm": [0, -50]},
                  "constraints": {"total_base_rotation_deg": budget_deg}}, _Creeps())
    for _ in range(40):
        prop = pl.ask()
        pl.tell(prop.point_mm, 0.3)
    assert pl.rotation_deg <= budget_deg + SLACK
    assert any(q.proposal.get("fallback") == "guard" for q in pl.steps)


@pytest.mark.parametrize("name", ["grid_exact", "lattice", "edge"])
def test_an_off_grid_probe_still_moves_along_its_ray_after_the_rotation_budget(name):
    """Told off the grid past a spent rotation budget, the grid point on the same ray from the base
    rotates by about 1e-14 deg in floats: rounding, so the solver's move along the ray stands."""
    pl = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]},
                  "constraints": {"total_base_rotation_deg": 2.0}}, name)
    for pt in [(0, 0), (10, 0), (-19.887996509184603, -4.541722264720903)]:
        pl.ask()
        pl.tell(pt, 0.3)
    props = []
    for k in range(6):
        props.append(pl.ask())
        pl.tell(props[-1].point_mm, 0.3 + 0.01 * k)
    assert not any(p.fallback == "guard" for p in props)
    assert any(p.diagnostics["travel_mm"] > 0 for p in props)
    assert all(p.diagnostics["rotation_deg"] <= 1e-9 for p in props)


@pytest.mark.parametrize("name", ["grid_exact", "multistep", "casadi_joint", "edge", "boundary", "bands", "lattice"])
def test_issue_example_stays_exactly_where_it_is(name):
    """Planar, M = 1 mm, N = 1e-6 deg, told off the grid: the only feasible move is to stay."""
    pl = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]},
                  "constraints": {"max_step_mm": 1, "max_base_rotation_deg": 1e-6}}, name)
    pl.tell((0.37, 0.41), 0.2)
    p = pl.ask()
    assert p.point_mm.tolist() == [0.37, 0.41] and p.index is None
    assert p.feasible and p.fallback == "stay"
    assert p.diagnostics["travel_mm"] == 0.0 and p.diagnostics["rotation_deg"] == 0.0


# ------------------------------------------------------------------ the guard
class _Wild(Solver):
    """Proposes the far corner whatever the limits."""

    name = "wild"

    def propose(self, s):
        return Proposal(s.grid[-1].copy(), len(s.grid) - 1, 1.0, True)


class _WildConstrained(_Wild):
    constrained = True


def test_guard_replaces_a_constrained_solvers_bad_proposal_by_the_stay():
    pl = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]},
                  "constraints": {"max_step_mm": 5}}, _WildConstrained())
    pl.tell((0.25, 0.5), 0.1)
    p = pl.ask()
    assert p.fallback == "guard" and p.feasible
    assert p.point_mm.tolist() == [0.25, 0.5] and p.index is None
    g = p.diagnostics["guard"]
    assert g["broken"] == ["max_step_mm"] and g["point_mm"] == [25.0, 25.0]
    pl.tell(p.point_mm, 0.1)
    assert pl.steps[-1].proposal["fallback"] == "guard"   # recorded with the probe
    assert pl.violations()["any"] == 0


def test_unconstrained_solver_is_flagged_and_counted_not_replaced():
    pl = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]},
                  "constraints": {"max_step_mm": 5, "total_travel_mm": 20}}, _Wild())
    pl.tell((0, 0), 0.1)
    p = pl.ask()
    assert p.point_mm.tolist() == [25.0, 25.0] and not p.feasible and p.fallback is None
    assert p.diagnostics["broken"] == ["max_step_mm", "total_travel_mm"]
    pl.tell(p.point_mm, 0.1)
    v = pl.violations()
    assert v["steps"] == 1 and v["budget_steps"] == 1 and v["any"] == 1
    assert v["travel_over_budget_mm"] == pytest.approx(math.hypot(25, 25) - 20)


def test_spent_budget_re_probes_where_it_stands_and_says_so():
    pl = Planner("paper_two_rings", "grid_exact", total_travel_mm=12.0)
    for _ in range(40):  # paced: about one grid spacing a probe once the budget is short
        if pl.limits.no_move_left(pl.travel_mm, pl.rotation_deg):
            break
        p = pl.ask()
        pl.tell(p.point_mm, 0.0)
    assert 12.0 - SLACK <= pl.travel_mm <= 12.0 + SLACK
    p = pl.ask()
    assert p.fallback == "budget_spent" and p.diagnostics["budget_spent"] == ["total_travel_mm"]
    assert p.point_mm.tolist() == pl.position_mm.tolist() and p.diagnostics["travel_mm"] == 0.0
    assert pl.violations()["any"] == 0


def test_only_a_spent_travel_budget_leaves_no_move():
    from rasec_opt.limits import Limits

    lim = Limits(total_travel_mm=10.0, total_base_rotation_deg=3.0)
    assert lim.spent(5.0, 4.0) == ["total_base_rotation_deg"] and not lim.no_move_left(5.0, 4.0)
    assert lim.spent(10.0, 1.0) == ["total_travel_mm"] and lim.no_move_left(10.0, 1.0)
    assert lim.no_move_left(10.0 - 1e-7, 3.0) and not lim.no_move_left(9.9, 3.0)
    assert not Limits().no_move_left(1e9, 1e9)


# ------------------------------------------------------------------ budgets
@pytest.mark.parametrize("value", ["0", "-3.0", "nan", '"400"', "true"])
@pytest.mark.parametrize("key", ["total_travel_mm", "total_base_rotation_deg"])
def test_bad_budget_in_a_file_names_the_file_and_the_key(tmp_path, key, value):
    f = tmp_path / "b.toml"
    f.write_text(f"[model]\nlevel = 0.5\n[constraints]\n{key} = {value}\n")
    with pytest.raises(ProblemError, match=rf"b\.toml: constraints\.{key}: expected"):
        load_problem(f)


@pytest.mark.parametrize("value", [0, -1.0, math.nan, "400", True])
def test_bad_budget_in_the_planner_and_overrides(value):
    with pytest.raises(PlannerError, match="total_travel_mm: expected a positive number"):
        Planner("paper_two_rings", "grid_exact", total_travel_mm=value)
    with pytest.raises(ProblemError, match="constraints.total_base_rotation_deg: expected"):
        load_problem("paper_two_rings").with_overrides(total_base_rotation_deg=value)


@pytest.mark.parametrize("value", [0, -2.0, "400", True, math.nan])
def test_bad_budget_in_a_preset_names_the_file_and_the_key(value):
    from rasec_opt.presets import PresetError, preset_from_dict

    with pytest.raises(PresetError, match=r"p\.toml: problem\.total_travel_mm: expected a positive number"):
        preset_from_dict({"solver": "grid_exact", "problem": {"total_travel_mm": value}}, source="p.toml")


def test_preset_budget_applies():
    from rasec_opt.presets import preset_from_dict

    pr = preset_from_dict({"solver": "grid_exact", "problem": {"total_travel_mm": 100, "total_base_rotation_deg": 30}})
    p = pr.apply(load_problem("paper_two_rings"))
    assert (p.constraints.total_travel_mm, p.constraints.total_base_rotation_deg) == (100.0, 30.0)


def test_budget_smaller_than_M_is_valid_and_binds():
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=10.0, total_travel_mm=3.0)
    pl = Planner(p, "grid_exact")
    for _ in range(6):
        q = pl.ask()
        pl.tell(q.point_mm, 0.0)
    assert 0 < pl.travel_mm <= 3.0 + SLACK and pl.violations()["any"] == 0


def test_resumed_planner_keeps_budgets_and_consumption_exactly(tmp_path):
    f = tmp_path / "s.json"
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=8.0, max_base_rotation_deg=4.0)
    pl = Planner(p, "grid_exact", state_path=f, total_travel_mm=40.0, total_base_rotation_deg=15.0)
    for _ in range(8):
        q = pl.ask()
        pl.tell(q.point_mm + 0.01, 0.0)  # the robot lands a little off
    back = Planner.load(f, state_path=None)
    assert back.problem.constraints.total_travel_mm == 40.0 and back.problem.constraints.total_base_rotation_deg == 15.0
    assert back.travel_mm == pl.travel_mm and back.rotation_deg == pl.rotation_deg
    assert back.travel_left_mm == pl.travel_left_mm
    a, b = pl.ask(), back.ask()
    assert a.point_mm.tolist() == b.point_mm.tolist() and a.fallback == b.fallback
