"""``route`` holds a region model chosen by one option and maps with it, through the protocol only."""

import numpy as np
import pytest

from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem
from rasec_opt.regions.background_gp import BackgroundGP
from rasec_opt.regions.base import RegionData, f1_mask
from rasec_opt.regions.registry import region_model, region_model_names
from rasec_opt.solvers import SolverError, make_solver
from rasec_opt.solvers.route import _vouched
from rasec_opt.solvers.route_region import RouteMap

LIMITS = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0, "total_travel_mm": 160.0,
          "total_base_rotation_deg": 70.0, "n_probes": 16}


@pytest.fixture(scope="module")
def disc():
    return load_problem("random_shapes").with_layout(1002).with_overrides(**LIMITS)


@pytest.mark.parametrize("name", region_model_names())
def test_route_with_each_region_model_keeps_the_limits_and_maps_with_that_model(disc, name):
    r = run_episode(disc, "route", seed=1, n_probes=16, record_every_step=False,
                    solver_options={"region_model": name, "open_weight": 1.0, "open_every": 3})
    assert r.violations["any"] == 0
    assert not any(d.get("fallback") == "guard" for d in r.diagnostics)
    assert "pin" in [d.get("phase") for d in r.diagnostics]   # the pinning read the model's open field
    assert r.final["travel_mm"] <= LIMITS["total_travel_mm"] + 1e-9
    assert r.final["rotation_deg"] <= LIMITS["total_base_rotation_deg"] + 1e-9
    route = r.planner.solver
    s = _vouched(r.planner.state())
    want = route.model.region(s) if name == "bands" else RouteMap(name, route.model, horizon=route.map.horizon).mask(s)
    assert r.estimate.source == "solver"
    np.testing.assert_array_equal(r.estimate.mask, want)
    if name != "bands":   # the mask is the model's own F1-optimal mask of its P
        P = region_model(name, route.model).probability(RegionData.from_state(s)) if name != "evidence" else None
        if P is not None:
            np.testing.assert_array_equal(want, f1_mask(P)[0])


def test_an_unknown_region_model_is_refused_by_name():
    with pytest.raises(SolverError, match="region_model"):
        make_solver("route", region_model="discs")
    with pytest.raises(ValueError, match="expected one of"):
        region_model("discs", None)


def test_the_evidence_map_is_a_function_of_the_readings_not_of_when_it_was_asked(disc):
    """The evidence is re-computed every ``every`` readings: a map asked at every step and one
    asked only at the end agree, and the evidence uses the first every·⌊n/every⌋ readings."""
    r = run_episode(disc, "route", seed=2, n_probes=13, record_every_step=False)
    route = r.planner.solver
    s = _vouched(r.planner.state())
    data = RegionData.from_state(s)
    late = RouteMap("evidence", route.model, every=5, horizon=60)
    assert late.evidence_count(13) == 10 and late.evidence_count(60) == 60
    early = RouteMap("evidence", route.model, every=5, horizon=60)
    for m in (5, 9, 12):
        early.fit(data.without(np.arange(data.gp.n) >= m))
    np.testing.assert_array_equal(early.mask(data), late.mask(data))
    np.testing.assert_array_equal(early.fit(data)[0], late.fit(data)[0])


def test_p_at_some_points_is_the_full_maps_there(disc):
    """``probability_at`` (what the evidence's held-out readings ask) equals the full map's P there."""
    r = run_episode(disc, "route", seed=0, n_probes=14, record_every_step=False)
    data = RegionData.from_state(r.planner.state())
    idx = np.array([data.nearest_index(x) for x in data.X[::2]])
    for m in (r.planner.solver.model, BackgroundGP(mean_shares=(0.0, -1.0))):
        np.testing.assert_allclose(m.probability_at(data, idx), m.probability(data)[idx], atol=1e-12)


def test_the_band_model_alone_leaves_the_edge_pinning_values_as_they_are(disc):
    """With ``region_model = "bands"`` the open field's weight is 0: the pinning values are the
    edge pinning's (scaled to [0, 1]); with the background GP alone, only the open field counts."""
    r = run_episode(disc, "route", seed=0, n_probes=12, record_every_step=False)
    s = _vouched(r.planner.state())
    value = np.linspace(0.0, 3.0, len(s.grid))
    band = RouteMap("bands", r.planner.solver.model)
    np.testing.assert_allclose(band.pin_values(s, value, 1.0, every=4), value / 3.0)
    bg = RouteMap("background", r.planner.solver.model)
    H = bg.open_now(s, every=4)
    np.testing.assert_allclose(bg.pin_values(s, value, 2.0, every=4), 2.0 * H * H)
    fresh = bg.open(s)
    n = len(s.gp.X)
    assert H.shape == fresh.shape and np.all(H <= 1.0 + 1e-12)
    if n % 4 == 0:
        np.testing.assert_allclose(H, fresh)


