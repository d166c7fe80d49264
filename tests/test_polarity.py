"""Sensor polarity: a hardness sensor (soft reads low) plans exactly like a softness sensor."""

import numpy as np
import pytest

from rasec_opt import Planner, prf1, solver_names
from rasec_opt.problem import ProblemError, problem_from_dict

BASE = {
    "workspace": {"size_mm": [20, 20], "spacing_mm": 1.0},
    "model": {"level": "adaptive"},
    "robot": {"start_mm": [-7, -7]},
    "phantom": {"regions": [{"shape": "rect", "center_mm": [2, 0], "size_mm": [12, 6], "angle_deg": 10}]},
}
PROBES = 8


def _run(solver: str, soft_when: str, readings, seed: int = 0, phantom_readings: bool = True,
         outliers: str = "off", spikes: dict[int, float] | None = None):
    d = {**BASE, "model": {**BASE["model"], "soft_when": soft_when, "outliers": outliers}}
    if phantom_readings:
        d["phantom"] = {**BASE["phantom"], "softness_inside": readings(1.0), "softness_outside": readings(0.0)}
    p = problem_from_dict(d)
    planner = Planner(p, solver, seed=seed)
    S01 = p.truth_mask.astype(float) if not phantom_readings else (
        (p.grid_softness - readings(0.0)) / (readings(1.0) - readings(0.0)))
    noise = np.random.default_rng(5).normal(0, 0.05, PROBES)
    for t in range(PROBES):
        x = planner.ask().point_mm
        i = p.workspace.nearest_index(x)
        planner.tell(x, readings((spikes or {}).get(t, S01[i] + noise[t])))
    return planner, p


@pytest.mark.parametrize("solver", solver_names())
def test_hardness_readings_give_the_same_probes_and_f1(solver):
    a, b = 40.0, 25.0
    hi, p = _run(solver, "high", lambda s: a + b * s)
    lo, _ = _run(solver, "low", lambda s: a - b * s)
    # grid solvers agree exactly; continuous ones (casadi_joint) to their solver tolerance
    np.testing.assert_allclose(hi.probes[:, :2], lo.probes[:, :2], rtol=0, atol=1e-6)
    assert np.array_equal(hi.region_mask(), lo.region_mask())
    f_hi = prf1(hi.region_mask(), p.truth_mask)[2]
    f_lo = prf1(lo.region_mask(), p.truth_mask)[2]
    assert f_hi == f_lo
    # what the user sees is in the sensor's units: a hardness map, its own level
    e_hi, e_lo = hi.estimate(), lo.estimate()
    np.testing.assert_allclose(e_lo.mu - a, -(e_hi.mu - a), atol=1e-8)
    np.testing.assert_allclose(e_lo.level - a, -(e_hi.level - a), atol=1e-9)
    assert e_lo.soft_when == "low" and np.array_equal(e_lo.mask, e_hi.mask)


@pytest.mark.parametrize("solver", ["lattice", "rasec", "route"])
def test_the_outlier_screen_respects_polarity(solver):
    """The screen judges readings in softness orientation: a hardness sensor's wrong readings
    (a spike either way, an in-between value) are screened exactly like a softness sensor's."""
    a, b = 40.0, 25.0
    spikes = {3: 4.0, 5: -3.0, 7: 0.5}
    kw = {"outliers": "reprobe", "spikes": spikes}
    hi, _ = _run(solver, "high", lambda s: a + b * s, **kw)
    lo, _ = _run(solver, "low", lambda s: a - b * s, **kw)
    xy = hi.probes[:, :2]
    assert len(hi.left_out) or (np.abs(np.diff(xy, axis=0)).sum(axis=1) == 0).any()  # the screen acted
    np.testing.assert_array_equal(hi.probes[:, :2], lo.probes[:, :2])
    assert hi.left_out.tolist() == lo.left_out.tolist()
    assert np.array_equal(hi.region_mask(), lo.region_mask())


def test_wrong_polarity_loses_the_region():
    """The failure this guards against: hardness readings taken as softness."""
    hi, p = _run("grid_exact", "high", lambda s: 40 - 25 * s, phantom_readings=False)
    lo, _ = _run("grid_exact", "low", lambda s: 40 - 25 * s)
    f_wrong = prf1(hi.region_mask(), p.truth_mask)[2]
    f_right = prf1(lo.region_mask(), p.truth_mask)[2]
    assert f_right > f_wrong + 0.3


def test_polarity_round_trips_and_is_checked(tmp_path):
    d = {**BASE, "model": {"level": 30.0, "soft_when": "low", "prior_mean": 35.0},
         "phantom": {**BASE["phantom"], "softness_inside": 15.0, "softness_outside": 40.0}}
    p = problem_from_dict(d)
    planner = Planner(p, "rasec", state_path=tmp_path / "s.json")
    planner.tell(planner.ask().point_mm, 40.0)
    assert planner.level() == 30.0 and planner.prior_mean == 35.0
    again = Planner.load(tmp_path / "s.json", state_path=None)  # a read-only copy: the first planner holds the file
    assert again.soft_when == "low" and again.probes.tolist() == planner.probes.tolist()
    with pytest.raises(ProblemError, match="soft_when"):
        problem_from_dict({**BASE, "model": {"soft_when": "soft"}})
    with pytest.raises(ProblemError, match="softness_inside"):  # soft must read low
        problem_from_dict({**d, "model": {"soft_when": "high"}})
    with pytest.raises(Exception, match="soft_when"):
        Planner(BASE | {"phantom": BASE["phantom"]}, soft_when="sideways")
