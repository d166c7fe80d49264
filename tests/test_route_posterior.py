"""``route``'s band posterior: exact side areas, the probes as hard evidence, the F1 threshold, wrong readings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rasec_opt.band_family import BandFamily
from rasec_opt.regions.band_posterior import _pair_area, band_posterior
from rasec_opt.regions.band_region import f1_threshold

g = np.arange(-25.0, 25.01, 1.0)
GRID = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
LO, HI = GRID.min(0), GRID.max(0)


@settings(max_examples=30, deadline=None)
@given(st.floats(-5, 5), st.floats(0, 8), st.floats(-5, 5), st.floats(0, 8), st.floats(0, 6), st.floats(0, 6))
def test_pair_area_is_the_area_of_the_rectangle_in_the_strip(a0, wa, b0, wb, lmin, dl):
    """The (a, b) area with lmin <= b - a <= lmax against a fine grid count."""
    A0, A1, B0, B1, lmax = a0, a0 + wa, b0, b0 + wb, lmin + dl
    h = 0.02
    A = np.arange(A0 + h / 2, A1, h)
    B = np.arange(B0 + h / 2, B1, h)
    D = B[None, :] - A[:, None]
    count = float(((D >= lmin) & (D <= lmax)).sum()) * h * h
    assert abs(float(_pair_area(A0, A1, B0, B1, lmin, lmax)) - count) <= 0.02 * wa + 0.02 * wb + 0.01


def test_posterior_at_one_angle_matches_counting_every_box():
    """With one angle, P(point in band) equals the share of the allowed boxes (a 0.25 mm lattice of
    sides) that hold it: soft probes inside, every other probe outside, the family's sizes."""
    S = np.array([[-4.0, 0.0], [3.0, 1.0]])
    C = np.array([[-12.0, 0.0], [0.0, 5.0], [9.0, -3.0], [2.0, -5.0], [14.0, 1.0]])
    Lmin, Wmin, Lmax, Wmax = 10.0, 4.0, 20.0, 8.0
    P, mean = band_posterior(GRID, S, C, LO, HI, BandFamily(length_mm=(Lmin, Lmax), width_mm=(Wmin, Wmax), angle_deg=(0.0, 0.0)))
    assert mean == 0.0
    h = 0.25
    a = np.arange(-25.0, -4.0 + 1e-9, h) - h / 2
    b = np.arange(3.0, 25.0 + 1e-9, h) + h / 2
    c = np.arange(-25.0, 0.0 + 1e-9, h) - h / 2
    d = np.arange(1.0, 25.0 + 1e-9, h) + h / 2
    A, B, Cc, D = np.meshgrid(a, b, c, d, indexing="ij", sparse=True)
    ok = (B - A >= Lmin) & (B - A <= Lmax) & (D - Cc >= Wmin) & (D - Cc <= Wmax)
    for x, y in C:
        ok = ok & ~((A < x) & (x < B) & (Cc < y) & (y < D))
    ok = ok & (A >= -25.0) & (B <= 25.0)
    n = ok.sum()
    for x, y in [(-6.0, 0.0), (6.0, 1.0), (0.0, 3.0), (0.0, -2.0), (-9.0, 2.0), (10.0, -1.0)]:
        inside = ok & (A <= x) & (x <= B) & (Cc <= y) & (y <= D)
        i = int(np.flatnonzero((GRID[:, 0] == x) & (GRID[:, 1] == y))[0])
        assert abs(P[i] - inside.sum() / n) < 0.04, (x, y, P[i], inside.sum() / n)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.integers(-6, 6), st.integers(-2, 2)), min_size=1, max_size=5),
       st.lists(st.tuples(st.integers(-25, 25), st.integers(-25, 25)), max_size=25))
