"""The outlier screen: re-probes are stay moves within every limit, spikes are outvoted,
the screen is seeded and resumable, and affine maps of the readings change nothing."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt import Planner, prf1, run_episode
from rasec_opt.phantoms import Phantom, Probe, Rect
from rasec_opt.problem import problem_from_dict

SMALL = {"workspace": {"size_mm": [16, 12], "spacing_mm": 1.0},
         "phantom": {"regions": [{"shape": "rect", "center_mm": [1, 0], "size_mm": [10, 5], "angle_deg": 8}],
                     "noise_std": 0.05, "outlier_rate": 0.2, "outlier_kind": "mixed"},
         "model": {"outliers": "reprobe"}, "robot": {"start_mm": [-6, -4]}}


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(M=st.floats(1.0, 4.0), N=st.sampled_from([1e-6, 0.5, 5.0]), travel=st.floats(0.5, 30.0),
       seed=st.integers(0, 10_000), solver=st.sampled_from(["grid_exact", "route", "lattice"]))
def test_reprobes_are_stay_moves_and_limits_stay_hard(M, N, travel, seed, solver):
    d = {**SMALL, "constraints": {"max_step_mm": M, "max_base_rotation_deg": N, "total_travel_mm": travel}}
    p = problem_from_dict(d)
    r = run_episode(p, solver, seed=seed, n_probes=12)
    steps = r.planner.steps
    for a, b in itertools.pairwise(steps):
        if b.proposal.get("reprobe"):
            assert b.point_mm == a.point_mm and b.travel_mm == 0.0 and b.rotation_deg == 0.0
            assert b.proposal["feasible"]
    v = r.violations
    assert v["steps"] == 0 and v["step_mm"] == 0 and v["rotation_deg"] == 0
    assert r.planner.travel_mm <= travel + 1e-6


def test_a_spike_is_reprobed_and_outvoted():
    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    for x, v in (((0, 0), 0.02), ((8, 0), 0.97), ((-8, 0), 0.01), ((0, 8), 1.02)):
        pl.tell(x, v)
    pl.tell((0, -8), 7.5)                       # a spike: 15 half-contrasts off the level
    prop = pl.ask()
    assert prop.diagnostics["reprobe"] and prop.point_mm.tolist() == [0.0, -8.0]
    assert prop.diagnostics["travel_mm"] == 0.0 and prop.feasible
    pl.tell(prop.point_mm, 0.04)                # the re-probe reads plain: it wins
    assert pl.left_out.tolist() == [4] and 7.5 not in pl.gp.y.tolist() and pl.gp.n == 5
    assert not pl.ask().diagnostics.get("reprobe")
    assert pl.probes[:, 2].tolist() == [0.02, 0.97, 0.01, 1.02, 7.5, 0.04]  # nothing recorded is lost


def test_two_agreeing_readings_are_a_real_feature():
    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    for x, v in (((0, 0), 0.0), ((2, 0), 0.0), ((0, 2), 0.0), ((2, 2), 0.0), ((-2, 0), 0.0)):
        pl.tell(x, v)
    pl.tell((1, 1), 1.0)                        # soft where the map says hard
    assert pl.ask().diagnostics.get("reprobe")
    pl.tell((1, 1), 0.98)
    assert pl.left_out.tolist() == [] and pl.gp.n == 7


def test_seeded_outliers_and_a_resumed_session_are_identical(tmp_path):
    p = problem_from_dict(SMALL)
    a = run_episode(p, "lattice", seed=4, n_probes=25)
    b = run_episode(p, "lattice", seed=4, n_probes=25)
    np.testing.assert_array_equal(a.probes, b.probes)
    pl = Planner(p, "lattice", seed=4, state_path=tmp_path / "s.json")
    probe = Probe(p.phantom, 0.05, seed=9, outlier_rate=0.2, outlier_kind="mixed")
    for _ in range(20):
        q = pl.ask()
        pl.tell(q.point_mm, probe(q.point_mm))
    pl.close()
    again = Planner.load(tmp_path / "s.json", state_path=None)
    assert again.left_out.tolist() == pl.left_out.tolist()
    np.testing.assert_array_equal(again.gp.y, pl.gp.y)
    assert again.ask().point_mm.tolist() == pl.ask().point_mm.tolist()


def test_outliers_leave_the_clean_stream_alone():
    ph = Phantom((Rect((0, 0), (6, 4)),))
    pts = np.random.default_rng(1).uniform(-5, 5, (200, 2))
    clean = Probe(ph, 0.05, seed=3)
    dirty = Probe(ph, 0.05, seed=3, outlier_rate=0.1, outlier_kind="uniform")
    a = np.array([clean(x) for x in pts])
    b = np.array([dirty(x) for x in pts])
    bad = np.array(dirty.outliers)
    assert 8 <= bad.sum() <= 35 and np.array_equal(a[~bad], b[~bad])
    assert np.all((b[bad] >= 0) & (b[bad] <= 1))


def test_positive_affine_maps_change_nothing_with_the_screen():
    base = {**SMALL, "model": {"outliers": "reprobe", "level": "adaptive"}}
    p = problem_from_dict(base)
    S = p.grid_softness
    # (an exact 0 is a lost contact in the sensor's own units, so "zero" outliers are left out here)
    probe = Probe(p.phantom, 0.05, seed=2, outlier_rate=0.2, outlier_kind="uniform", grid_lookup=(p.workspace, S))
    raw = {}
    planners = [Planner(p, "lattice", seed=1) for _ in range(2)]
    for _ in range(25):
        props = [pl.ask() for pl in planners]
        np.testing.assert_allclose(props[0].point_mm, props[1].point_mm)
        key = tuple(props[0].point_mm)
        v = raw.setdefault((key, planners[0].n), probe(props[0].point_mm))
        planners[0].tell(props[0].point_mm, v)
        planners[1].tell(props[1].point_mm, 40.0 + 25.0 * v)
    assert planners[0].left_out.tolist() == planners[1].left_out.tolist()
    f = [prf1(pl.region_mask(), p.truth_mask)[2] for pl in planners]
    assert f[0] == f[1]


def test_slow_drift_does_not_hurt():
    p = problem_from_dict({**SMALL, "model": {"outliers": "reprobe", "level": "adaptive"},
                           "phantom": {**SMALL["phantom"], "outlier_rate": 0.0}})
    S = p.grid_softness
    f = []
    for drift in (0.0, 0.004):  # 0.1 of the contrast over 25 probes
        pl = Planner(p, "lattice", seed=1)
        rng = np.random.default_rng(0)
        for t in range(25):
            q = pl.ask()
            i = p.workspace.nearest_index(q.point_mm)
            pl.tell(q.point_mm, S[i] + rng.normal(0, 0.05) + drift * t)
        f.append(prf1(pl.region_mask(), p.truth_mask)[2])
    assert f[1] >= f[0] - 0.05


def test_the_stuck_and_zero_checks_survive_their_own_accepted_readings():
    from rasec_opt.screen import never_repeats
    assert never_repeats(np.array([0.1, 0.0, 0.0, 0.93, 0.93, 0.2]))  # zeros and repeats of the one before
    assert not never_repeats(np.array([0.1, 0.5, 0.1]))                # a repeat further back: quantised
    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    for x, v in (((0, 0), 0.03), ((9, 0), 0.96), ((-9, 0), 0.02), ((0, 9), 1.01), ((18, 18), 0.0)):
        pl.tell(x, v)
    assert pl.ask().diagnostics.get("reprobe")          # a zero where the map knows nothing
    pl.tell((18, 18), 0.04)                             # hard tissue after all: both readings used
    assert pl.left_out.tolist() == [] and 0.0 in pl.gp.y.tolist()
    pl.tell((-18, 18), 0.0)                             # a second zero is still suspect
    assert pl.ask().diagnostics.get("reason") == "zero"


def _ring(pl, noise, rng, n=10):
    for k in range(n):                                  # a ring of probes 12 mm apart, alternately soft
        a = np.radians(360 / n * k)
        pl.tell((20 * np.cos(a), 20 * np.sin(a)), (1.0 if k % 2 else 0.0) + noise * rng.standard_normal())


def test_a_reading_off_the_class_values_is_suspect_at_the_sensors_noise():
    def planner_with(noise, fault, value=0.8):
        pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
        rng = np.random.default_rng(0)
        _ring(pl, noise, rng)
        if fault:                                       # the sensor shows a fault: a spike outvoted by its re-probe
            pl.tell((0, -9), 7.0)
            pl.tell(pl.ask().point_mm, 0.01)
            assert pl.screen.status[-2] == "rejected"
        pl.tell((0, 0), value)                          # far from every probe: only its value can tell
        return pl.ask().diagnostics.get("reason")
    assert planner_with(0.02, True) == "ambiguous"      # 10 noise-σ below the soft reading
    assert planner_with(0.15, True) is None             # within the noise of a noisier sensor
    assert planner_with(0.02, False, 0.5) is None       # no fault seen yet: the classes' midpoint is what an edge gives
    assert planner_with(0.02, False) == "ambiguous"     # ... and 0.8 is a value no edge gives


def test_an_edge_explains_an_in_between_reading_only_at_the_classes_midpoint():
    """Between a soft and a hard reading 4 mm away (an edge), a reading at the classes'
    midpoint is what a probe centred on the edge gives and is used; a value off the midpoint is
    what a wrong contact gives and is re-probed, before the sensor has shown any fault."""
    from rasec_opt.screen import Screen

    def reason(value, **screen):
        pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
        if screen:
            pl.screen.rules = Screen(**screen)
        rng = np.random.default_rng(3)
        _ring(pl, 0.02, rng)
        pl.tell((0, 4), 1.0 + 0.02 * rng.standard_normal())
        pl.tell((0, -4), 0.02 * rng.standard_normal())
        pl.tell((0, 0), value)
        return pl.ask().diagnostics.get("reason")
    assert reason(0.5) is None                          # the midpoint: an edge's reading
    assert reason(0.8) == "ambiguous"                   # off the midpoint: pressed again
    assert reason(0.2) == "ambiguous"
    assert reason(0.8, edge_needs_midpoint=False) is None   # the older rule: any value at an edge


def test_in_between_readings_at_an_edge_cost_no_probe_and_keep_the_classes():
    """A clean record with many in-between readings (probes on an edge) before the second soft
    one: the edge's readings are not re-probed (at most the soft readings that follow them) and
    nothing is left out: the soft readings do not come to look beyond the classes."""
    pl = Planner({"model": {"level": "adaptive", "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    rng = np.random.default_rng(1)
    pts = [(20.0, 20.0)] + [(x, -12.0) for x in range(-20, 21, 5)] + [(x, 0.0) for x in range(-20, 21, 5)] \
        + [(x, 6.0) for x in range(-20, 21, 5)]
    vals = [1.0] + [0.0] * 9 + [0.5] * 9 + [1.0] * 9      # one soft, hard, then on the edge, then soft
    reprobes = 0
    for x, v in zip(pts, vals):
        pl.ask()
        pl.tell(x, v + 0.03 * rng.standard_normal())
        if pl.ask().diagnostics.get("reprobe"):       # pressed again: the same tissue reads the same
            reprobes += 1
            pl.tell(x, v + 0.03 * rng.standard_normal())
    assert reprobes <= 2                                # the first soft readings after the edge's may be
    assert pl.left_out.tolist() == [] and pl.gp.n == 28 + reprobes


@settings(max_examples=60, deadline=None)
@given(lam=st.floats(0.5, 50), n=st.integers(5, 15), m=st.integers(0, 4), seed=st.integers(0, 10_000))
def test_in_between_readings_do_not_move_the_class_values(lam, n, m, seed):
    """Fewer in-between readings than a class has (each side's nearer third to h) leave the
    class values exactly the medians of the clean readings."""
    from rasec_opt.screen import class_values
    rng = np.random.default_rng(seed)
    h, d = 0.0, lam
    soft = lam + rng.uniform(-0.2, 0.2, n) * d
    hard = -lam + rng.uniform(-0.2, 0.2, n + 3) * d
    mid = np.r_[rng.uniform(0, 0.3, min(m, n - 1)) * d, -rng.uniform(1e-9, 0.3, m) * d]
    got = class_values(np.r_[soft, mid, hard], h, 5)
    assert got is not None
    assert got[0] == np.median(soft) and got[1] == np.median(hard)


def test_a_suspect_the_map_settles_is_used_at_once():
    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    for x, v in (((0, 0), 0.03), ((1, 0), 0.01), ((0, 1), 0.02), ((-1, 0), 0.04), ((20, 20), 0.97)):
        pl.tell(x, v)
    pl.tell((0, -1), 0.0)                               # an exact zero amid hard readings: it cannot mislead
    assert not pl.ask().diagnostics.get("reprobe") and pl.left_out.tolist() == []


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values=st.lists(st.one_of(st.sampled_from([0.0, 0.5, 1.0, -40.0, 60.0]), st.floats(-3, 4)),
                       min_size=3, max_size=30),
       level=st.sampled_from([0.5, "adaptive"]), follow=st.booleans())
def test_any_reading_sequence_keeps_the_screen_consistent(values, level, follow):
    """Zeros, repeats, spikes and in-between values in any order: the map holds exactly the
    readings marked "map", the solvers' probed mask exactly their points (and the suspects'),
    a suspect is followed by a stay proposal, nothing recorded is lost."""
    pl = Planner({"workspace": {"size_mm": [20, 20]}, "model": {"level": level, "outliers": "reprobe"},
                  "robot": {"start_mm": [0, 0]}}, "grid_exact", seed=1)
    for v in values:
        q = pl.ask()
        if q.diagnostics.get("reprobe"):
            assert q.diagnostics["travel_mm"] == 0.0 and q.feasible
        x = q.point_mm if follow or not q.diagnostics.get("reprobe") else np.array([3.0, -2.0])
        pl.tell(x, v)
        used = [i for i, s in enumerate(pl.screen.status) if s == "map"]
        assert pl.gp.n == len(used)
        np.testing.assert_array_equal(pl.gp.y, [pl.screen.obs_v[i] for i in used])
        held = {pl.map.grid_index(pl.screen.obs_x[i]) for i, s in enumerate(pl.screen.status) if s in ("map", "suspect")}
        assert set(np.flatnonzero(pl.state().probed).tolist()) == held - {None}  # the solvers' one picture
    assert pl.probes[:, 2].tolist() == [float(v) for v in values]


def _two_class_planner():
    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    rng = np.random.default_rng(3)
    return pl, rng


def test_a_spike_let_in_before_the_record_could_tell_is_left_out_later():
    pl, rng = _two_class_planner()
    pl.tell((0, 0), 4.0)                                # the first reading: nothing to judge it by
    for k in range(12):                                 # then a ring of plain readings of both classes
        a = np.radians(30 * k)
        pl.tell((20 * np.cos(a), 20 * np.sin(a)), (1.0 if k % 2 else 0.0) + 0.05 * rng.standard_normal())
    assert 0 in pl.left_out.tolist() and 4.0 not in pl.gp.y.tolist()
    assert pl.probes[0, 2] == 4.0                       # recorded all the same
    assert not pl.state().probed[pl.problem.workspace.nearest_index(np.zeros(2))]  # may be probed again


def test_a_median_of_three_suspect_readings_is_not_confirmed():
    pl, rng = _two_class_planner()
    for k in range(12):
        a = np.radians(30 * k)
        pl.tell((20 * np.cos(a), 20 * np.sin(a)), (1.0 if k % 2 else 0.0) + 0.05 * rng.standard_normal())
    for v in (-4.2, -6.0, 5.4):                         # three spikes in a row at one point
        q = pl.ask()
        pl.tell((0, 0) if v == -4.2 else q.point_mm, v)
    assert not pl.ask().diagnostics.get("reprobe")
    assert set(pl.left_out.tolist()) == {12, 13, 14} and pl.gp.n == 12


def _cluster_planner():
    """Hard readings 2 mm apart around the origin, soft ones 12 and 20 mm away (fixed level 0.5)."""
    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    rng = np.random.default_rng(5)
    for x in (-2, 0, 2):
        for y in (-2, 0, 2):
            if (x, y) != (0, 0):
                pl.tell((x, y), 0.02 * rng.standard_normal())
    for k in range(5):
        a = np.radians(72 * k)
        pl.tell((20 * np.cos(a), 20 * np.sin(a)), 1.0 + 0.02 * rng.standard_normal())
    pl.tell((12, 0), 1.0 + 0.02 * rng.standard_normal())
    return pl


def test_in_between_readings_amid_one_class_make_the_screen_doubt_them():
    pl = _cluster_planner()
    pl.tell((0, 0), 0.4)                                # in between, amid hard readings: used (no fault yet)
    assert not pl.ask().diagnostics.get("reprobe") and pl.screen.trust() == -1
    pl.tell((7, 0), 0.6)                                # in between at an edge (hard 5 mm left, soft 5 mm right)
    assert pl.ask().diagnostics.get("reason") == "ambiguous"   # re-probed all the same: the record doubts them


def test_in_between_readings_the_record_shows_genuine_are_used():
    pl = _cluster_planner()
    pl.tell((0, -9), 7.0)                               # a fault: a spike outvoted by its re-probe
    pl.tell(pl.ask().point_mm, 0.01)
    assert pl.screen.faults() == 1
    pl.tell((-12, 12), 0.5)                             # in between, far from every reading: doubted now
    q = pl.ask()
    assert q.diagnostics.get("reason") == "ambiguous"
    pl.tell(q.point_mm, 0.52)                           # the re-probe agrees: an edge's after all
    assert pl.screen.trust() == 1 and pl.left_out.tolist() == [14]
    pl.tell((12, -12), 0.55)                            # the next in-between reading is used as it is
    assert not pl.ask().diagnostics.get("reprobe")


def _tell_until_used(pl, rng, x, tissue):
    """Tell a reading of ``tissue`` at x and press again while the planner asks; the re-probes made."""
    pl.tell(x, tissue + 0.05 * rng.standard_normal())
    n = 0
    while pl.ask().diagnostics.get("reprobe"):              # pressed again: the same tissue, new noise
        n += 1
        pl.tell(x, tissue + 0.05 * rng.standard_normal())
    return n


def test_an_adaptive_level_over_one_tissue_does_not_judge_noise_as_classes():
    """Under an adaptive level (the readings' mid-range) a record of one tissue puts the level
    inside its noise: noise readings must not be judged in between, spikes or outvoted, and the
    first reading of the other tissue, re-probed, must agree with its re-probe (no third probe).
    Nothing good is left out, and the sensor is never taken to have shown a fault."""
    noise_reprobes = third = left = faults = 0
    for seed in range(10):
        rng = np.random.default_rng(seed)
        pl = Planner({"model": {"level": "adaptive", "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
        pts = rng.permutation([(x, y) for x in range(-20, 21, 8) for y in range(-20, 21, 8)])[:16]
        noise_reprobes += sum(_tell_until_used(pl, rng, x, 0.0) for x in pts[:12])  # hard tissue only
        third += _tell_until_used(pl, rng, pts[12], 1.0) >= 2                        # the first soft reading
        for x in pts[13:]:
            _tell_until_used(pl, rng, x, 1.0)
        left += len(pl.left_out)
        faults += pl.screen.faults()
    assert (third, left, faults) == (0, 0, 0)
    assert noise_reprobes <= 2                                  # a 3-reading record says little of its noise


@settings(max_examples=40, deadline=None)
@given(n=st.integers(5, 30), soft=st.integers(0, 6), a=st.floats(-50, 50), b=st.floats(0.01, 100),
       seed=st.integers(0, 10_000))
def test_whether_the_level_is_settled_is_scale_free(n, soft, a, b, seed):
    """The adaptive level's settledness reads the readings only through their order and ratios:
    a positive affine map changes nothing; two tissues 50 noise-σ apart settle it."""
    from rasec_opt.screen import contrast_shown
    rng = np.random.default_rng(seed)
    y = np.r_[rng.normal(0, 0.02, n), rng.normal(1, 0.02, soft)]
    h = 0.5 * (y.max() + y.min())
    z = a + b * y
    assert contrast_shown(y, h) == contrast_shown(z, 0.5 * (z.max() + z.min()))
    if soft >= 1:
        assert contrast_shown(y, h)


def _adaptive_planner():
    return Planner({"model": {"level": "adaptive", "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")


def _tell_confirmed(pl, x, v):
    """Tell a reading; press again (the same value) if the screen asks for a re-probe."""
    pl.tell(x, v)
    if pl.ask().diagnostics.get("reprobe"):
        pl.tell(x, v + 0.01)


@pytest.mark.parametrize("spike", [50.0, -50.0, 2.5, -2.0])
def test_a_spike_among_the_first_readings_does_not_make_the_adaptive_level(spike):
    """The second reading spikes, before anything can judge it: once the map holds enough
    other readings it is left out, and the level is the genuine readings' mid-range."""
    pl = _adaptive_planner()
    pl.tell((0, 0), 0.02)
    pl.tell((5, 0), spike)
    for k, x in enumerate(range(10, 30, 5)):
        pl.tell((x, 0), 0.01 * k)
    for x in (-20, -15, -10):
        _tell_confirmed(pl, (x, 10), 1.0)
    assert pl.screen.status[1] == "early" and 1 in pl.left_out.tolist()
    assert abs(pl.map.level_soft() - 0.5) < 0.05


def test_a_genuine_early_reading_of_the_other_tissue_is_never_left_out():
    """A first reading of the other tissue looks like a spike to a one-tissue record, so it is
    not judged until the record shows both tissues, and then it is one of them."""
    pl = _adaptive_planner()
    pl.tell((0, 0), 1.0)                                # the first reading is soft, then hard ones
    for k, x in enumerate(range(5, 25, 5)):
        pl.tell((x, 0), 0.01 * k)
        assert pl.screen.status[0] == "map"
    _tell_confirmed(pl, (0, 10), 0.98)
    assert pl.screen.status[0] == "map" and pl.left_out.tolist() == []


def test_a_screened_tell_that_fails_half_way_leaves_the_planner_as_it_was():
    """The map fails while a re-probe's vote puts two readings into it: the tell raises, and the
    planner's records, pending re-probe and map are those before it, so the same tell again
    gives what a planner that never failed gives."""
    from rasec_opt.gp import GPNumericalError

    def planner():
        pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
        _ring(pl, 0.02, np.random.default_rng(5))
        pl.tell((0, 0), 0.8)                            # in between, far from every probe: re-probed
        assert pl.ask().diagnostics.get("reprobe")
        return pl
    pl, ref = planner(), planner()
    before = (list(pl.screen.status), pl.gp.n, pl.gp.y.copy(), list(pl.screen.suspect), len(pl.screen.between))
    add, calls = pl.gp.add, []

    def failing_add(*a, **k):
        calls.append(1)
        if len(calls) == 2:                             # the second of the two readings the vote uses
            raise GPNumericalError("injected")
        return add(*a, **k)
    pl.gp.add = failing_add
    with pytest.raises(GPNumericalError):
        pl.tell((0, 0), 0.81)                           # agrees: both readings would be used
    pl.gp.add = add
    assert (list(pl.screen.status), pl.gp.n, list(pl.screen.suspect), len(pl.screen.between)) == \
        (before[0], before[1], before[3], before[4])
    assert np.array_equal(pl.gp.y, before[2])
    pl.tell((0, 0), 0.81)
    ref.tell((0, 0), 0.81)
    assert pl.screen.status == ref.screen.status and np.allclose(pl.gp.y, ref.gp.y) and pl.gp.n == ref.gp.n


def test_the_band_models_are_told_which_readings_the_screen_cannot_vouch_for():
    """``StepState.doubtful``: None without a screen; with one, the readings that were in between
    when told and that no re-probe confirmed, until the record shows in-between readings genuine
    (then none)."""
    assert Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]}}, "rasec").state().doubtful is None
    pl = _cluster_planner()
    d = pl.state().doubtful
    assert d.shape == (pl.gp.n,) and not d.any()       # plain readings of two classes
    pl.tell((0, 0), 0.4)                                # in between, used as it is (no fault yet)
    assert pl.state().doubtful.tolist() == [False] * (pl.gp.n - 1) + [True]
    pl = _cluster_planner()
    pl.tell((0, -9), 7.0)                               # a fault: a spike, outvoted by its re-probe
    pl.tell(pl.ask().point_mm, 0.01)
    pl.tell((-12, 12), 0.5)                             # in between, re-probed, and the re-probe repeats it
    pl.tell(pl.ask().point_mm, 0.52)
    pl.tell((12, -12), 0.55)                            # used as it is: the record shows them genuine
    assert pl.screen.trust() == 1 and pl.gp.y[-1] == 0.55 and not pl.state().doubtful.any()


