"""``route``: routed band-hypothesis exploration and edge pinning under hard limits and budgets."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt.episode import run_episode
from rasec_opt.phantoms import Phantom, Polygon, Rect
from rasec_opt.planner import Planner
from rasec_opt.problem import load_problem
from rasec_opt.solvers import SolverError, make_solver, solver_names
from rasec_opt.solvers.route_cover import Hypotheses

LIMITS = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0}


@pytest.fixture(scope="module")
def two_rings():
    return load_problem("paper_two_rings").with_overrides(**LIMITS)


def test_registered_options_checked_and_round_trip():
    assert "route" in solver_names()
    for bad in ({"pin_share": 1.0}, {"w_travel": -1.0}, {"min_width_mm": 0.0}, {"max_length_mm": "35"}):
        with pytest.raises(SolverError):
            make_solver("route", **bad)
    s = make_solver("route", pin_share=0.3)
    assert make_solver("route", **s.options()).options() == s.options()
    assert s.constrained is True


def test_closing_every_hypothesis_hits_every_band_of_the_family():
    """Probes that close every smallest-band hypothesis hit every band of random layouts 1000..1059."""
    p = load_problem("random_rings")
    H = Hypotheses(p.grid, p.workspace.shape, p.workspace.spacing_mm)
    X = []
    while H.open.any():
        X.append(p.grid[int(np.argmax(H.gain(H.open)))])
        H.update(np.array(X))
    X = np.array(X)
    assert len(X) < 40
    for seed in range(1000, 1060):
        for r in p.with_layout(seed).phantom.regions:
            assert np.any(r.classify(X) >= 0), seed


def test_deterministic_and_in_workspace(two_rings):
    p = two_rings.with_overrides(total_travel_mm=300.0, total_base_rotation_deg=150.0)
    a = run_episode(p, "route", seed=3, n_probes=30, record_every_step=False)
    b = run_episode(p, "route", seed=3, n_probes=30, record_every_step=False)
    np.testing.assert_array_equal(a.probes, b.probes)
    assert a.final["f1"] == b.final["f1"]
    assert np.all(np.abs(a.probes[:, :2]) <= 25.0 + 1e-9)
    assert len(np.unique(a.probes[:, :2], axis=0)) > 25


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(M=st.floats(1.5, 15.0), N=st.floats(0.5, 10.0), travel=st.floats(3.0, 150.0),
       rotation=st.floats(1.0, 80.0), seed=st.integers(0, 50))
def test_never_exceeds_limits_or_budgets(M, N, travel, rotation, seed):
    p = load_problem("paper_two_rings").with_overrides(max_step_mm=M, max_base_rotation_deg=N,
                                                       total_travel_mm=travel, total_base_rotation_deg=rotation)
    r = run_episode(p, "route", seed=seed, n_probes=14, record_every_step=False)
    assert r.violations["steps"] == 0 and r.violations["budget_steps"] == 0
    # the solver's own proposals obey every limit: the planner's guard never steps in
    assert not any(d.get("fallback") == "guard" for d in r.diagnostics)
    assert np.all(r.step_travel_mm <= M + 1e-9) and np.all(r.step_rotation_deg <= N + 1e-9)
    assert r.final["travel_mm"] <= travel + 1e-9
    assert r.final["rotation_deg"] <= rotation + 1e-9


def test_ur5_limits_on_the_joints():
    p = load_problem("paper_two_rings").with_overrides(robot_model="ur5", max_step_mm=10.0,
                                                       max_base_rotation_deg=0.5, total_travel_mm=120.0,
                                                       total_base_rotation_deg=6.0)
    r = run_episode(p, "route", seed=1, n_probes=20, record_every_step=False)
    assert r.violations["steps"] == 0
    pan = np.abs(np.diff(r.joints_deg[:, 0]))
    assert np.all(pan <= 0.5 + 1e-9)
    assert pan.sum() <= 6.0 + 1e-9
    assert r.final["travel_mm"] <= 120.0 + 1e-9
    assert len(np.unique(r.probes[:, :2], axis=0)) > 15


@pytest.mark.parametrize("region", [
    Polygon(((-15, -10), (10, -10), (10, -2), (-7, -2), (-7, 12), (-15, 12))),   # an L
    Polygon(((-18, -12), (16, -12), (-2, 14))),                                     # a triangle
], ids=["L", "triangle"])
def test_graceful_on_non_rectangular_regions(two_rings, region):
    p = two_rings.with_overrides(phantom=Phantom((region,), 1.0, 0.0), total_travel_mm=400.0,
                                 total_base_rotation_deg=190.0)
    r = run_episode(p, "route", seed=0, record_every_step=False)
    assert r.violations["steps"] == 0
    assert np.all(np.isfinite(r.estimate.mu))
    assert r.final["f1"] > 0.75


def test_does_not_read_the_phantom(two_rings):
    """Different phantoms, same told values -> same proposals and the same estimate."""
    other = Phantom((Rect((5, 5), (8, 20), 30.0),), 1.0, 0.0)
    pa = Planner(two_rings, "route", seed=2)
    pb = Planner(two_rings.with_overrides(phantom=other), "route", seed=2)
    for _ in range(30):
        qa, qb = pa.ask(), pb.ask()
        np.testing.assert_array_equal(qa.point_mm, qb.point_mm)
        v = float(two_rings.phantom.softness(qa.point_mm[None, :])[0])
        pa.tell(qa.point_mm, v)
        pb.tell(qb.point_mm, v)
    np.testing.assert_array_equal(pa.region_mean()[0], pb.region_mean()[0])
    assert pa.region_mask().any()


def test_resumed_session_continues_identically(two_rings, tmp_path):
    path = tmp_path / "s.json"
    a = Planner(two_rings, "route", seed=4, state_path=path)
    for _ in range(12):
        q = a.ask()
        a.tell(q.point_mm, float(two_rings.phantom.softness(q.point_mm[None, :])[0]))
    b = Planner.load(path, state_path=None)
    np.testing.assert_array_equal(a.ask().point_mm, b.ask().point_mm)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=1, max_size=6),
       st.lists(st.tuples(st.floats(-25, 25), st.floats(-25, 25)), min_size=0, max_size=30),
       st.floats(-20.0, 20.0))
def test_completed_box_holds_its_soft_probes_and_no_other_probe(soft, other, angle_deg):
    """The band-size completion never drops a soft probe of the box nor swallows another probe."""
    from rasec_opt.regions.band_map import complete_box
    from rasec_opt.regions.boxes import in_box, rotate

    t = np.deg2rad(angle_deg)
    S, C = np.array(soft), np.array(other).reshape(-1, 2)
    su, sv = (a[0] for a in rotate(S, np.array([t])))
    if len(C):
        cu, cv = (a[0] for a in rotate(C, np.array([t])))
        out = (cu < su.min() - 1e-3) | (cu > su.max() + 1e-3) | (cv < sv.min() - 1e-3) | (cv > sv.max() + 1e-3)
        C = C[out]                    # the fit guarantees no other probe in the soft bounding box
    g = np.arange(-25.0, 25.01, 1.0)
    G = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    box = (su.min() - 1, su.max() + 1, sv.min() - 1, sv.max() + 1)
    nb = complete_box(t, box, S, C, G)
    assert in_box(S, t, nb).all()
    if len(C):
        cu, cv = (a[0] for a in rotate(C, np.array([t])))
        strictly = (cu > nb[0] + 1e-9) & (cu < nb[1] - 1e-9) & (cv > nb[2] + 1e-9) & (cv < nb[3] - 1e-9)
        assert not strictly.any()


def test_completion_gives_one_probe_a_band_sized_box():
    """A single soft probe with nothing near becomes a box of the family's size range, not a sliver."""
    from rasec_opt.regions.band_map import complete_box

    g = np.arange(-25.0, 25.01, 1.0)
    G = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    nb = complete_box(0.0, (-1, 1, -1, 1), np.array([[0.0, 0.0]]), np.zeros((0, 2)), G)
    assert 20.0 <= nb[1] - nb[0] <= 35.0 and 6.0 <= nb[3] - nb[2] <= 12.0