def test_soft_probes_are_in_the_band_and_other_probes_never(soft, other):
    """Every allowed band holds the soft probes and no other probe: P = 1 and P = 0 there."""
    S = np.array(soft, dtype=float)
    C = np.array([p for p in set(other) if p not in set(soft)], dtype=float).reshape(-1, 2)
    P, mean = band_posterior(GRID, S, C, LO, HI)
    if P is None:
        return
    assert -np.deg2rad(20.0) - 1e-9 <= mean <= np.deg2rad(20.0) + 1e-9
    idx = lambda Q: [int(np.flatnonzero((GRID == q).all(1))[0]) for q in Q]
    assert np.allclose(P[idx(S)], 1.0)
    if len(C):
        assert np.all(P[idx(C)] < 1e-9)


def test_a_slanted_row_of_soft_probes_tilts_the_posterior_angle():
    """Soft probes along a 15° line between hard probes just off it: the posterior mean angle follows them."""
    t = np.deg2rad(15.0)
    along = np.array([np.cos(t), np.sin(t)])
    across = np.array([-np.sin(t), np.cos(t)])
    S = np.array([k * along for k in (-8.0, -3.0, 2.0, 7.0)])
    C = np.array([k * along + s * 5.0 * across for k in (-8.0, 0.0, 8.0) for s in (-1, 1)])
    _, mean = band_posterior(GRID, S, C, LO, HI)
    assert np.rad2deg(mean) > 8.0


def test_f1_threshold_is_half_the_expected_f1():
    """Certain maps keep their region; for an uncertain one τ is the fixed point τ = F̂1(τ)/2."""
    P = np.array([1.0, 1.0, 0.0, 0.0])
    assert (P >= f1_threshold(P)).tolist() == [True, True, False, False]
    P = np.array([1.0] * 10 + [0.4] * 10 + [0.1] * 30)
    tau = f1_threshold(P)
    sel = P >= tau
    assert sel.sum() == 20
    assert abs(tau - float(P[sel].sum()) / (sel.sum() + P.sum())) < 1e-3
    assert f1_threshold(np.zeros(5)) == 0.5


def test_the_posterior_map_changes_the_map_not_the_probes():
    """``posterior_map`` is read by the estimate only: the same probes, the region may differ."""
    from rasec_opt.episode import run_episode
    from rasec_opt.problem import load_problem

    p = load_problem("random_rings").with_layout(1003).with_overrides(max_step_mm=10.0, max_base_rotation_deg=5.0)
    a = run_episode(p, "route", seed=1, n_probes=24, solver_options={"posterior_map": False}, record_every_step=False)
    b = run_episode(p, "route", seed=1, n_probes=24, solver_options={"posterior_map": True}, record_every_step=False)
    np.testing.assert_array_equal(a.probes, b.probes)
    assert b.estimate.source == "solver"
    soft = b.probes[:, 2] >= b.level
    idx = [p.workspace.nearest_index(x) for x in b.probes[:, :2]]
    assert b.estimate.mask[idx][soft].all() and not b.estimate.mask[idx][~soft].any()


def test_probes_on_the_edges_pin_a_grid_aligned_band_exactly():
    """Readings at the level lie on an edge: with them (and hard probes 2 mm beyond) the posterior map is
    the band itself, edge grid points included; as plain soft probes the map would reach past them."""
    from rasec_opt.regions.band_region import BoxReadings, posterior_region
    from rasec_opt.regions.boxes import in_box

    truth = (np.abs(GRID[:, 0]) <= 12) & (np.abs(GRID[:, 1]) <= 4)
    S = np.array([[x, y] for x in (-9.0, -3.0, 3.0, 9.0) for y in (-2.0, 2.0)])
    E = np.array([[x, s * 4.0] for x in (-8.0, 0.0, 8.0) for s in (-1, 1)] + [[s * 12.0, 0.0] for s in (-1, 1)])
    H = np.array([[x, s * 6.0] for x in (-8.0, 0.0, 8.0) for s in (-1, 1)] + [[s * 14.0, 0.0] for s in (-1, 1)])
    X = np.vstack([S, H])
    y = np.r_[np.ones(len(S)), np.zeros(len(H))]
    fits = [(0.0, (-13.0, 13.0, -5.0, 5.0), 1.0)]
    region = in_box(GRID, 0.0, fits[0][1])
    m = posterior_region(GRID, BoxReadings(X, y, 0.5, region, fits, E))
    assert (m == truth).all()
    m2 = posterior_region(GRID, BoxReadings(np.vstack([X, E]), np.r_[y, np.ones(len(E))], 0.5, region, fits))
    assert (m2 & ~truth).any()