def test_a_re_probe_that_reads_a_plain_class_value_outvotes_the_in_between_value_it_does_not_repeat():
    """0.3 then 0.02 at one point agree (within agree·c, one side of the level), but a partial
    contact pressed again repeats its value within the noise: the point is hard and the 0.3 was
    wrong. Only the re-probe's value is used, the 0.3 counts as a fault, and the record shows no
    in-between reading genuine, so the next one is still doubted."""
    pl = _cluster_planner()
    pl.tell((0, -9), 7.0)                               # a fault: in-between readings are re-probed from now on
    pl.tell(pl.ask().point_mm, 0.01)
    faults = pl.screen.faults()
    pl.tell((-12, 12), 0.3)
    q = pl.ask()
    assert q.diagnostics.get("reason") == "ambiguous"
    pl.tell(q.point_mm, 0.02)
    assert pl.screen.status[-2:] == ["rejected", "map"] and pl.screen.confirmed[-1]
    assert pl.gp.y[-1] == 0.02 and 0.3 not in pl.gp.y.tolist()
    assert pl.screen.faults() == faults + 1 and pl.screen.trust() < 0
    pl.tell((12, -12), 0.55)
    assert pl.ask().diagnostics.get("reason") == "ambiguous"


def test_a_re_probe_that_repeats_an_in_between_value_keeps_both_readings():
    """The same point read 0.35 then 0.33: a partial contact repeated within the noise (an edge),
    so both readings are used; 0.35 then 0.05 does not repeat it, and only the class value is;
    without the map's readings (an unsettled level) both are used, as before."""
    from rasec_opt.screen import Screen
    Y = np.r_[np.full(8, 1.0) + 0.03 * np.sin(np.arange(8)), 0.03 * np.cos(np.arange(12))]
    sc = Screen()
    assert sc.resolve([0.35, 0.33], 0.5, 0.5, [False, True], Y) == [True, True]
    assert sc.resolve([0.35, 0.05], 0.5, 0.5, [False, True], Y) == [False, True]
    assert sc.resolve([0.05, 0.35], 0.5, 0.5, [False, True], Y) == [True, True]    # a plain re-probe is kept
    assert sc.resolve([0.35, 0.05], 0.5, 0.5, [False, False], Y) == [True, True]   # by a suspect one, nothing
    assert sc.resolve([0.35, 0.05], 0.5, 0.5, [False, True]) == [True, True]
    assert sc.resolve([0.98, 1.02], 0.5, 0.5, [False, True], Y) == [True, True]   # two class values