def test_the_gate_and_the_damping_near_every_probe(disc):
    """``gate = (a, s)``: the open field counts as far as the other models' weight exceeds a
    (the background GP alone: weight 1, so w = 1 at any a < 1), and is damped to 0 at every
    probe and by 1 - exp(-d^2 / 2 s^2) near it."""
    r = run_episode(disc, "route", seed=0, n_probes=12, record_every_step=False)
    s = _vouched(r.planner.state())
    value = np.linspace(0.0, 3.0, len(s.grid))
    bg = RouteMap("background", r.planner.solver.model)
    H = bg.open_now(s, every=4)
    np.testing.assert_allclose(bg.pin_values(s, value, 2.0, 4, (0.5, 0.0)), 2.0 * H * H)
    damped = bg.pin_values(s, value, 1.0, 4, (0.5, 5.0))
    d2 = ((s.grid[:, None, :] - s.gp.X[None, :, :]) ** 2).sum(-1).min(1)
    np.testing.assert_allclose(damped, (H * (1.0 - np.exp(-0.5 * d2 / 25.0))) ** 2)
    at = np.argmin(((s.grid[:, None, :] - s.gp.X[None, :, :]) ** 2).sum(-1), axis=0)
    assert np.all(damped[at] <= 1e-2) and damped.max() > 0.1
    band = RouteMap("bands", r.planner.solver.model)
    np.testing.assert_allclose(band.pin_values(s, value, 1.0, 4, (0.5, 5.0)), value / 3.0)


def test_with_a_noisy_sensor_a_reading_near_the_level_scores_as_either_label(disc):
    """The evidence scores labels by the odds the noise-free reading is soft only when the
    readings' noise (the GP's) is at least 2 % of the contrast: clean readings keep their own
    labels, so the clean evidence is as before."""
    from dataclasses import replace

    from rasec_opt.regions.base import label_odds

    r = run_episode(disc, "route", seed=0, n_probes=14, record_every_step=False)
    data = RegionData.from_state(r.planner.state())
    assert label_odds(data) is None
    noisy = replace(data, noise_std=0.1)
    q = label_odds(noisy)
    soft = data.y >= data.level
    assert q is not None and np.all(q[soft] >= 0.5) and np.all(q[~soft] < 0.5)
    from scipy.special import ndtr

    np.testing.assert_allclose(q, ndtr((data.y - data.level) / 0.1))


def _rect_mask(grid, angle_deg, length_mm=24.0, width_mm=6.0, centre=(0.0, 0.0)):
    t = np.deg2rad(angle_deg)
    d = grid - np.asarray(centre)
    u = np.cos(t) * d[:, 0] + np.sin(t) * d[:, 1]
    v = -np.sin(t) * d[:, 0] + np.cos(t) * d[:, 1]
    return (np.abs(u) <= length_mm / 2) & (np.abs(v) <= width_mm / 2)


@pytest.mark.parametrize("angle_deg, weight, size, steep", [
    (70.0, 0.2, (24.0, 6.0), True), (-60.0, 0.2, (24.0, 6.0), True), (10.0, 0.2, (24.0, 6.0), False),
    (-24.0, 0.2, (24.0, 6.0), False),            # within the family's 20° and the margin
    (70.0, 0.8, (24.0, 6.0), False),             # the map weighs the models other than bands most
    (70.0, 0.2, (14.0, 14.0), False),            # not elongated
    (70.0, 0.2, (10.0, 3.0), False),             # too small to tell an axis
])
def test_steep_band_is_an_elongated_mapped_region_beyond_the_familys_angles(disc, angle_deg, weight, size, steep):
    m = RouteMap("evidence", make_solver("route").model)
    s = RegionData.from_state(run_episode(disc, "route", seed=1, n_probes=3, record_every_step=False).planner.state())
    mask = _rect_mask(s.grid, angle_deg, *size)
    m.fit = lambda _s: (mask.astype(float), mask)
    m.shape_weight = lambda: weight
    assert m.steep_band(s, 20.0) is steep


@pytest.mark.parametrize("layout, widened", [(1022, True)])
def test_route_explores_at_any_angle_only_where_the_map_holds_a_band_beyond_its_angles(layout, widened):
    """A tuning layout with a band tilted far beyond ±20°: after the tour the map shows it, and
    route's exploration turns to bands at any angle (off: never); the two rings: never."""
    lim = {**LIMITS, "n_probes": 60, "total_travel_mm": 425.0, "total_base_rotation_deg": 185.0}
    p = load_problem("random_shapes").with_layout(layout).with_overrides(**lim)
    for on in (True, False):
        r = run_episode(p, "route", seed=layout, record_every_step=False, solver_options={"explore_any_angle": on})
        assert r.violations["any"] == 0
        assert (r.planner.solver._wide is not None) == (on and widened)
    rings = load_problem("paper_two_rings").with_overrides(**{**lim, "total_travel_mm": 398.0})
    r = run_episode(rings, "route", seed=0, record_every_step=False)
    assert r.planner.solver._wide is None and r.violations["any"] == 0


def test_steep_band_on_a_coarse_grid_needs_cells_enough_for_an_axis():
    """At 8 mm spacing one or two cells pass the area floor but tell no axis: no answer from
    NaN comparisons, no numpy warnings on the user's stderr, and a two-cell column is no band."""
    import warnings

    from rasec_opt.regions.base import ProbeSet

    ax = np.arange(-40.0, 41.0, 8.0)
    grid = np.array([(a, b) for b in ax for a in ax])
    d = RegionData(grid, (len(ax), len(ax)), 8.0, ProbeSet(np.zeros((1, 2)), np.ones(1)), 0.5,
                   np.zeros(len(grid)), np.ones(len(grid)))
    m = RouteMap("evidence", make_solver("route").model)
    m.shape_weight = lambda: 0.2
    for cells in ([60], [60, 71]):
        mask = np.zeros(len(grid), bool)
        mask[cells] = True
        m.fit = lambda _s, mask=mask: (mask.astype(float), mask)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert m.steep_band(d, 20.0) is False