def test_two_ends_of_one_band_are_one_band_by_evidence():
    """Soft probes at both ends of a band, nothing between: one band explains them better than two
    (V_AB Z > V_A V_B); two rows with hard probes between them cannot be one band (V_AB = 0)."""
    from rasec_opt.regions.band_posterior import band_volume, prior_volume
    from rasec_opt.regions.band_region import _merge_groups

    Z = prior_volume(LO, HI)
    A = np.array([[-12.0, -2.0], [-12.0, 2.0], [-10.0, 0.0]])
    B = np.array([[10.0, -2.0], [10.0, 2.0], [12.0, 0.0]])
    H = np.array([[x, s * 7.0] for x in (-12.0, -4.0, 4.0, 12.0) for s in (-1, 1)] + [[-17.0, 0.0], [17.0, 0.0]])
    vol = lambda S, C: band_volume(S, C, LO, HI)
    assert vol(np.vstack([A, B]), H) * Z > vol(A, np.vstack([B, H])) * vol(B, np.vstack([A, H]))
    A2, B2 = A + [0.0, 6.0], A - [0.0, 6.0]
    H2 = np.array([[x, 0.0] for x in (-14.0, -11.0, -8.0)])
    assert vol(np.vstack([A2, B2]), H2) == 0.0
    # the greedy merge takes the pair of best evidence while it is above 1
    g = lambda i: ([i], np.eye(3, dtype=bool)[i], np.zeros(0, bool), np.zeros((0, 2)))
    table = {(0,): 2.0, (1,): 2.0, (2,): 2.0, (0, 1): 8.0, (0, 2): 1.0, (1, 2): 1.0, (0, 1, 2): 0.1}
    out = _merge_groups([g(0), g(1), g(2)], lambda q: table[tuple(sorted(q[0]))], Z=1.0)
    assert sorted(sorted(q[0]) for q in out) == [[0, 1], [2]]


def test_robust_posterior_at_one_angle_matches_counting_every_box_with_one_wrong_reading():
    """With one angle, the mixture of :func:`robust_terms` equals counting the boxes of a 0.5 mm side
    lattice with weight 1 when every reading agrees, ε/(1-ε) when exactly one disagrees (a soft reading
    outside, or a hard one inside), 0 otherwise."""
    from rasec_opt.regions.band_posterior import (
        BandSpace,
        Fixed,
        Rates,
        robust_posterior,
        robust_terms,
    )

    g1 = np.arange(-15.0, 15.01, 1.0)
    G = np.stack(np.meshgrid(g1, g1), -1).reshape(-1, 2)
    lo, hi = G.min(0), G.max(0)
    S = np.array([[-4.0, 0.0], [3.0, 1.0], [9.0, 0.0]])
    H = np.array([[0.0, 0.0], [0.0, 5.0], [2.0, -4.0], [12.0, 1.0], [-10.0, 0.0]])
    eps = 0.1
    fam = BandFamily(length_mm=(8.0, 20.0), width_mm=(3.0, 7.0), angle_deg=(0.0, 0.0))
    terms = robust_terms(S, H, Fixed(), BandSpace(lo, hi, fam), Rates(eps))
    P = robust_posterior(G, terms, lo, hi, fam)
    h = 0.5
    a = np.arange(-15.0, 15.0 + 1e-9, h) + h / 2
    A, B, Cc, D = np.meshgrid(a, a, a, a, indexing="ij", sparse=True)
    ok = (B - A >= 8.0) & (B - A <= 20.0) & (D - Cc >= 3.0) & (D - Cc <= 7.0) & (B <= 15.0) & (D <= 15.0)
    inside = lambda x, y: (A < x) & (x < B) & (Cc < y) & (y < D)
    wrong = sum((~inside(x, y)).astype(np.int8) for x, y in S) + sum(inside(x, y).astype(np.int8) for x, y in H)
    w = np.where(ok & (wrong == 0), 1.0, np.where(ok & (wrong == 1), eps / (1 - eps), 0.0))
    n = w.sum()
    assert n > 0
    for x, y in [(0.0, 0.0), (-6.0, 0.0), (6.0, 1.0), (0.0, 3.0), (11.0, -1.0), (-9.0, 2.0), (13.0, 0.0)]:
        i = int(np.flatnonzero((G[:, 0] == x) & (G[:, 1] == y))[0])
        q = float((w * inside(x, y)).sum() / n)
        assert abs(P[i] - q) < 0.03, (x, y, P[i], q)
    # the hard reading at (0, 0) cuts every band without a wrong reading: the mixture bridges it
    i0 = int(np.flatnonzero((G[:, 0] == 0.0) & (G[:, 1] == 0.0))[0])
    assert band_posterior(G, S, H, lo, hi, fam)[0] is None and P[i0] > 0.3


