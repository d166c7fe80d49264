"""Tests for the symbolic GP posterior and the ``casadi_joint`` solver."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rasec_opt.casadi_gp import SymbolicGP, inv_lower, size_class
from rasec_opt.gp import GridGP
from rasec_opt.kernels import OU, SE, SEOU, TP
from rasec_opt.phantoms import Probe
from rasec_opt.planner import Planner
from rasec_opt.problem import Workspace, load_problem
from rasec_opt.robots import rotation_deg
from rasec_opt.solvers import SolverContext, SolverError, make_solver
from rasec_opt.solvers.casadi_joint import CasadiJoint, norm_constants, objective_at
from rasec_opt.solvers.grid_exact import GridExact, eq1_objective

kernels = [SEOU(), SE(l_mm=4.0), OU(l_mm=4.0), TP(), 2.0 * SE(l_mm=3.0) * OU(l_mm=6.0)]


def _grid(n: int = 21, half: float = 25.0) -> np.ndarray:
    g = np.linspace(-half, half, n)
    X, Y = np.meshgrid(g, g)
    return np.column_stack([X.ravel(), Y.ravel()])


def _gp(kernel, n: int, seed: int = 0, prior_mean: float = 0.3) -> GridGP:
    rng = np.random.default_rng(seed)
    gp = GridGP(kernel, _grid(), noise_std=1e-3, prior_mean=prior_mean)
    for _ in range(n):
        gp.add(rng.uniform(-25, 25, 2), rng.random())
    gp.add(gp.X[0], 0.5)  # a duplicate probe (jitter path)
    return gp


def _away_from(X: np.ndarray, m: int, seed: int, min_mm: float = 0.05) -> np.ndarray:
    """m random workspace points at least ``min_mm`` from every training point
    (the smoothing of |r| changes k by up to ε/l on top of a probe, see casadi_gp)."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(-25, 25, (4 * m, 2))
    d = np.min(np.linalg.norm(P[:, None, :] - X[None, :, :], axis=2), axis=1)
    return P[d > min_mm][:m]


def _eval(f, P: np.ndarray, par: np.ndarray):
    out = f.map(len(P))(P.T, np.repeat(par[:, None], len(P), axis=1))
    return np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()


# ---------------------------------------------------------- symbolic posterior
@pytest.mark.parametrize("kind", ["SX", "MX"])
@pytest.mark.parametrize("kernel", kernels, ids=lambda k: k.name)
def test_symbolic_posterior_matches_numpy(kernel, kind):
    gp = _gp(kernel, 40)
    sg = SymbolicGP(gp.kernel, 64)
    P = _away_from(gp.X, 200, seed=1)
    mu, sd = gp.predict(P)
    mu_c, sd_c = _eval(sg.function(kind), P, sg.pack(gp))
    np.testing.assert_allclose(mu_c, mu, atol=1e-6, rtol=0)
    np.testing.assert_allclose(sd_c, sd, atol=1e-6, rtol=0)
    # the test can fail: a wrong prior mean is seen
    assert np.max(np.abs(mu_c - (mu + 0.1))) > 1e-3


@pytest.mark.parametrize("kernel", kernels, ids=lambda k: k.name)
def test_numpy_posterior_of_the_packed_data_equals_gp_predict(kernel):
    gp = _gp(kernel, 40)
    sg = SymbolicGP(gp.kernel, 64)
    sg.pack(gp)
    P = np.vstack([np.random.default_rng(5).uniform(-25, 25, (100, 2)), gp.X[:5]])
    mu, sd = gp.predict(P)
    mu2, sd2 = sg.predict_numpy(P)
    np.testing.assert_allclose(mu2, mu, atol=1e-9, rtol=0)
    np.testing.assert_allclose(sd2, sd, atol=1e-7, rtol=0)  # sqrt near 0 on top of probes
    np.testing.assert_allclose(sg.last[1], gp.weights()[0], atol=1e-7, rtol=1e-9)


@pytest.mark.parametrize("kernel", kernels[:3], ids=lambda k: k.name)
def test_padding_does_not_change_the_posterior(kernel):
    gp = _gp(kernel, 30)
    P = _away_from(gp.X, 50, seed=2)
    outs = []
    for n_max in (gp.n, 64, 128):
        sg = SymbolicGP(gp.kernel, n_max)
        outs.append(_eval(sg.function(), P, sg.pack(gp)))
    for mu, sd in outs[1:]:
        np.testing.assert_allclose(mu, outs[0][0], atol=1e-12, rtol=0)
        np.testing.assert_allclose(sd, outs[0][1], atol=1e-12, rtol=0)


