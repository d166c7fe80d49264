"""multistep: branch and bound is exact, every planned step is feasible, SCP is checked."""

from __future__ import annotations

import math

import numpy as np
import pytest
from multistep_oracles import exhaustive_plan, plan_objective

from rasec_opt.acquisition import StepState
from rasec_opt.episode import run_episode
from rasec_opt.gp import GridGP
from rasec_opt.kernels import SEOU
from rasec_opt.problem import Problem, Workspace, load_problem, problem_from_dict
from rasec_opt.robots import PlanarRobot, rotation_deg
from rasec_opt.solvers import make_solver
from rasec_opt.solvers.grid_exact import GridExact
from rasec_opt.solvers.multistep import ContinuousObjective, Multistep, MultistepOptions, PlanModel


def small_state(seed: int, size_mm=10.0, n_probes=6, M=3.0, N=3.0, on_grid=True) -> StepState:
    """A random posterior on an 11 x 11 grid (1 mm), the probe at a random point."""
    rng = np.random.default_rng(seed)
    ws = Workspace((size_mm, size_mm), 1.0)
    grid = ws.grid
    gp = GridGP(SEOU(l1_mm=4.0, l2_mm=3.5, alpha=0.25, beta=0.1), grid, noise_std=1e-3, prior_mean=0.5)
    probed = np.zeros(len(grid), bool)
    pick = rng.choice(len(grid), n_probes, replace=False)
    for i in pick:
        gp.add(grid[i], float(rng.random() > 0.5))
        probed[i] = True
    robot = PlanarRobot((0.0, -50.0))
    gb = robot.base_angle_deg(grid)
    prev = grid[pick[-1]].copy() if on_grid else grid[pick[-1]] + rng.uniform(-0.4, 0.4, 2)
    return StepState(
        grid=grid, mu=gp.mean, sigma=gp.std, level=0.5, prev_mm=prev,
        prev_base_deg=float(robot.base_angle_deg(prev[None])[0]), grid_base_deg=gb,
        probed=probed, gp=gp, t=n_probes, max_step_mm=M, max_base_rotation_deg=N,
        spacing_mm=1.0, shape=ws.shape, robot=robot,
    )


def check_plan(s: StepState, plan_mm, budget_mm=None, budget_deg=None):
    """Every planned step within M and N from the previous waypoint (exact), and the budgets."""
    P = np.vstack([s.prev_mm, np.asarray(plan_mm)])
    d = np.linalg.norm(np.diff(P, axis=0), axis=1)
    b = np.asarray(s.robot.base_angle_deg(P), dtype=float)
    b[0] = s.prev_base_deg
    r = rotation_deg(b[:-1], b[1:])
    assert np.all(d <= s.max_step_mm + 1e-9), d
    assert np.all(r <= s.max_base_rotation_deg + 1e-9), r
    if budget_mm is not None:
        assert d.sum() <= budget_mm + 1e-9
    if budget_deg is not None:
        assert r.sum() <= budget_deg + 1e-9


CASES = [
    # (seed, H, M, N, options)
    (0, 2, 3.0, 3.0, {}),
    (1, 2, 3.0, 2.0, {"K_d": 0.3, "K_beta": 0.3}),
    (2, 2, 2.5, 4.0, {"theta": 0.2, "discount": 0.7}),
    (3, 2, 3.0, 3.0, {"budget_mm": 4.0}),
    (4, 3, 2.0, 3.0, {}),
    (5, 3, 2.0, 2.5, {"K_d": 0.5, "K_beta": 0.1}),
    (6, 3, 2.2, 3.0, {"budget_deg": 3.0, "theta": 0.7}),
]