def _lattice_readings(cx, cy, length, width, angle_deg):
    """Probes on a 4 mm lattice over the workspace reading 1 inside a band and 0 outside, and the band's truth."""
    t = np.deg2rad(angle_deg)

    def inside(Q):
        u = np.cos(t) * (Q[:, 0] - cx) + np.sin(t) * (Q[:, 1] - cy)
        v = -np.sin(t) * (Q[:, 0] - cx) + np.cos(t) * (Q[:, 1] - cy)
        return (np.abs(u) <= length / 2) & (np.abs(v) <= width / 2)

    g1 = np.arange(-24.0, 24.01, 4.0)
    P = np.stack(np.meshgrid(g1, g1 + 1.0), -1).reshape(-1, 2)
    P = P[(np.abs(P) <= 25).all(1)]
    return P, inside(P).astype(float), inside


def _route_map_f1(P, y, inside, reading_error):
    """F1 of route's band map (its band posterior alone: the property under test) on these readings."""
    from rasec_opt.metrics import prf1
    from rasec_opt.planner import Planner

    pl = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]},
                  "workspace": {"size_mm": [50, 50], "spacing_mm": 1.0}}, "route",
                 solver_options={"reading_error": reading_error, "region_model": "bands"})
    for p, v in zip(P, y):
        pl.tell(p, v)
    m = pl.region_mask()
    return float(prf1(m, inside(pl.grid))[2]), m, pl


def _check_one_wrong_reading(cx, cy, length, width, angle, pick, soft_kind, require=assume, family=assume):
    P, y, inside = _lattice_readings(cx, cy, length, width, angle)
    from rasec_opt.regions.band_posterior import band_volume
    family(band_volume(P[y > 0.5], P[y <= 0.5], LO, HI) > 0.0)   # the clean readings: a band of the family
    key = {tuple(p): v for p, v in zip(P, y)}
    near = lambda p, v: all(key.get((p[0] + dx, p[1] + dy), v) == v for dx, dy in ((4, 0), (-4, 0), (0, 4), (0, -4)))
    if soft_kind:   # a soft reading with every probe within 8 mm hard, and a band's length from the band
        cand = [i for i, p in enumerate(P) if y[i] == 0 and np.hypot(*(P[y > 0.5] - p).T).min() > 9
                and (np.abs(P - p).max(1) <= 8).sum() >= 20]
    else:
        cand = [i for i, p in enumerate(P) if y[i] == 1 and near(p, 1.0)]
    if not cand:
        return
    i = cand[pick % len(cand)]
    y2 = y.copy()
    y2[i] = 1.0 - y2[i]
    S = P[i:i + 1] if soft_kind else P[y2 > 0.5]
    require(band_volume(S, P[y2 <= 0.5], LO, HI) == 0.0)   # the premise: no band agrees with every reading
    f_clean = _route_map_f1(P, y, inside, 0.05)[0]
    f_wrong, m, pl = _route_map_f1(P, y2, inside, 0.05)
    assert f_wrong >= f_clean - 0.01, (f_clean, f_wrong)
    assert m[pl.problem.workspace.nearest_index(P[i])] == bool(y[i])
    assert _route_map_f1(P, y, inside, 0.0)[0] == f_clean


