"""Issue 8 ``bands`` solver: rotated-rectangle estimator + edge pinning."""

import numpy as np
import pytest

from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem
from rasec_opt.regions.boxes import fit_box
from rasec_opt.solvers import SolverError, make_solver, solver_names


@pytest.fixture(scope="module")
def two_rings():
    return load_problem("paper_two_rings")


def test_registered_and_options_checked():
    assert "bands" in solver_names()
    with pytest.raises(SolverError):
        make_solver("bands", explore_mm=-1.0)
    with pytest.raises(SolverError):
        make_solver("bands", angle_step_deg=0.0)








def test_fit_box_recovers_a_pinned_rotated_band():
    """Soft points inside a 30 x 10 band at 10 deg, hard points 1 mm outside: box edges within 0.6 mm."""
    t = np.deg2rad(10.0)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    us = np.array([-14.5, 14.5, -14.5, 14.5, 0.0, -14.5, 14.5])
    vs = np.array([4.5, 4.5, -4.5, -4.5, 0.0, 0.0, 0.0])
    uh = np.array([-14.5, 14.5, -14.5, 14.5, -15.5, 15.5])
    vh = np.array([5.5, 5.5, -5.5, -5.5, 0.0, 0.0])
    S = np.column_stack([us, vs]) @ R.T
    H = np.column_stack([uh, vh]) @ R.T
    th, box, margin = fit_box(S, H)
    assert abs(np.rad2deg(th) - 10.0) < 1.0 and margin > 0
    np.testing.assert_allclose(box, [-15.0, 15.0, -5.0, 5.0], atol=0.6)


def test_fit_box_refuses_a_non_rectangle():
    """A hard point inside the soft points' convex hull cannot be boxed out -> fallback (None).

    (A notch outside the hull, e.g. (6, 6) here, is boxed out at 45 deg: the
    fallback only catches hard probes inside the hull.)
    """
    S = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [5.0, 0.0], [0.0, 5.0]])
    H = np.array([[3.0, 3.0]])
    assert fit_box(S, H) is None


def test_regression_two_rings_seed2(two_rings):
    """paper_two_rings, seed 2, 60 probes: measured 0.917 (edge: 0.887)."""
    f = run_episode(two_rings, "bands", seed=2, record_every_step=False).final["f1"]
    assert f > 0.91