@pytest.mark.parametrize("seed,H,M,N,opts", CASES)
def test_branch_and_bound_equals_exhaustive(seed, H, M, N, opts):
    s = small_state(seed, M=M, N=N, on_grid=seed % 2 == 0)
    solver = Multistep(horizon=H, **opts)
    srch, _ = solver.search(s)
    ref_opts = {k: opts[k] for k in ("theta", "K_d", "K_beta", "discount", "budget_mm", "budget_deg") if k in opts}
    ref_obj, ref_plan = exhaustive_plan(s, H, **ref_opts)
    assert ref_plan is not None
    assert srch.best_obj == pytest.approx(ref_obj, abs=1e-9)
    # the objective the search claims is the one the independent reference computes
    kw = {k: ref_opts[k] for k in ("theta", "K_d", "K_beta", "discount") if k in ref_opts}
    assert plan_objective(s, srch.best_plan, **kw) == pytest.approx(srch.best_obj, abs=1e-9)
    assert srch.best_plan == ref_plan
    check_plan(s, s.grid[list(srch.best_plan)], opts.get("budget_mm"), opts.get("budget_deg"))
    assert not any(s.probed[list(srch.best_plan)]) and len(set(srch.best_plan)) == H


@pytest.mark.parametrize("H", [2, 3])
def test_pruning_never_changes_the_result_on_the_full_grid(H):
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=6.0, max_base_rotation_deg=4.0)
    res = run_episode(p, "grid_exact", seed=3, n_probes=12)
    s = res.planner.state()
    solver = Multistep(horizon=H, K_d=0.1, K_beta=0.1)
    pruned, _ = solver.search(s, bound=True)
    full, _ = solver.search(s, bound=False)
    assert pruned.best_plan == full.best_plan
    assert pruned.best_obj == pytest.approx(full.best_obj, abs=1e-12)
    assert pruned.nodes < full.nodes  # the bound did prune something


def test_horizon_one_is_grid_exact():
    p = load_problem("paper_three_rings").with_overrides(max_step_mm=8.0, max_base_rotation_deg=4.0)
    a = run_episode(p, "grid_exact", seed=1, n_probes=15, solver_options={"K_d": 0.1, "K_beta": 0.1})
    b = run_episode(p, "multistep", seed=1, n_probes=15,
                    solver_options={"horizon": 1, "K_d": 0.1, "K_beta": 0.1})
    np.testing.assert_array_equal(a.probes, b.probes)


def test_fantasy_matches_gp_variance_after():
    s = small_state(7, M=3.0, N=3.0)
    m = PlanModel(s, 0.5, 0.0, 0.0)
    path = [int(i) for i in np.flatnonzero(~s.probed)[[3, 20, 41]]]
    Lf = np.zeros((0, 0))
    for k, i in enumerate(path):
        vy = m.fantasy_rows(path[:k], Lf, np.array([i]))
        var_i = m.var0[i] - float(np.sum(vy ** 2))
        Lf = m.extend(Lf, vy[:, 0], var_i)
    Y = np.arange(len(s.grid))
    v = m.fantasy_rows(path, Lf, Y)
    np.testing.assert_allclose(m.var0 - np.sum(v * v, axis=0), s.gp.variance_after(s.grid[path]), atol=1e-9)


def test_continuous_objective_agrees_on_grid_plans():
    s = small_state(8, M=3.0, N=3.0, on_grid=False)
    solver = Multistep(horizon=3, K_d=0.2, K_beta=0.2)
    srch, m = solver.search(s)
    J = ContinuousObjective(m, np.ones(3))
    assert J(s.grid[list(srch.best_plan)][None])[0] == pytest.approx(srch.best_obj, abs=1e-9)


@pytest.mark.parametrize("H", [2, 3])
def test_every_planned_step_is_feasible_in_an_episode(H):
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=5.0, max_base_rotation_deg=3.0)
    res = run_episode(p, "multistep", seed=2, n_probes=25, solver_options={"horizon": H})
    assert res.violations["steps"] == 0
    s = None
    for t, diag in enumerate(res.diagnostics[1:], start=1):
        assert len(diag["plan_mm"]) >= 1 and diag["bound_gap"] == 0.0
        # re-check the whole plan from the position the robot was in
        prev = res.probes[t - 1, :2]
        P = np.vstack([prev, np.asarray(diag["plan_mm"])])
        d = np.linalg.norm(np.diff(P, axis=0), axis=1)
        b = p.robot.base_angle_deg(P)
        assert np.all(d <= 5.0 + 1e-9)
        assert np.all(rotation_deg(b[:-1], b[1:]) <= 3.0 + 1e-9)
        np.testing.assert_allclose(P[1], res.probes[t, :2])  # the first step was executed
    del s