@settings(max_examples=12, deadline=None, derandomize=True)
@given(st.floats(-8, 8), st.floats(-8, 8), st.floats(20, 35), st.floats(6, 12), st.floats(-20, 20),
       st.integers(0, 99), st.booleans())
def test_one_wrong_reading_inside_a_band_no_longer_cuts_it(cx, cy, length, width, angle, pick, soft_kind):
    """A hard reading amid soft ones (its four lattice neighbours soft), or a lone soft reading amid hard
    ones, where no band of the family agrees with every reading but one does with the clean readings
    (a band crossing the grid's edge is outside the family: pinned below): the robust map gives the same
    F1 as without the wrong reading; the map that trusts every reading (``reading_error`` 0) is cut or
    grows a box. The same examples every run (derandomized)."""
    _check_one_wrong_reading(cx, cy, length, width, angle, pick, soft_kind)


def _premise(geometry, what="some band agrees with every reading"):
    def check(ok):
        if not ok:
            raise RuntimeError(f"{geometry}: {what}")
    return check


def test_a_wrong_hard_reading_that_leaves_no_box_is_still_bridged():
    """Found by random search: a band 12 mm wide whose wrong hard reading leaves its cluster with no box
    at all (every box of its soft readings holds that hard one), so the map was the GP's region
    (F1 −0.099). The robust map now weighs such a cluster's bands too, and bridges the reading."""
    geometry = (1.0, 3.5, 34.0, 12.0, 13.0, 0, False)
    _check_one_wrong_reading(*geometry, require=_premise(geometry),
                             family=_premise(geometry, "no band of the family agrees with the clean readings"))


@pytest.mark.xfail(strict=True, raises=AssertionError, reason="a band outside the family route assumes: no band "
                   "inside the grid's rectangle agrees even with the clean readings")
def test_a_band_beyond_the_grid_is_outside_the_family():
    """Found by random search: a band whose corner lies 0.5 mm beyond the grid's last column (the family
    keeps every band inside the grid's rectangle; random layouts keep 1 mm inside the workspace). No
    band of the family agrees even with the clean readings: the trusting map falls back to the completed
    box (F1 0.987), the robust one explains the readings by one wrong soft reading at a corner (0.968),
    and with the wrong reading its two pieces cannot be one band (0.937). Strict: a fix makes it pass."""
    geometry = (8.0, 0.0, 34.0, 9.0, 9.0, 0, False)
    P, y, _ = _lattice_readings(*geometry[:5])
    from rasec_opt.regions.band_posterior import band_volume
    if band_volume(P[y > 0.5], P[y <= 0.5], LO, HI) > 0.0:
        raise RuntimeError(f"{geometry}: a band of the family agrees with the clean readings")
    _check_one_wrong_reading(*geometry, require=_premise(geometry), family=lambda ok: None)


