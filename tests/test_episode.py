import numpy as np
import pytest

from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem
from rasec_opt.solvers import SolverError, make_solver, solver_names

PROBLEM = load_problem("paper_two_rings")

BASELINES = ["random", "unc", "evr", "ei", "ils-ucb", "lse", "ras", "rasec", "grid_exact"]


@pytest.mark.parametrize("solver", BASELINES)
def test_same_seed_same_trace(solver):
    a = run_episode(PROBLEM, solver, seed=3, n_probes=12)
    b = run_episode(PROBLEM, solver, seed=3, n_probes=12)
    assert np.array_equal(a.probes, b.probes)
    assert np.array_equal(a.f1, b.f1)


def test_seeds_differ_and_first_probe_is_start():
    a = run_episode(PROBLEM, "rasec", seed=0, n_probes=5)
    b = run_episode(PROBLEM, "rasec", seed=1, n_probes=5)
    assert not np.array_equal(a.probes[0], b.probes[0])
    assert np.array_equal(a.probes[0, :2], a.planner.start_mm)


def test_energy_accounting_matches_probes():
    r = run_episode(PROBLEM, "rasec", seed=0, n_probes=20)
    P = np.vstack([r.planner.start_mm, r.probes[:, :2]])
    travel = np.sum(np.hypot(*np.diff(P, axis=0).T))
    assert r.final["travel_mm"] == pytest.approx(travel)
    beta = np.degrees(np.arctan2(P[:, 1] + 50, P[:, 0]))
    assert r.final["rotation_deg"] == pytest.approx(np.sum(np.abs(np.diff(beta))))


def test_rasec_uses_less_energy_than_ras():
    e = [run_episode(PROBLEM, s, seed=0) for s in ("ras", "rasec")]
    assert e[1].final["travel_mm"] < 0.6 * e[0].final["travel_mm"]
    assert e[1].final["rotation_deg"] < 0.5 * e[0].final["rotation_deg"]


def test_registry_and_option_errors():
    assert set(BASELINES) <= set(solver_names())
    with pytest.raises(SolverError, match="expected one of"):
        make_solver("nope")
    with pytest.raises(SolverError, match="unknown option 'gamma'"):
        make_solver("rasec", gamma=1)
    with pytest.raises(SolverError, match="theta"):
        make_solver("rasec", theta=2)


def test_probes_are_not_repeated_by_scoring_solvers():
    r = run_episode(PROBLEM, "unc", seed=0, n_probes=40)
    assert len(np.unique(r.probes[:, :2], axis=0)) == 40