def test_prior_angle_prefers_the_family_mean_on_a_margin_plateau():
    """Two soft probes on a slanted line with no probe near: the box keeps angle 0, not the line's."""
    from rasec_opt.regions.band_map import prior_angle

    S = np.array([[-3.0, -15.0], [5.0, -12.0]])
    C = np.array([[-20.0, 10.0], [20.0, 10.0], [0.0, 15.0]])
    assert prior_angle(S, C) == 0.0
    assert prior_angle(S, np.zeros((0, 2))) == 0.0
    assert np.isnan(prior_angle(S, np.array([[1.0, -13.5]])))


def test_near_level_readings_leave_the_band_model_only():
    """Readings at or just below the level are dropped from the band model's view, nothing else."""
    from rasec_opt.regions.band_model import without_near_level
    from rasec_opt.regions.base import ProbeSet, RegionData

    X = np.arange(10.0).reshape(5, 2)
    y = np.array([1.0, 0.5, 0.45, 0.02, -0.1])
    G = np.zeros((4, 2))
    s = RegionData(G, (2, 2), 1.0, ProbeSet(X, y), 0.5, np.zeros(4), np.ones(4))
    out = without_near_level(s, 0.25)
    np.testing.assert_array_equal(out.gp.y, [1.0, 0.02, -0.1])
    np.testing.assert_array_equal(out.gp.X, X[[0, 3, 4]])
    assert s.gp.y is y and len(s.gp.X) == 5
    assert without_near_level(s, 0.0) is s