def test_readings_that_a_band_agrees_with_keep_the_exact_posterior():
    """Where some band of the family holds every soft reading and no hard one, the robust terms are that
    single hypothesis (the limit ε → 0), so the map is the hard-constraint posterior bit for bit; a
    single soft reading also competes with "no band" (weight ε/(1-ε) Z/λ, P = 0)."""
    from rasec_opt.regions.band_posterior import (
        BandSpace,
        Fixed,
        Rates,
        prior_volume,
        robust_posterior,
        robust_terms,
    )

    S = np.array([[-9.0, 0.0], [-3.0, 1.0], [3.0, 0.0], [9.0, 1.0]])
    H = np.array([[x, s * 7.0] for x in (-9.0, 0.0, 9.0) for s in (-1, 1)] + [[-17.0, 0.0], [17.0, 0.0]])
    none = np.zeros((0, 2))
    terms = robust_terms(S, H, Fixed(none, none), BandSpace(LO, HI), Rates(0.05))
    assert len(terms) == 1
    np.testing.assert_array_equal(robust_posterior(GRID, terms, LO, HI), band_posterior(GRID, S, H, LO, HI)[0])
    one = robust_terms(S[:1], H, Fixed(none, none), BandSpace(LO, HI), Rates(0.05, band_rate=2.0))
    assert len(one) == 2 and one[1][2] is None
    assert abs(one[1][0] - 0.05 / 0.95 * prior_volume(LO, HI) / 2.0) < 1e-6 * one[1][0]
    P1 = robust_posterior(GRID, one, LO, HI)
    np.testing.assert_allclose(P1, band_posterior(GRID, S[:1], H, LO, HI)[0] * one[0][0] / (one[0][0] + one[1][0]))


def test_boxes_without_soft_probes_pass_through_the_robust_merge():
    """A fitted box may hold no soft reading (e.g. its readings moved to the edge set): the robust map
    still merges and maps the others, as the map without wrong readings does."""
    from rasec_opt.regions.band_region import BandPrior, BoxReadings, posterior_region
    from rasec_opt.regions.boxes import in_box

    S = np.array([[x, y] for x in (-9.0, -3.0, 3.0, 9.0) for y in (-2.0, 2.0)])
    H = np.array([[x, s * 7.0] for x in (-9.0, 0.0, 9.0) for s in (-1, 1)] + [[s * 15.0, 0.0] for s in (-1, 1)])
    X = np.vstack([S, H])
    y = np.r_[np.ones(len(S)), np.zeros(len(H))]
    fits = [(0.0, (-12.0, 12.0, -4.0, 4.0), 1.0), (0.0, (16.0, 20.0, 16.0, 20.0), 1.0), None]
    region = in_box(GRID, 0.0, fits[0][1]) | in_box(GRID, 0.0, fits[1][1])
    m = posterior_region(GRID, BoxReadings(X, y, 0.5, region, fits), BandPrior(error_rate=0.05, band_rate=2.0))
    m0 = posterior_region(GRID, BoxReadings(X, y, 0.5, region, fits))
    np.testing.assert_array_equal(m, m0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(-25, 25), st.integers(-25, 25), st.sampled_from([0.0, 0.3, 0.5, 0.7, 1.0])),
                min_size=1, max_size=30),
       st.lists(st.one_of(st.none(), st.tuples(st.floats(-0.35, 0.35), st.integers(-25, 15), st.integers(1, 25),
                                               st.integers(-25, 20), st.integers(1, 12))), min_size=1, max_size=4),
       st.lists(st.tuples(st.integers(-25, 25), st.integers(-25, 25)), max_size=4))
def test_the_robust_map_takes_any_readings_and_boxes(readings, boxes, edges):
    """Any readings, any fitted boxes (with or without soft readings inside, or none, and soft readings
    outside every box) and any edge readings: the robust map never raises and is a region of the grid."""
    from rasec_opt.regions.band_region import BandPrior, BoxReadings, posterior_region
    from rasec_opt.regions.boxes import in_box

    pts = {}
    for x, y, v in readings:
        pts.setdefault((float(x), float(y)), v)
    X = np.array(list(pts), dtype=float)
    y = np.array(list(pts.values()))
    fits = [None if b is None else (b[0], (float(b[1]), float(b[1] + b[2]), float(b[3]), float(b[3] + b[4])), 1.0)
            for b in boxes]
    region = np.zeros(len(GRID), dtype=bool)
    for f in fits:
        if f is not None:
            region |= in_box(GRID, f[0], f[1])
    E = np.array([e for e in set(edges) if e not in pts], dtype=float).reshape(-1, 2)
    if (y >= 0.5).any():   # the fallback region of clusters no box fits: around the soft readings
        region |= (((GRID[:, None, :] - X[y >= 0.5][None]) ** 2).sum(-1) <= 9.0).any(1)
    for cell in (None, 1.0):
        m = posterior_region(GRID, BoxReadings(X, y, 0.5, region, fits, E),
                             BandPrior(error_rate=0.05, band_rate=2.0, cell_mm=cell), shape=(len(g), len(g)))
        assert m.shape == (len(GRID),) and m.dtype == bool



