"""Region models: the protocol, the F1-optimal mask, the models and the evidence-weighted map."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rasec_opt.regions import ProbeSet, RegionData, RegionModel, f1_mask, fit_region, label_evidence
from rasec_opt.regions.background_gp import BackgroundGP
from rasec_opt.regions.band_model import BandModel
from rasec_opt.regions.evidence import EvidenceMap, default_models
from rasec_opt.regions.gp_level import GPLevelSet, level_probability

g = np.arange(-12.0, 12.5, 1.0)
GRID = np.array([(x, y) for y in g for x in g])
SHAPE = (len(g), len(g))


def _data(X, y, level=0.5):
    from rasec_opt.gp import GridGP
    from rasec_opt.kernels import SE

    gp = GridGP(SE(l_mm=3.0), GRID, noise_std=1e-2, prior_mean=level)
    gp.reset_data(X, y)
    return RegionData(GRID, SHAPE, 1.0, ProbeSet(np.asarray(X, float), np.asarray(y, float)), level, gp.mean,
                      gp.std, kernel=SE(l_mm=3.0), noise_std=1e-2)


def _disc_readings(r=6.0, step=3.0):
    X = np.array([(x, y) for x in np.arange(-12, 12.1, step) for y in np.arange(-12, 12.1, step)])
    y = (np.hypot(X[:, 0], X[:, 1]) <= r).astype(float)
    return X, y


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=12))
def test_f1_mask_is_the_best_top_k(p):
    P = np.array(p)
    mask, f1 = f1_mask(P)
    tot = P.sum()
    best = 0.0
    for k in range(1, len(P) + 1):
        top = np.sort(P)[::-1][:k]
        best = max(best, 2 * top.sum() / (k + tot) if tot > 0 else 0.0)
    assert f1 == pytest.approx(best, abs=1e-12)
    if tot > 0:
        assert P[mask].min() >= P[~mask].max(initial=-1.0) - 1e-12


def test_f1_mask_is_not_simply_half():
    """Many points at P = 0.4: including them raises the expected F1, so the mask takes them."""
    P = np.r_[np.full(5, 0.9), np.full(20, 0.4), np.zeros(75)]
    mask, _ = f1_mask(P)
    assert mask[:25].all() and not mask[25:].any()


def test_every_model_follows_the_protocol_and_maps_a_disc():
    X, y = _disc_readings()
    d = _data(X, y)
    truth = np.hypot(GRID[:, 0], GRID[:, 1]) <= 6.0
    for m in (GPLevelSet(), BackgroundGP(), *default_models()):
        assert isinstance(m, RegionModel)
        f = fit_region(m, d)
        assert f.p_inside.shape == (len(GRID),) and ((f.p_inside >= 0) & (f.p_inside <= 1)).all()
        assert f.mask.dtype == bool and f.open.shape == (len(GRID),) and (f.open >= 0).all()
    lg = fit_region(BackgroundGP(), d).mask
    f1 = 2 * (lg & truth).sum() / (lg.sum() + truth.sum())
    assert f1 > 0.85


def test_band_model_maps_a_band_as_a_band():
    X = np.array([(x, y) for x in np.arange(-12, 12.1, 3.0) for y in np.arange(-12, 12.1, 3.0)])
    y = ((np.abs(X[:, 1]) <= 3.5) & (np.abs(X[:, 0]) <= 11)).astype(float)
    d = _data(X, y)
    P = BandModel(posterior=True, complete=True).probability(d)
    assert P[np.flatnonzero((GRID == [0.0, 0.0]).all(1))[0]] > 0.95
    assert P[np.flatnonzero((GRID == [0.0, 9.0]).all(1))[0]] < 0.05


def test_label_evidence_prefers_the_model_that_predicts_the_labels():
    X, y = _disc_readings()
    d = _data(X, y)

    @dataclass(frozen=True)
    class Const:
        p: float
        name: str = "const"

        def probability(self, data):
            return np.full(len(data.grid), self.p)

    good = label_evidence(BackgroundGP(), d)
    assert good > label_evidence(Const(0.5), d) > label_evidence(Const(0.99), d)


@dataclass(frozen=True)
class _Fixed:
    name: str
    p: float
    ev: float

    def probability(self, data):
        return np.full(len(data.grid), self.p)

    def evidence(self, data):
        return self.ev


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_model_whose_evidence_is_not_finite_is_dropped_with_a_reason(bad):
    X, y = _disc_readings()
    d = _data(X, y)
    fit = EvidenceMap((_Fixed("a", 0.2, -10.0), _Fixed("b", 0.9, bad), _Fixed("c", 0.6, -10.0))).fit(d)
    assert set(fit.weights) == {"a", "c"} and "b" in fit.dropped and "not finite" in fit.dropped["b"]
    assert sum(fit.weights.values()) == pytest.approx(1.0)
    np.testing.assert_allclose(fit.p_inside, 0.4)


def test_weights_follow_the_evidence_and_the_temperature():
    X, y = _disc_readings()
    d = _data(X, y)
    ms = (_Fixed("a", 0.0, -10.0), _Fixed("b", 1.0, -10.0 + math.log(3.0)))
    f = EvidenceMap(ms, temperature=1.0).fit(d)
    assert f.weights["b"] == pytest.approx(0.75) and f.winner == "b"
    np.testing.assert_allclose(f.p_inside, 0.75)
    hot = EvidenceMap(ms, temperature=1e6).fit(d)
    assert hot.weights["b"] == pytest.approx(0.5, abs=1e-5)
    with pytest.raises(ValueError, match="temperature"):
        EvidenceMap(ms, temperature=0.0)


def test_when_every_model_is_dropped_the_map_says_so():
    X, y = _disc_readings()
    d = _data(X, y)
    f = EvidenceMap((_Fixed("a", 0.3, math.nan),)).fit(d)
    assert f.weights == {} and "a" in f.dropped
    assert f.p_inside.shape == (len(GRID),)


def test_the_evidence_map_on_real_models_has_finite_evidence_and_weights():
    X, y = _disc_readings()
    f = EvidenceMap(folds=5).fit(_data(X, y))
    assert set(f.weights) == {"bands", "background gp"} and not f.dropped
    assert all(math.isfinite(v) for v in f.evidence.values())
    assert sum(f.weights.values()) == pytest.approx(1.0)


def test_region_data_of_a_planner_step():
    from rasec_opt import Planner, load_problem

    two_rings = load_problem("paper_two_rings")
    rows = np.array([(-8, 4, 1.0), (0, 4, 1.0), (8, -8, 0.0), (-8, -8, 0.0)], dtype=float)
    q = Planner.from_readings(two_rings, rows, solver="route")
    s = q.state()
    d = RegionData.from_state(s)
    assert d.gp.n == 4 and d.mu is s.mu and d.shape == tuple(s.shape)
    w = d.without(np.array([True, False, False, False]))
    assert w.gp.n == 3 and not np.allclose(w.mu, d.mu)
    from rasec_opt.regions.evidence import evidence_estimate

    f = evidence_estimate(s)
    assert f.p_inside.shape == (len(s.grid),) and f.mask.dtype == bool and f.winner in f.weights


def test_route_map_records_the_models_its_evidence_map_dropped():
    from rasec_opt.solvers.route_region import RouteMap

    X, y = _disc_readings()
    d = _data(X, y)
    rm = RouteMap("evidence", BandModel())
    rm.model = EvidenceMap((_Fixed("a", 0.2, -10.0), _Fixed("b", 0.9, math.nan)))
    rm.every = rm.horizon = 1
    P, _ = rm.fit(d)
    assert set(rm.weights) == {"a"} and "not finite" in rm.dropped["b"]
    np.testing.assert_allclose(P, 0.2)


def test_a_refit_continued_from_fewer_readings_is_the_fresh_refit():
    from rasec_opt.gp import GridGP
    from rasec_opt.regions import base

    X, y = _disc_readings(step=4.0)
    d = _data(X, y)
    base._REFITS.clear()
    folds = [np.arange(len(y)) % 5 == f for f in range(5)]
    for m in (10, len(y) // 2, len(y)):  # the folds of a growing prefix, as the evidence refits them
        dm = replace(d, gp=ProbeSet(X[:m], y[:m]))
        for drop in folds:
            w = dm.without(drop[:m])
            g = GridGP(d.kernel, GRID, noise_std=d.noise_std, prior_mean=d.level)
            g.reset_data(X[:m][~drop[:m]], y[:m][~drop[:m]])
            assert np.array_equal(w.mu, g.mean) and np.array_equal(w.sigma, g.std)
    assert 0 < len(base._REFITS) <= base._REFITS_MAX


@dataclass(frozen=True)
class _Failing:
    name: str = "broken"

    def probability(self, data):
        raise np.linalg.LinAlgError("matrix is not positive definite")

    def evidence(self, data):
        raise np.linalg.LinAlgError("matrix is not positive definite")


def test_a_fit_that_fails_in_the_reused_evidence_is_dropped_with_its_error():
    X, y = _disc_readings()
    d = _data(X, y)
    m = EvidenceMap((_Fixed("a", 0.2, -10.0), _Failing()))
    failures: dict[str, str] = {}
    ev = m.evidence_of(d, failures)
    assert math.isnan(ev["broken"]) and "LinAlgError" in failures["broken"]
    fit = m.fit(d, evidence=ev, failures=failures)
    assert fit.weights == {"a": 1.0}
    assert fit.dropped["broken"].startswith("fit failed: LinAlgError: matrix is not positive definite")


def test_when_every_model_fails_the_map_falls_back_to_the_planners_gp():
    X, y = _disc_readings()
    d = _data(X, y)
    fit = EvidenceMap((_Failing(),)).fit(d)
    assert fit.weights == {} and "broken" in fit.dropped
    assert np.isfinite(fit.p_inside).all()
    np.testing.assert_allclose(fit.p_inside, level_probability(d.mu, d.sigma, d.level))
