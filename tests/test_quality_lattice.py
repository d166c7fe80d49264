"""Issue 8 ``lattice`` solver: staggered-lattice exploration + bands' edge pinning."""

import numpy as np
import pytest

from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem
from rasec_opt.regions.band_fit import split_cluster
from rasec_opt.regions.boxes import fit_box
from rasec_opt.solvers import SolverError, make_solver, solver_names
from rasec_opt.solvers.lattice import staggered_lattice


@pytest.fixture(scope="module")
def two_rings():
    return load_problem("paper_two_rings")


def test_registered_and_options_checked():
    assert "lattice" in solver_names()
    with pytest.raises(SolverError):
        make_solver("lattice", dx_mm=0.0)
    with pytest.raises(SolverError):
        make_solver("lattice", cover_mm=-1.0)
    assert make_solver("lattice").options()["dx_mm"] == 15.0


def test_lattice_hits_every_band_of_the_random_family():
    """24 points; every band of random layouts 1000..1099 contains a lattice point."""
    P = staggered_lattice()
    assert len(P) == 24
    assert np.all(np.abs(P) <= 25) and np.all(P == np.round(P))
    base = load_problem("random_rings")
    for seed in range(1000, 1100):
        for r in base.with_layout(seed).phantom.regions:
            assert np.any(r.classify(P) >= 0), seed




def test_lattice_comes_first(two_rings):
    """Without limits, the probes after the start are lattice points until the lattice is done or explained."""
    r = run_episode(two_rings, "lattice", seed=0, n_probes=12, record_every_step=False)
    L = {tuple(p) for p in staggered_lattice()}
    assert all(tuple(p) in L for p in r.probes[1:, :2])






def test_fit_box_keeps_the_angle_prior():
    """Two soft points on a 45° diagonal: the full search would tilt the box; the prior keeps |θ| <= 20° (mod 90)."""
    S = np.array([[0.0, 0.0], [6.0, 6.0], [3.0, 3.0]])
    H = np.array([[6.0, 0.0], [0.0, 6.0]])
    fit = fit_box(S, H, max_angle_deg=20.0)
    if fit is not None:
        a = abs(np.rad2deg(fit[0]))
        assert min(a, abs(a - 90.0)) <= 20.0 + 1e-9
    t = np.deg2rad(10.0)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    S = np.array([[-14.5, 4.5], [14.5, 4.5], [-14.5, -4.5], [14.5, -4.5], [0, 0]]) @ R.T
    H = np.array([[-14.5, 5.5], [14.5, 5.5], [-14.5, -5.5], [14.5, -5.5], [-15.5, 0], [15.5, 0]]) @ R.T
    th, box, _ = fit_box(S, H, max_angle_deg=20.0)
    assert abs(np.rad2deg(th) - 10.0) < 1.0
    np.testing.assert_allclose(box, [-15.0, 15.0, -5.0, 5.0], atol=0.6)


def test_regression_random_layout_1003():
    """random_rings layout 1003 (a tuning layout), seed 1003, 60 probes: measured 0.977 (round 1: 0.986; bands: 0.977)."""
    p = load_problem("random_rings").with_layout(1003)
    f = run_episode(p, "lattice", seed=1003, record_every_step=False).final["f1"]
    assert f > 0.95


def test_split_cluster_separates_stacked_bands():
    """Soft lattice probes of three 30 x 10 bands joined by the GP mean, hard probes in the gaps:
    no single box fits, the split gives three groups that each fit (paper_three_rings, seed 1)."""
    S = np.array([[12, -22], [5, -16], [-2, -22], [-10, -16], [-10, -4], [-2, 2], [5, -4], [12, 2],
                  [-2, 14], [5, 20], [12, 14], [-10, 20]], dtype=float)
    H = np.array([[14, -25], [-18, -22], [-18, -10], [-18, 2], [-10, 8], [12, -10], [20, -16], [20, -4],
                  [5, 8], [20, 8], [20, 20], [-18, 14], [-3, -10]], dtype=float)
    assert fit_box(S, H, max_angle_deg=20.0) is None
    parts = split_cluster(S, H, 20.0)
    assert len(parts) == 3
    got = sorted(sorted(map(tuple, S[q].tolist())) for q in parts)
    want = sorted(sorted(map(tuple, S[k:k + 4].tolist())) for k in (0, 4, 8))
    assert got == want
    for q in parts:
        rest = np.vstack([H, np.delete(S, q, axis=0)])
        assert fit_box(S[q], rest, max_angle_deg=20.0) is not None
    # a boxable cluster is left whole
    assert [len(q) for q in split_cluster(S[:4], H, 20.0)] == [4]