def _map(P, y, **opts):
    from rasec_opt.planner import Planner

    pl = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]},
                  "workspace": {"size_mm": [50, 50], "spacing_mm": 1.0}}, "route", solver_options=opts)
    for p, v in zip(P, y):
        pl.tell(p, v)
    return pl.region_mask(), pl.grid


def _f1(P, y, inside, **opts):
    from rasec_opt.metrics import prf1

    m, G = _map(P, y, **opts)
    return float(prf1(m, inside(G))[2])


@pytest.mark.parametrize("wrong", [
    (((0.0, -15.0), 0.6),),                      # above the level amid hard readings, far from the band
    (((0.0, -15.0), 0.6), ((-12.0, 15.0), 0.7)),  # two of them, far apart
])
def test_wrong_in_between_readings_far_from_a_band_make_no_band(wrong):
    """An in-between reading above the level in hard tissue is a box of its own with no soft reading:
    weighed against "it is wrong and there is no band", it makes no band, and F1 is as without it.
    Taken as an edge (``doubt_edges`` false, or ``reading_error`` 0) its box keeps P = 1 and F1 falls."""
    P, y, inside = _lattice_readings(0.0, 1.0, 26.0, 9.0, 5.0)
    y2 = y.copy()
    for q, v in wrong:
        y2[(P == q).all(1)] = v
    clean = _f1(P, y, inside, reading_error=0.05)
    assert _f1(P, y2, inside, reading_error=0.05) == clean
    assert _f1(P, y2, inside, reading_error=0.05, doubt_edges=False) < clean - 0.02
    assert _f1(P, y2, inside, reading_error=0.0) < clean - 0.02


def test_a_genuine_edge_reading_still_pins_the_edge():
    """A band's end between its outermost soft probe (x = 12) and the next hard one (x = 16): an in-between
    reading on the true end (x = 13) pins the map's end there, as when every in-between reading is an edge."""
    P, y, _ = _lattice_readings(1.0, 1.0, 24.0, 8.0, 0.0)
    m0, G = _map(P, y, reading_error=0.05)
    Pe, ye = np.vstack([P, [[13.0, 1.0]]]), np.r_[y, 0.5]
    m, _ = _map(Pe, ye, reading_error=0.05)
    row = G[:, 1] == 1.0
    assert G[row & m0][:, 0].max() == 14.0 and G[row & m][:, 0].max() == 13.0
    np.testing.assert_array_equal(m, _map(Pe, ye, reading_error=0.05, doubt_edges=False)[0])


def test_the_robust_map_takes_readings_on_an_edge_with_no_box_at_all():
    """No fitted box, a soft reading in the region and a reading on an edge: the robust map weighs
    the loose cluster and does not try to give the edge reading to a box."""
    from rasec_opt.regions.band_region import BandPrior, BoxReadings, posterior_region

    region = np.ones(len(GRID), dtype=bool)
    m = posterior_region(GRID, BoxReadings(np.array([[3.0, 2.0]]), np.array([1.0]), 0.5, region, [],
                                     np.array([[0.0, 0.0]])), BandPrior(error_rate=0.05), shape=(len(g), len(g)))
    assert m.shape == (len(GRID),) and m.dtype == bool and m.any()