def test_prior_posterior_and_pack_errors():
    gp = GridGP(SEOU(), _grid(), prior_mean=0.25)
    sg = SymbolicGP(gp.kernel, 64)
    mu, sd = _eval(sg.function(), np.array([[1.0, 2.0], [-3.0, 4.0]]), sg.pack(gp))
    np.testing.assert_allclose(mu, 0.25, atol=1e-15)
    np.testing.assert_allclose(sd, 1.0, atol=1e-6)
    small = SymbolicGP(gp.kernel, 2)
    for _ in range(3):
        gp.add(np.random.default_rng(0).uniform(-25, 25, 2), 0.0)
    with pytest.raises(ValueError, match="n_max"):
        small.pack(gp)
    with pytest.raises(ValueError, match="kernel"):
        SymbolicGP(SE(), 64).pack(gp)


def test_inv_lower_full_and_incremental():
    gp = _gp(SEOU(), 40)
    L = gp.L
    full = inv_lower(L)
    np.testing.assert_allclose(full @ L, np.eye(len(L)), atol=1e-9)
    part = inv_lower(L[:25, :25])
    np.testing.assert_allclose(inv_lower(L, known=part), full, atol=1e-12)


def test_size_classes():
    assert [size_class(n) for n in (0, 1, 60, 64, 65, 500, 1500)] == [64, 64, 64, 64, 128, 512, 2048]


# ------------------------------------------------------------ the objective
def test_objective_at_equals_eq1_objective_on_the_grid():
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=6.0, max_base_rotation_deg=8.0)
    pl = Planner(p, "grid_exact", seed=3)
    probe = Probe(p.phantom, 0.0, seed=0)
    for _ in range(6):
        prop = pl.ask()
        pl.tell(prop.point_mm, probe(prop.point_mm))
    s = pl.state()
    consts = norm_constants(s)
    idx = np.arange(0, len(s.grid), 97)
    for w in [(0.5, 0.5, 0.0, 0.0), (0.3, 0.7, 0.4, 0.2)]:
        want = eq1_objective(s, idx, 1.0 - w[0], w[2], w[3])
        w = (w[0], 1.0 - w[0], w[2], w[3])
        got = [
            objective_at(consts, w, s.sigma[i], abs(s.mu[i] - s.level), s.distance_mm[i], s.rotation_deg[i])
            for i in idx
        ]
        np.testing.assert_allclose(got, want, atol=1e-12)


# ------------------------------------------------------------------ episodes
@pytest.fixture(scope="module")
def ur5_problem():
    return load_problem("paper_two_rings").with_overrides(
        robot_model="ur5", max_step_mm=8.0, max_base_rotation_deg=1.0
    )


def _true_objective(s, point, base_deg, theta=0.5, K_d=0.0, K_beta=0.0):
    mu, sd = s.gp.predict(np.asarray(point)[None, :])
    return objective_at(
        norm_constants(s), (1 - theta, theta, K_d, K_beta), float(sd[0]),
        abs(float(mu[0]) - s.level), float(np.hypot(*(point - s.prev_mm))),
        float(rotation_deg(s.prev_base_deg, base_deg)),
    )


def _run(problem, n, seed=0, **opts):
    """Drive a planner by hand; at each step compare with grid_exact at the same state."""
    pl = Planner(problem, "casadi_joint", seed=seed, **opts)
    probe = problem.phantom.probe(seed=seed)
    ref = GridExact(theta=opts.get("theta", 0.5), K_d=opts.get("K_d", 0.0), K_beta=opts.get("K_beta", 0.0))
    rows = []
    for t in range(n):
        s = pl.state() if t else None
        g = ref.propose(s) if t else None
        prop = pl.ask()
        if t:  # the true objective now, before the GP learns the new probe
            base = float(problem.robot.base_angle_deg(prop.point_mm[None, :])[0])
            true = _true_objective(s, prop.point_mm, base, ref.theta, ref.K_d, ref.K_beta)
            s = (s, true, base)
        rows.append((s, g, prop))
        pl.tell(prop.point_mm, probe(prop.point_mm))
    return pl, rows


