"""``lattice`` with ``wary``: wrong in-range readings do not break the box model, and a
genuine edge reading pins its side."""

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from rasec_opt.planner import Planner
from rasec_opt.problem import load_problem
from rasec_opt.regions.band_trust import band_room, between_readings
from rasec_opt.solvers import make_solver


@pytest.fixture(scope="module")
def problem():
    return load_problem("random_rings").with_overrides(noise_std=0.0, outliers="off")


def _band_readings(extra):
    """Soft probes in the band [-10, 10] x [2, 10], hard ones around it, then ``extra``."""
    rows = [(x, y, 1.0) for x in (-8, -4, 0, 4, 8) for y in (4, 8)]
    rows += [(x, y, 0.0) for x in range(-12, 13, 4) for y in (-1, 13)]
    rows += [(x, 6, 0.0) for x in (-13, 13)]
    rows += [(x, y, 0.0) for x in range(-24, 25, 5) for y in range(-24, -4, 5)]   # hard tissue
    jitter = 0.01 * np.sin(np.arange(len(rows)))        # a little noise, deterministic
    rows = [(x, y, v + j) for (x, y, v), j in zip(rows, jitter)]
    return np.array(rows + list(extra), dtype=float)


def _map(problem, rows, wary):
    q = Planner.from_readings(problem, rows, solver=make_solver("lattice", wary=wary))
    g = problem.grid
    return q.region_mask(), g


@pytest.mark.parametrize("wrong", [0.3, 0.45, 0.7])
def test_one_wrong_reading_inside_a_band_no_longer_breaks_it(problem, wrong):
    rows = _band_readings([(0.0, 6.0, wrong)])
    region, g = _map(problem, rows, True)
    core = (np.abs(g[:, 0]) <= 8) & (g[:, 1] >= 4) & (g[:, 1] <= 8)
    assert region[core].all()
    if wrong < 0.5:   # read as hard, the plain model loses the core
        plain, _ = _map(problem, rows, False)
        assert not plain[core].all()


def test_a_wrong_in_between_reading_amid_hard_probes_makes_no_band(problem):
    rows = _band_readings([(-2.0, -12.0, 0.6)])
    region, g = _map(problem, rows, True)
    assert not region[np.hypot(g[:, 0] + 2, g[:, 1] + 12) <= 1.5].any()
    plain, _ = _map(problem, rows, False)
    assert plain[np.hypot(g[:, 0] + 2, g[:, 1] + 12) <= 0.5].any()


def test_a_genuine_edge_reading_pins_the_side(problem):
    rows = _band_readings([(-4.0, 10.0, 0.5), (4.0, 10.0, 0.5)])
    sol = make_solver("lattice", wary=True)
    q = Planner.from_readings(problem, rows, solver=sol)
    region = q.region_mask()
    g = problem.grid
    col = (np.abs(g[:, 0]) <= 6)
    top = g[col & region, 1].max()
    assert top == 10.0     # through the edge readings, not half-way to the hard row at 13
    plain, _ = _map(problem, rows, False)
    assert g[col & plain, 1].max() > 10.0


def test_band_room_and_between():
    H = np.array([(x, y) for x in range(-30, 31, 3) for y in range(-30, 31, 3)], dtype=float)
    assert not band_room(np.array([0.0, 0.0]), H)                 # a 3 mm lattice leaves no room
    assert band_room(np.array([0.0, 0.0]), H[np.abs(H[:, 1]) > 5])  # a 6 mm+ strip is free
    y = np.r_[np.zeros(6), np.ones(6), 0.5, 0.9]
    assert between_readings(y, 0.5).tolist() == [False] * 12 + [True, False]


def test_off_by_default_without_outliers(problem):
    sol = make_solver("lattice")
    q = Planner.from_readings(problem, _band_readings([(0.0, 6.0, 0.3)]), solver=sol)
    s = q.state()
    acq, fit = sol.trusted(s)
    assert acq is s and fit is s


def test_a_point_pressed_twice_makes_no_straight_edge(problem):
    """Two in-between readings of one point (a re-probe that agreed) are one place: no line for a
    side to pin through, so the box reads them as one edge reading, not as a straight edge."""
    g = problem.grid
    col = np.abs(g[:, 0]) <= 6
    tops = []
    for extra in ([(4.0, 10.0, 0.5)], [(4.0, 10.0, 0.5), (4.0, 10.0, 0.51)]):
        q = Planner.from_readings(problem, _band_readings(extra), solver=make_solver("lattice", wary=True))
        tops.append(g[col & q.region_mask(), 1].max())
    assert tops[1] == tops[0] > 10.0    # as one reading: the side is not pinned through it


def _fresh_estimate(sol, s):
    """``sol``'s map of ``s`` computed from scratch (a copy with nothing remembered)."""
    f = copy.deepcopy(sol)
    f.reset(SimpleNamespace(contacts_can_fail=True), None)
    return f.estimate(s)