def test_scp_is_feasible_or_falls_back():
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=8.0, max_base_rotation_deg=4.0)
    res = run_episode(p, "multistep", seed=4, n_probes=14,
                      solver_options={"horizon": 2, "variant": "scp", "K_d": 0.1, "K_beta": 0.1})
    assert res.violations["steps"] == 0
    statuses = [d.get("scp_status") for d in res.diagnostics[1:]]
    assert all(st in ("improved", "no_improvement", "solver_error") for st in statuses)
    for t, d in enumerate(res.diagnostics[1:], start=1):
        if d["scp_status"] == "solver_error":
            assert d["fallback"] == "discrete"
        prev = res.probes[t - 1, :2]
        P = np.vstack([prev, np.asarray(d["plan_mm"])])
        b = p.robot.base_angle_deg(P)
        assert np.all(np.linalg.norm(np.diff(P, axis=0), axis=1) <= 8.0 + 1e-9)
        assert np.all(rotation_deg(b[:-1], b[1:]) <= 4.0 + 1e-9)


def test_scp_never_lowers_the_planning_objective():
    s = small_state(9, size_mm=20.0, M=4.0, N=4.0)
    exact = Multistep(horizon=2, K_d=0.1, K_beta=0.1)
    scp = Multistep(horizon=2, K_d=0.1, K_beta=0.1, variant="scp")
    a, b = exact.propose(s), scp.propose(s)
    assert b.diagnostics["plan_objective"] >= a.diagnostics["plan_objective"] - 1e-12
    check_plan(s, b.diagnostics["plan_mm"])


def test_time_limit_is_anytime_and_reports_a_gap():
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=15.0, max_base_rotation_deg=8.0)
    res = run_episode(p, "grid_exact", seed=0, n_probes=10)
    s = res.planner.state()
    prop = Multistep(horizon=3, time_limit_ms=1e-3).propose(s)
    full = Multistep(horizon=3, max_nodes=None).propose(s)
    assert prop.diagnostics["timed_out"] and prop.fallback is None
    assert len(prop.diagnostics["plan_mm"]) == 3
    gap = prop.diagnostics["bound_gap"]
    # where the deadline falls depends on the machine: before the bounds are done the search
    # finishes greedily and says it has no bound (None); after, the bound it reports is valid
    if prop.diagnostics["greedy_finish"]:
        assert gap is None
    else:
        assert gap >= 0.0
        # the true optimum lies within the reported gap
        assert full.diagnostics["plan_objective"] <= prop.diagnostics["plan_objective"] + gap + 1e-9
    check_plan(s, prop.diagnostics["plan_mm"])


def test_same_seed_same_trace():
    p = load_problem("paper_three_rings").with_overrides(max_step_mm=10.0, max_base_rotation_deg=5.0)
    opts = {"horizon": 3, "K_d": 0.1, "K_beta": 0.1}
    a = run_episode(p, "multistep", seed=5, n_probes=15, solver_options=opts)
    b = run_episode(p, "multistep", seed=5, n_probes=15, solver_options=opts)
    np.testing.assert_array_equal(a.probes, b.probes)
    assert [d["plan_index"] for d in a.diagnostics[1:]] == [d["plan_index"] for d in b.diagnostics[1:]]


