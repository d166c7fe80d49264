"""No confident advice from a degenerate model: kernel sanity at load, withheld cuts."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.special import ndtri

from rasec_opt.incision import MIN_CUT_CONFIDENCE, incision_zones, recommend
from rasec_opt.planner import Planner
from rasec_opt.problem import ProblemError, load_problem, problem_from_dict

WS = {"workspace": {"size_mm": [20, 20]}, "model": {"level": 0.5}, "robot": {"start_mm": [0, 0]}}


@pytest.mark.parametrize("kernel, params, text", [
    ("SE-OU", "sigma_f = 1e-200", "model.params.sigma_f: 1e-200 gives k(0) = sigma_f² = 0, which underflows"),
    ("SE-OU", "sigma_f = 1e200", "model.params.sigma_f: 1e+200 gives k(0) = sigma_f² = inf, which overflows"),
    ("SE", "sigma_f = 1e-80", "underflows"),
    ("SE", "l_mm = 1e-4", "model.params.l_mm: 0.0001 mm is below the sane range 0.001..500000 mm"),
    ("OU", "l_mm = 1e6", "model.params.l_mm: 1e+06 mm is above the sane range"),
    ("SE-OU", "alpha = 1e-30", r"model.params.l1_mm / sqrt\(alpha\): .* is above"),
    ("SE-OU", "alpha = 0\nbeta = 0", "model.params.alpha, beta: both 0 make a constant kernel"),
    ("TP", "R_mm = 1e-5", "model.params.R_mm"),
])
def test_degenerate_kernels_are_load_time_errors(tmp_path, kernel, params, text):
    f = tmp_path / "k.toml"
    f.write_text(f'[model]\nlevel = 0.5\nkernel = "{kernel}"\n[model.params]\n{params}\n')
    with pytest.raises(ProblemError) as e:
        load_problem(f)
    msg = str(e.value)
    assert (text in msg or re.search(text, msg)), msg
    assert msg.startswith(str(f)) and "\n" not in msg


def test_sane_kernels_still_load():
    for name in ("paper_two_rings", "phantom_a", "random_rings"):
        load_problem(name)
    problem_from_dict({**WS, "model": {"level": 0.5, "kernel": "SE", "params": {"l_mm": 0.01, "sigma_f": 1e-70}}})


def test_no_probes_no_cut():
    inc = Planner(WS, "grid_exact").estimate().incision
    assert inc.best is None and inc.reason == "no probes yet"
    assert inc.to_dict()["recommended"] is None and inc.to_dict()["reason"] == "no probes yet"


@pytest.mark.parametrize("level", [0.5, "adaptive"])
def test_no_soft_probe_no_cut(level):
    pl = Planner({**WS, "model": {"level": level, "prior_mean": 0.9}}, "grid_exact")
    for _ in range(6):
        p = pl.ask()
        pl.tell(p.point_mm, 0.2)          # every probe hard (and all alike)
    inc = pl.estimate().incision
    assert inc.zones                      # the prior still paints a soft zone far away ...
    assert inc.best is None and inc.reason.startswith("no probe read soft")   # ... but no cut there


def test_one_soft_probe_and_a_sure_map_gives_a_cut():
    pl = Planner(WS, "grid_exact")
    for x in np.arange(-6.0, 7.0, 2.0):
        for y in np.arange(-6.0, 7.0, 2.0):
            pl.tell((x, y), 1.0 if abs(y) <= 2 and abs(x) <= 4 else 0.0)
    inc = pl.estimate().incision
    assert inc.best is not None and inc.best.cut_confidence > MIN_CUT_CONFIDENCE and inc.reason is None


@pytest.mark.parametrize("p_in, recommended", [(0.55, False), (MIN_CUT_CONFIDENCE, False), (0.61, True), (0.99, True)])
def test_cut_withheld_at_or_below_the_threshold(p_in, recommended):
    ax = (np.arange(-10.0, 11.0), np.arange(-10.0, 11.0))
    m = np.zeros((21, 21), bool)
    m[8:13, 4:17] = True
    sd = 0.2
    mu = np.where(m, 0.5 + sd * ndtri(p_in), 0.0)
    inc = recommend(incision_zones(m, mu, np.full(m.shape, sd), 0.5, ax), n_probes=5, n_soft=3)
    assert (inc.best is not None) == recommended
    if not recommended:
        assert inc.reason.startswith("P(soft) at the best cut is") and inc.zones
