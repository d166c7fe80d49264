"""The region-model solvers (edge, boundary, bands, lattice) under limits, the random-layout problem and the quality study."""

import math

import numpy as np
import pytest

from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem
from rasec_opt.solvers import SolverError, make_solver, solver_names
from rasec_opt.solvers.edge import straddling_pairs
from rasec_opt.studies.quality import quality_rows, quality_table

# the region-model solvers (constrained: they keep the hard limits they are given); boundary with a
# small candidate set keeps the tests fast (everything else they share is in test_solver_contract.py)
SOLVERS = [("edge", {}), ("edge", {"K_d": 0.5, "K_beta": 0.5}), ("boundary", {"candidates": 40}),
           ("bands", {}), ("bands", {"K_d": 0.5, "K_beta": 0.5}), ("lattice", {}), ("lattice", {"K_d": 0.5, "K_beta": 0.5})]
IDS = ["edge", "edge-energy", "boundary", "bands", "bands-energy", "lattice", "lattice-energy"]


@pytest.fixture(scope="module")
def two_rings():
    return load_problem("paper_two_rings")


def test_registered():
    assert {"edge", "boundary"} <= set(solver_names())
    with pytest.raises(SolverError):
        make_solver("edge", w_explore=-1.0)
    with pytest.raises(SolverError):
        make_solver("boundary", kappa=0.0)




@pytest.mark.parametrize("solver,opts", SOLVERS, ids=IDS)
def test_hard_limits_respected(two_rings, solver, opts):
    p = two_rings.with_overrides(max_step_mm=6.0, max_base_rotation_deg=4.0)
    r = run_episode(p, solver, seed=1, n_probes=15, solver_options=opts, record_every_step=False)
    assert r.violations["steps"] == 0
    assert np.all(r.step_travel_mm <= 6.0 + 1e-6)
    assert np.all(r.step_rotation_deg <= 4.0 + 1e-6)




def test_straddling_pairs_gabriel():
    X = np.array([[0.0, 0.0], [4.0, 0.0], [2.0, 0.5], [10.0, 0.0]])
    y = np.array([1.0, 0.0, 1.0, 0.0])
    a, b = straddling_pairs(X, y, 0.5)
    pairs = set(zip(a.tolist(), b.tolist()))
    assert (2, 1) in pairs          # neighbours
    assert (0, 1) not in pairs      # probe 2 sits inside the circle on 0-1
    assert (0, 3) not in pairs      # probes 1, 2 lie in between


def test_regression_edge_two_rings_seed2(two_rings):
    """paper_two_rings, seed 2, 60 probes: edge 0.887 (measured with the SE-OU defaults)."""
    e = run_episode(two_rings, "edge", seed=2, record_every_step=False).final["f1"]
    assert e > 0.88


def test_random_layout_problem_sensible():
    p = load_problem("random_rings")
    counts = []
    for s in range(6):
        q = p.with_layout(s)
        assert q.name == f"random_rings[{s}]"
        area = q.truth_mask.sum()
        assert 100 < area < 0.5 * len(q.grid)
        counts.append(len(q.phantom.regions))
    assert set(counts) <= {1, 2, 3} and len(set(counts)) > 1
    assert not np.array_equal(p.with_layout(0).truth_mask, p.with_layout(1).truth_mask)


def test_quality_rows_and_table():
    rows = quality_rows(trials=1, layouts=1, solvers=("edge",), problems=("paper_two_rings",))
    assert [r["problem"] for r in rows] == ["paper_two_rings", "random_rings[0..0]"]
    for r in rows:
        assert 0.0 <= r["f1_mean"] <= 1.0 and r["travel_mm_mean"] > 0 and math.isfinite(r["rotation_deg_mean"])
    table = quality_table(rows)
    assert "0.952" in table and "| edge |" in table