def test_a_vote_revisited_at_a_moved_level_keeps_an_unrepeated_in_between_value_out():
    """At an adaptive level, a rejection is judged again once the half-contrast has doubled;
    an in-between value the re-probe did not repeat stays out (readings that agree loosely are
    not put back), so the fault stands."""
    pl = Planner({"model": {"level": "adaptive", "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    rng = np.random.default_rng(4)
    for k in range(12):
        a = np.radians(30 * k)
        pl.tell((20 * np.cos(a), 20 * np.sin(a)), (1.0 if k % 2 else 0.0) + 0.03 * rng.standard_normal())
    pl.tell((0, -9), 7.0)                               # a fault: in-between readings are re-probed from now on
    pl.tell(pl.ask().point_mm, 0.01)
    pl.tell((-12, 12), 0.3)
    q = pl.ask()
    assert q.diagnostics.get("reason") == "ambiguous"
    pl.tell(q.point_mm, 0.02)
    j = len(pl.screen.status) - 2
    assert pl.screen.status[j] == "rejected" and pl.screen.vote_c[j] is not None
    faults = pl.screen.faults()
    pl.screen.vote_c[j] *= 0.2                                # as if the half-contrast had doubled since
    pl.screen._revisit()
    assert pl.screen.status[j] == "rejected" and pl.screen.faults() == faults


def test_a_re_probe_the_robot_reports_a_little_off_is_still_the_re_probe():
    """A robot told to stay reports where it is, rarely the same float twice: a tell within
    Screen.same_point_mm of the suspect's point is its re-probe, and the readings vote."""
    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    for x, v in (((0, 0), 0.02), ((8, 0), 0.97), ((-8, 0), 0.01), ((0, 8), 1.02)):
        pl.tell(x, v)
    pl.tell((0, -8), 7.5)                       # a spike
    prop = pl.ask()
    assert prop.diagnostics["reprobe"]
    pl.tell(prop.point_mm + np.array([3e-3, -2e-3]), 0.04)
    assert pl.left_out.tolist() == [4] and 7.5 not in pl.gp.y.tolist()
    assert not pl.ask().diagnostics.get("reprobe")


def test_tells_that_land_a_hair_off_give_the_same_verdicts():
    """The same episode with every tell off the proposal by 1e-10 mm (on the grid, but not the
    same float): the same stay moves, the same readings left out."""
    p = problem_from_dict(SMALL)

    def episode(jitter):
        pl = Planner(p, "lattice", seed=4)
        probe = Probe(p.phantom, 0.05, seed=9, outlier_rate=0.2, outlier_kind="mixed")
        for _ in range(25):
            q = pl.ask()
            x = q.point_mm + jitter
            pl.tell(x, probe(q.point_mm))
        return [bool(s.proposal.get("reprobe")) for s in pl.steps], pl.left_out.tolist()

    exact = episode(np.zeros(2))
    assert any(exact[0])                         # the episode has stay moves to compare
    assert episode(np.array([1e-10, -1e-10])) == exact


def test_re_probes_are_matched_where_the_stay_move_was_proposed():
    """The stay move is at the last reading of the suspect's point; a robot off by 0.3 mm each
    time is still pressing that point again after two stay moves, and the third reading decides."""
    pl = Planner({"model": {"level": 0.5, "outliers": "reprobe"}, "robot": {"start_mm": [0, 0]}}, "rasec")
    for x, v in (((0, 0), 0.02), ((8, 0), 0.97), ((-8, 0), 0.01), ((0, 8), 1.02)):
        pl.tell(x, v)
    pl.tell((0, -8), 7.5)                       # a spike
    for v in (4.0, 0.03):                       # a second spike, then a plain reading
        prop = pl.ask()
        assert prop.diagnostics["reprobe"]
        pl.tell(prop.point_mm + np.array([0.3, 0.0]), v)
    assert sorted(pl.left_out.tolist()) == [4, 5] and pl.gp.y.tolist()[-1] == 0.03
    ws = pl.problem.workspace
    assert pl.state().probed[ws.nearest_index(np.array([0.6, -8.0]))]   # off the grid, still one point


def test_neighbouring_grid_points_of_a_fine_grid_are_two_points():
    """On a 0.25 mm grid a tell at the neighbouring grid point is a new probe, not the re-probe."""
    spec = {"workspace": {"size_mm": [4, 4], "spacing_mm": 0.25}, "model": {"level": 0.5, "outliers": "reprobe"},
            "robot": {"start_mm": [0, 0]}}
    pl = Planner(spec, "rasec")
    for x, v in (((0, 0), 0.02), ((1, 0), 0.97), ((-1, 0), 0.01), ((0, 1), 1.02)):
        pl.tell(x, v)
    pl.tell((0, -1), 7.5)                       # a spike: its re-probe is due
    assert pl.ask().diagnostics["reprobe"]
    pl.tell((0.25, -1), 0.04)                   # the robot went to the neighbour instead
    assert 4 not in pl.left_out.tolist()        # the spike was not outvoted by another point's reading