def test_exhausted_neighbourhood_shortens_the_horizon():
    s = small_state(10, M=1.0, N=10.0)
    s.probed[:] = True
    x = int(np.argmin(np.hypot(*(s.grid - s.prev_mm).T)))
    nbrs = np.flatnonzero(np.hypot(*(s.grid - s.grid[x]).T) <= 1.0)
    free = [i for i in nbrs if i != x][:1]
    s.probed[free] = False  # one free neighbour, and nothing beyond it
    s.prev_mm = s.grid[x].copy()
    s.prev_base_deg = float(s.grid_base_deg[x])
    s.__dict__.pop("_dist", None), s.__dict__.pop("_rot", None)
    prop = Multistep(horizon=3).propose(s)
    assert prop.index == free[0]
    assert prop.diagnostics["horizon_used"] < 3


def test_bad_options_are_named():
    with pytest.raises(Exception, match="horizon"):
        make_solver("multistep", horizon=0)
    with pytest.raises(Exception, match="variant"):
        make_solver("multistep", variant="magic")
    with pytest.raises(Exception, match="discount"):
        make_solver("multistep", discount=0.0)
    assert isinstance(make_solver("multistep", horizon=2), Multistep)
    assert not math.isnan(GridExact().theta)


def test_pareto_rows_pair_seeds_and_summarise(monkeypatch, tmp_path):
    """The study's plumbing on a fake episode runner: pairing, references, summary, plot."""
    from rasec_opt import bench, plots
    from rasec_opt.studies import pareto

    calls = []

    def fake(task):
        solver, seed, opts = task.preset.solver, task.seed, task.preset.options
        calls.append((solver, seed))
        K = opts.get("K_d", 0.0)
        H = opts.get("horizon", 1)
        f1 = 0.8 + 0.01 * seed + (0.02 * (H - 1) if solver == "multistep" else 0.0) - 0.05 * K
        return {"problem": "paper_two_rings", "f1": f1, "travel_mm": 400.0 - 100 * K + seed,
                "rotation_deg": 200.0 - 50 * K, "step_travel_mm": [0.0, 5.0],
                "step_rotation_deg": [0.0, 2.0], "step_ms": [0.0, 1.0]}

    monkeypatch.setattr(bench, "run_task", fake)
    rows = pareto.pareto_rows(problems=("paper_two_rings",), trials=3, quick=True)  # quick: <= 5 trials
    assert len(rows) == 6 + 3 * 2 * 3
    assert sorted({s for _, s in calls}) == [0, 1, 2]
    ms = [r for r in rows if r["solver"] == "multistep" and r["H"] == 3 and r["K"] == 0.0]
    assert all(r["reference"].startswith("grid_exact") for r in ms)
    assert all(r["f1_diff"] == pytest.approx(0.04) and r["f1_se"] == pytest.approx(0.0, abs=1e-12) for r in ms)
    text = pareto.pareto_summary(rows)
    assert "multistep H=3 pure vs grid_exact pure: F1 +0.040" in text
    files = plots.plot_pareto(rows, tmp_path / "fig")
    assert all(f.exists() and f.stat().st_size > 0 for f in files)


def test_node_budget_is_deterministic_and_its_gap_valid():
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=15.0, max_base_rotation_deg=8.0)
    s = run_episode(p, "grid_exact", seed=1, n_probes=20).planner.state()
    full = Multistep(horizon=3, max_nodes=None).propose(s)
    a = Multistep(horizon=3, max_nodes=30).propose(s)
    b = Multistep(horizon=3, max_nodes=30).propose(s)
    assert a.diagnostics["node_capped"] and a.diagnostics["plan_index"] == b.diagnostics["plan_index"]
    assert full.diagnostics["nodes"] > 30
    assert a.diagnostics["plan_objective"] <= full.diagnostics["plan_objective"] + 1e-12
    assert full.diagnostics["plan_objective"] <= a.diagnostics["plan_objective"] + a.diagnostics["bound_gap"] + 1e-9


def patch_problem(size_mm: float, constraints: dict) -> Problem:
    """A small square patch (1 mm grid) with one band, for searches that grow fast."""
    return problem_from_dict({"workspace": {"size_mm": [size_mm, size_mm]}, "constraints": constraints,
                              "phantom": {"regions": [{"shape": "rect", "center_mm": [0, 0],
                                                       "size_mm": [size_mm / 2, 3]}]}}, source="patch")