def test_ur5_episode_beats_grid_and_never_violates(ur5_problem):
    p = ur5_problem
    robot = p.robot
    pl, rows = _run(p, 15)
    off_grid = 0
    for t, ((s, true, base), g, prop) in enumerate(rows[1:], start=1):
        d = prop.diagnostics
        for key in ("gain_over_grid", "ipopt_status", "iterations", "time_ms", "fallback_reason", "starts"):
            assert key in d
        assert prop.objective >= g.objective, f"step {t}: {prop.objective} < grid {g.objective}"
        assert d["gain_over_grid"] >= 0.0
        assert prop.feasible
        # the recorded objective is the true (numpy) one, with the planner's rotation
        assert true == pytest.approx(prop.objective, abs=1e-9)
        q = np.asarray(prop.joints_deg, dtype=float)
        assert q.shape == (6,)
        # same IK branch as the planner's: the pan is the recorded base angle
        assert abs(q[0] - base) < 1e-7
        assert np.all(q >= robot.joint_lower_deg) and np.all(q <= robot.joint_upper_deg)
        tip, axis = robot.fk_tip_m(np.deg2rad(q))
        np.testing.assert_allclose(tip, robot.plane_to_base_m(prop.point_mm[None, :])[0], atol=1e-9)
        n = robot.tissue_frame[:3, 2]
        assert np.linalg.norm(axis + n) < 1e-6
        assert np.hypot(*(prop.point_mm - s.prev_mm)) <= p.constraints.max_step_mm
        assert abs(base - s.prev_base_deg) <= p.constraints.max_base_rotation_deg
        if prop.fallback is None:
            assert prop.index is None
            off_grid += 1
    assert off_grid >= 10  # the continuous solver does find better off-grid points
    assert pl.violations()["steps"] == 0
    # the executed (recorded) configurations hit the recorded points
    for st in pl.steps:
        tip, axis = robot.fk_tip_m(np.deg2rad(st.joints_deg))
        np.testing.assert_allclose(tip, robot.plane_to_base_m(np.array([st.point_mm]))[0], atol=1e-9)
        assert np.linalg.norm(axis + robot.tissue_frame[:3, 2]) < 1e-6
    # built once for the whole episode (n <= 64)
    assert len(pl.solver._nlps) == 1


def test_forced_solver_failure_falls_back_to_grid_exact(ur5_problem, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("IPOPT exploded")

    monkeypatch.setattr(CasadiJoint, "_call", staticmethod(boom))
    pl, rows = _run(ur5_problem, 4)
    for s, g, prop in rows[1:]:
        assert prop.fallback == "error"
        assert prop.diagnostics["fallback_reason"].startswith("error: RuntimeError")
        assert prop.index == g.index
        np.testing.assert_array_equal(prop.point_mm, g.point_mm)
        assert prop.objective == g.objective
        assert prop.diagnostics["gain_over_grid"] == 0.0
    assert pl.violations()["steps"] == 0


def test_zero_iterations_never_violates(ur5_problem):
    pl, rows = _run(ur5_problem, 4, max_iter=0, starts=2)
    for s, g, prop in rows[1:]:
        assert prop.diagnostics["iterations"] == 0
        assert prop.objective >= g.objective
    assert pl.violations()["steps"] == 0


def test_planar_task_space_episode():
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=6.0, max_base_rotation_deg=5.0)
    pl, rows = _run(p, 10, K_d=0.2, K_beta=0.1)
    gains = []
    for (s, true, base), g, prop in rows[1:]:
        assert prop.objective >= g.objective
        assert true == pytest.approx(prop.objective, abs=1e-9)
        assert prop.joints_deg is None
        gains.append(prop.diagnostics["gain_over_grid"])
    assert max(gains) > 0.0
    assert pl.violations()["steps"] == 0


def test_outgrowing_n_max_builds_the_next_size_class():
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=6.0, max_base_rotation_deg=5.0)
    pl, rows = _run(p, 8, n_max=4)
    assert sorted(k[0] for k in pl.solver._nlps) == [4, 64]
    for _, g, prop in rows[1:]:
        assert prop.fallback != "error"
        assert prop.objective >= g.objective


def test_unconstrained_limits_and_same_seed_same_result():
    p = load_problem("paper_single_ring")
    a = _run(p, 5, seed=4)[0].probes
    b = _run(p, 5, seed=4)[0].probes
    np.testing.assert_array_equal(a, b)
    assert math.isinf(p.constraints.max_step_mm)


def test_robot_without_kinematics_is_a_clear_error():
    class Blob:
        name = "blob"

    ctx = SolverContext(workspace=Workspace(), robot=Blob(), kernel=None, level=0.5)
    with pytest.raises(SolverError, match="--robot ur5"):
        CasadiJoint().reset(ctx, np.random.default_rng(0))


def test_bad_options():
    with pytest.raises(SolverError, match="hessian"):
        make_solver("casadi_joint", hessian="newton")
    with pytest.raises(SolverError, match="starts"):
        make_solver("casadi_joint", starts=0)
    with pytest.raises(SolverError, match="unknown option"):
        make_solver("casadi_joint", horizon=3)