def test_a_remembered_fit_follows_readings_left_out_and_put_back(problem):
    """The outlier screen re-fits the GP in place (a reading left out, then put back): the map
    is what a fresh solver computes from the readings now, never the one remembered."""
    rows = _band_readings([(0.0, 6.0, 0.3), (-4.0, 10.0, 0.5), (4.0, 10.0, 0.5)])
    sol = make_solver("lattice", wary=True)
    q = Planner.from_readings(problem, rows, solver=sol)
    X, y = q.gp.X.copy(), q.gp.y.copy()
    first = sol.estimate(q.state())
    for keep in (np.arange(len(y)) != len(y) - 1, np.arange(len(y)) < len(y) - 3):
        q.gp.reset_data(X[keep], y[keep])
        s = q.state()
        sol.values(s)
        now = sol.estimate(s)
        assert not np.array_equal(now, first)
        np.testing.assert_array_equal(now, _fresh_estimate(sol, s))
    q.gp.reset_data(X, y)
    np.testing.assert_array_equal(sol.estimate(q.state()), first)


def test_each_step_finds_its_trusted_readings_once(monkeypatch):
    """An episode asks for the next probe and the map of the same readings every step: the
    trusted readings are found once for both, and the maps equal a fresh solver's."""
    from rasec_opt import run_episode
    from rasec_opt.solvers import lattice as lat

    calls = []
    real = lat.trusted_readings
    monkeypatch.setattr(lat, "trusted_readings", lambda *a, **k: calls.append(1) or real(*a, **k))
    p = load_problem("random_rings").with_layout(1000).with_overrides(
        noise_std=0.05, outlier_rate=0.1, outlier_kind="uniform", outliers="reprobe")
    r = run_episode(p, "lattice", seed=3, n_probes=20)
    assert 0 < len(calls) <= len(r.planner.steps)
    s = r.planner.state()
    np.testing.assert_array_equal(r.planner.solver.estimate(s), _fresh_estimate(r.planner.solver, s))


def test_the_remembered_fits_key_changes_with_every_input(problem):
    """A step's box fit is remembered by its data: the same data in new arrays is the same key;
    one reading, its point, the level, the GP mean or an edge point changed by one ulp is not."""
    from rasec_opt.regions.band_trust import restrict
    from rasec_opt.solvers.lattice import _state_key

    q = Planner.from_readings(problem, _band_readings([(0.0, 6.0, 0.3)]), solver=make_solver("lattice", wary=True))
    s = restrict(q.state(), np.ones(q.gp.n, dtype=bool), edge_mm=np.zeros((1, 2)))
    key = _state_key(s)
    from dataclasses import replace

    same = replace(s, gp=replace(s.gp, X=s.gp.X.copy(), y=s.gp.y.copy(), edge_mm=s.gp.edge_mm.copy()),
                   mu=s.mu.copy())
    assert _state_key(same) == key
    up = lambda a, i: np.where(np.arange(a.size) == i, np.nextafter(a.ravel(), np.inf), a.ravel()).reshape(a.shape)
    for field in ("X", "y", "edge_mm", "mu", "level"):
        if field == "mu":
            t = replace(s, mu=up(s.mu, 7))
        elif field == "level":
            t = replace(s, level=float(np.nextafter(s.level, np.inf)))
        else:
            t = replace(s, gp=replace(s.gp, **{field: up(getattr(s.gp, field), 1)}))
        assert _state_key(t) != key, field
    for d in (np.zeros(q.gp.n, dtype=bool), np.eye(1, q.gp.n, 3, dtype=bool)[0]):   # what the screen vouches for
        t = replace(s, doubtful=d)
        assert _state_key(t) != key and _state_key(t) != _state_key(restrict(t, ~np.eye(1, q.gp.n, 3, dtype=bool)[0]))


def test_an_in_between_reading_the_screen_cannot_vouch_for_is_no_class_near_a_band(problem):
    """Near a box an in-between reading is read by the level (0.4: hard, so the side moves in to
    half-way to it); one the screen cannot vouch for is set aside, and the side lies half-way
    between the readings around it, as if it had not been made."""
    sol = make_solver("lattice", wary=True)
    g = problem.grid
    col = np.abs(g[:, 0]) <= 2
    tops = {}
    for extra, doubt in (([], None), ([(0.0, 11.0, 0.4)], None), ([(0.0, 11.0, 0.4)], True)):
        q = Planner.from_readings(problem, _band_readings(extra), solver=sol)
        s = copy.copy(q.state())
        if doubt:
            s.doubtful = np.ones(q.gp.n, dtype=bool)
        tops[(len(extra), doubt)] = g[col & (sol.estimate(s) >= s.level), 1].max()
    assert tops[(1, None)] < tops[(0, None)]            # read by the level: a hard reading pulls the side in
    assert tops[(1, True)] == tops[(0, None)]           # set aside: as without it
