import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rasec_opt.acquisition import StepState, rasec_score
from rasec_opt.episode import run_episode
from rasec_opt.gp import GridGP
from rasec_opt.kernels import SEOU
from rasec_opt.problem import Workspace, load_problem
from rasec_opt.robots import PlanarRobot, rotation_deg
from rasec_opt.solvers import make_solver

WS = Workspace((20.0, 20.0), 1.0)
GRID = WS.grid
BETA = PlanarRobot((0.0, -30.0)).base_angle_deg(GRID)
GP = GridGP(SEOU(), GRID)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    M=st.floats(1.0, 30.0),
    N=st.floats(0.5, 60.0),
    theta=st.floats(0.0, 1.0),
    K_d=st.sampled_from([0.0, 0.1, 0.5]),
    K_beta=st.sampled_from([0.0, 0.1, 0.5]),
)
def test_grid_exact_equals_brute_force(seed, M, N, theta, K_d, K_beta):
    rng = np.random.default_rng(seed)
    n = len(GRID)
    prev = GRID[rng.integers(n)]
    probed = rng.random(n) < 0.2
    s = StepState(
        grid=GRID, mu=rng.normal(0.5, 0.4, n), sigma=rng.random(n), level=0.5,
        prev_mm=prev, prev_base_deg=float(PlanarRobot((0.0, -30.0)).base_angle_deg(prev[None])[0]),
        grid_base_deg=BETA, probed=probed, gp=GP, t=5, max_step_mm=M, max_base_rotation_deg=N,
        spacing_mm=1.0, shape=WS.shape,
    )
    prop = make_solver("grid_exact", theta=theta, K_d=K_d, K_beta=K_beta).propose(s)
    # brute force: every grid point, full-grid normalisation
    g = rasec_score(s, theta, K_d, K_beta)
    d = np.hypot(*(GRID - prev).T)
    rot = rotation_deg(s.prev_base_deg, BETA)
    feas = (d <= M + 1e-9) & (rot <= N + 1e-9)
    pool = feas & ~probed
    if not pool.any():
        pool = feas
    want = int(np.argmax(np.where(pool, g, -np.inf)))
    assert prop.index == want
    assert d[prop.index] <= M + 1e-9 and rot[prop.index] <= N + 1e-9
    assert prop.objective == np.float64(g[want]) or math.isclose(prop.objective, g[want], abs_tol=1e-12)


def test_fallback_when_no_unprobed_point_is_feasible():
    n = len(GRID)
    prev = GRID[WS.nearest_index([0, 0])]
    s = StepState(grid=GRID, mu=np.zeros(n), sigma=np.ones(n), level=0.5, prev_mm=prev,
                  prev_base_deg=90.0, grid_base_deg=BETA, probed=np.ones(n, bool), gp=GP, t=1,
                  max_step_mm=1.0, max_base_rotation_deg=5.0, spacing_mm=1.0, shape=WS.shape)
    p = make_solver("grid_exact").propose(s)
    assert p.fallback == "reprobe" and p.feasible
    assert np.hypot(*(p.point_mm - prev)) <= 1.0


def test_episodes_never_violate_and_penalty_form_does():
    base = load_problem("paper_two_rings")
    for robot, N in (("planar", 4.0), ("ur5", 0.4)):
        p = base.with_overrides(robot_model=robot, max_step_mm=8.0, max_base_rotation_deg=N)
        for opts in ({}, {"K_d": 0.1, "K_beta": 0.1}):
            r = run_episode(p, "grid_exact", seed=2, solver_options=opts)
            assert r.violations["steps"] == 0
            assert np.all(r.step_travel_mm <= 8.0 + 1e-9) and np.all(r.step_rotation_deg <= N + 1e-9)
        pen = run_episode(p, "ras", seed=2)
        assert pen.violations["steps"] > 0
        assert pen.violations["worst_step_excess_mm"] > 0