def test_the_default_node_budget_binds_not_the_clock_and_repeats_exactly():
    """Same seed, same result by default: where the search is cut short it is the node budget
    that cuts it (deterministic), so two runs give the same probes and plans."""
    defaults = MultistepOptions()
    assert defaults.time_limit_ms is None and defaults.max_nodes is not None
    p = patch_problem(20.0, {"max_step_mm": 10.0, "max_base_rotation_deg": 90.0})
    runs = [run_episode(p, "multistep", seed=3, n_probes=3, solver_options={"horizon": 6}) for _ in range(2)]
    a, b = (r.diagnostics[1:] for r in runs)
    assert any(d["node_capped"] for d in a) and not any(d["timed_out"] for d in a + b)
    assert all(d["nodes"] >= defaults.max_nodes for d in a if d["node_capped"])
    np.testing.assert_array_equal(runs[0].probes, runs[1].probes)
    assert [d["plan_index"] for d in a] == [d["plan_index"] for d in b]
    assert [d["bound_gap"] for d in a] == [d["bound_gap"] for d in b]


def test_costly_bounds_finish_the_first_plan_greedily_without_a_clock():
    """The bounds of the first plan are charged to the node budget too: past it, the plan is
    finished greedily (gap unknown), the same way on every run, every limit kept."""
    s = run_episode(patch_problem(30.0, {}), "grid_exact", seed=0, n_probes=5).planner.state()
    solver = Multistep(horizon=5, max_nodes=1, reach_points=None)   # unlimited M, N: each bound table spans the grid
    d = solver.propose(s).diagnostics
    assert d["greedy_finish"] and d["node_capped"] and not d["timed_out"]
    assert d["bound_gap"] is None and len(d["plan_mm"]) == 5
    assert solver.propose(s).diagnostics["plan_index"] == d["plan_index"]
    small = small_state(4, M=3.0, N=10.0)   # cheap bounds: the first plan keeps them, its gap is known
    d = Multistep(horizon=4, max_nodes=1).propose(small).diagnostics
    assert not d["greedy_finish"] and d["node_capped"] and d["bound_gap"] >= 0.0
    check_plan(small, d["plan_mm"])


def test_without_a_step_limit_a_later_planned_step_reaches_a_capped_disk_and_limited_tables_are_unchanged():
    """With no step limit every point's neighbour table would hold the whole grid (51 x 51: 1.1 GB);
    ``reach_points`` caps the disk a planned step after the first may reach, the first step stays
    free, and where M's disk is smaller than the cap the table is exactly the uncapped one."""
    from rasec_opt.solvers.multistep.model import Neighbours
    s = small_state(2, M=3.0, N=10.0)
    m = PlanModel(s, 0.5, 0.5, 0.5)
    a, b = Neighbours(m, 3.0, 10.0, None), Neighbours(m, 3.0, 10.0, 40)   # r = 3 cells: 29 offsets < 40
    np.testing.assert_array_equal(a.Z, b.Z)
    np.testing.assert_array_equal(a.dist, b.dist)
    free = Neighbours(m, math.inf, math.inf, 40)                          # r = floor(sqrt(40 / pi)) = 3
    assert len(free.dist) <= 40 and free.dist.max() <= 3.0 + 1e-9
    assert len(Neighbours(m, math.inf, math.inf, None).dist) == 23 ** 2  # uncapped: every offset of 11 x 11
    s = small_state(2, M=math.inf, N=math.inf)
    plan = np.asarray(Multistep(horizon=2, reach_points=40).propose(s).diagnostics["plan_mm"])
    assert np.hypot(*(plan[1] - plan[0])) <= 3.0 + 1e-9
    first = Multistep(horizon=1).propose(s)                                # H = 1: grid_exact's point
    assert np.allclose(first.point_mm, GridExact().propose(s).point_mm)