def test_the_robust_map_follows_whether_contacts_can_fail():
    """route's map doubts a reading by default only where the problem says contacts can fail
    (``outliers = "reprobe"``); on clean readings it is the exact map. An explicit
    ``reading_error`` applies either way."""
    from rasec_opt import Planner

    rate = lambda **kw: Planner("random_rings", "route", **kw).solver.model.prior.error_rate
    assert rate(outliers="off") == 0.0 and rate(outliers="reprobe") == 0.05
    assert rate(outliers="off", solver_options={"reading_error": 0.1}) == 0.1
    assert rate(outliers="reprobe", solver_options={"reading_error": 0.0}) == 0.0


def test_the_band_models_view_is_the_step_with_fewer_readings(two_rings):
    """The band model's view of a real step: typed region data with only a subset of the readings
    (the GP mean and grid the same objects), and the step itself unchanged."""
    from rasec_opt.regions.band_model import without_near_level
    from rasec_opt.regions.base import RegionData

    rows = np.array([(x, y, v) for x, y, v in [(-8, 4, 1.0), (0, 4, 1.0), (8, 4, 0.98), (0, 0, 0.5),
                                               (4, 0, 0.45), (0, -8, 0.0), (8, -8, 0.02), (-8, -8, 0.01)]],
                    dtype=float)
    q = Planner.from_readings(two_rings, rows, solver="route")
    s = q.state()
    out = without_near_level(s, 0.25)
    assert type(out) is RegionData and out is not s and s.gp is q.gp
    near = np.isin(s.gp.y, [0.5, 0.45])   # at the level and 0.05 below it (contrast 0.975)
    assert near.sum() == 2
    np.testing.assert_array_equal(out.gp.X, s.gp.X[~near])
    np.testing.assert_array_equal(out.gp.y, s.gp.y[~near])
    assert out.mu is s.mu and out.grid is s.grid and out.level == s.level and out.shape == tuple(s.shape)


def test_route_leaves_out_in_between_readings_the_screen_cannot_vouch_for_unless_an_edge_explains_them():
    """A doubtful in-between reading off the classes' midpoint is left out of route's band model;
    one at the midpoint between a soft and a hard reading (a probe centred on an edge) stays, and
    so does every reading the screen vouches for."""
    import copy

    from rasec_opt.solvers.route import _vouched

    rows = [(x, y, 1.0) for x in (-8, -4, 0, 4, 8) for y in (4, 8)]
    rows += [(x, y, 0.0) for x in range(-12, 13, 4) for y in (-1, 13)] + [(-13.0, 6.0, 0.0), (13.0, 6.0, 0.0)]
    rows = [(x, y, v + 0.01 * np.sin(k)) for k, (x, y, v) in enumerate(rows)]
    rows += [(0.0, 11.0, 0.3), (-11.0, 6.0, 0.5)]      # off the midpoint; at the midpoint, at an edge
    p = load_problem("random_rings").with_overrides(noise_std=0.0, outliers="off")
    q = Planner.from_readings(p, np.array(rows), solver="route")
    s = q.state()
    assert s.doubtful is None and _vouched(s) is s
    for doubt, kept in ((False, len(rows)), (True, len(rows) - 1)):
        t = copy.copy(s)
        t.doubtful = np.full(q.gp.n, doubt)
        v = _vouched(t)
        assert len(v.gp.y) == kept
        assert [-11.0, 6.0] in v.gp.X.tolist() and ([0.0, 11.0] in v.gp.X.tolist()) == (not doubt)


def test_readings_a_saturated_sensor_makes_look_in_between_are_not_doubted():
    """Doubt is judged when a reading is told. Once a saturated sensor's readings (1.5) are half
    the soft ones, the soft class value is 1.5 and the genuine soft readings (1.0) lie in between
    it and the hard one; they must still count, or the band they show is lost."""
    from rasec_opt.regions.band_trust import between_readings
    from rasec_opt.solvers.route import _vouched

    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "route")
    rng = np.random.default_rng(3)
    for x in (-2, 0, 2):
        for y in (-2, 0, 2):
            pl.tell((x, y), 0.02 * rng.standard_normal())
    for k in range(6):
        pl.tell((-10 + 4 * k, 15), 1.0 + 0.02 * rng.standard_normal())
    for k in range(8):                                  # pegged readings, told where the planner did not ask
        pl.tell((-14 + 4 * k, -15), 1.5)
    s = pl.state()
    soft_genuine = np.abs(s.gp.y - 1.0) < 0.1
    assert soft_genuine.sum() == 6 and between_readings(s.gp.y, s.level)[soft_genuine].all()   # the premise
    assert not s.doubtful[soft_genuine].any()
    assert soft_genuine.sum() == (np.abs(_vouched(s).gp.y - 1.0) < 0.1).sum()


def test_without_budgets_exploration_ends_as_with_a_budget_the_size_of_the_tour():
    """With no limits and no budgets, exploration is paced by a virtual budget set by what the
    tour itself needs, not by the probes alone (which let it close hypotheses to the 46th probe)."""
    free = {"max_step_mm": np.inf, "max_base_rotation_deg": np.inf, "total_travel_mm": np.inf,
            "total_base_rotation_deg": np.inf}
    res = run_episode(load_problem("c_groove").with_overrides(**free), "route", seed=1, record_every_step=False)
    phases = [d.get("phase") for d in res.diagnostics[1:]]
    exploring = sum(p in ("tour", "explore", "extend") for p in phases)
    assert exploring <= 30, phases


def test_without_limits_an_open_side_is_bisected_not_walked_probe_by_probe():
    """With no step limits route jumps straight to the middle line of a found band's open side. A
    soft probe made there that is fitted to a box of its own, or an in-between reading, must bound
    the side; while only hard probes did, the side stayed open and route walked its middle line
    1 mm a probe (three rings, seed 0: 13 probes within 1.5 mm of an earlier one, in a 2 x 7 mm patch)."""
    free = {"max_step_mm": np.inf, "max_base_rotation_deg": np.inf, "total_travel_mm": np.inf,
            "total_base_rotation_deg": np.inf}
    res = run_episode(load_problem("paper_three_rings").with_overrides(**free), "route", seed=0,
                      record_every_step=False)
    X = np.asarray(res.probes)[:, :2]
    close = [i for i in range(1, len(X)) if np.hypot(*(X[:i] - X[i]).T).min() <= 1.5]
    assert len(close) <= 3, X[close].tolist()


@pytest.mark.parametrize("key, value", [("open_spread_mm", 1e308), ("max_length_mm", 1e6), ("max_width_mm", 1e4)])
def test_band_sizes_and_the_damping_are_bounded_options_named_when_refused(key, value):
    """Sizes past 1 m ran the band prior's volume out of memory, a spread of 1e308 overflowed
    unnamed: both are refused where the options are read, naming the option."""
    with pytest.raises(SolverError, match=rf"option {key}: expected a number in (\[0|\(0|\[1e-12), 1000\]"):
        make_solver("route", **{key: value})
    make_solver("route", **{key: 1000.0})
