"""A robot loop that does not follow the advice: limits hold from where the probe is, and a
session saved and resumed every few probes is the uninterrupted one.

The loop re-asks, lands off the proposal (a little, or anywhere in the patch), reads
outliers that the screen re-probes, and its session is closed and loaded again every
``k`` probes. Every proposal must keep M, N and what is left of the budgets from the
point last told, a re-ask must propose the same probe (so a robot whose reading was
refused and that tries the proposal again moves no further than its landing error), and
the resumed run must tell, map and propose exactly what the uninterrupted one does.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt.planner import Planner
from rasec_opt.problem import problem_from_dict
from rasec_opt.robots import rotation_deg
from rasec_opt.solvers import make_solver, solver_names

CONSTRAINED = [n for n in solver_names() if make_solver(n).constrained and n != "casadi_joint"]  # IPOPT: slow
OPTIONS = {"multistep": {"horizon": 2, "max_nodes": 2000, "time_limit_ms": None}}
KINDS = ["uniform", "zero", "stuck", "spike", "mixed"]


def _problem(c):
    sx, sy = c["size"]
    inside, outside = (0.0, 1.0) if c["low"] else (1.0, 0.0)
    limits = {"max_step_mm": c["M"], "max_base_rotation_deg": c["N"]}
    if c["travel"] is not None:
        limits["total_travel_mm"] = c["travel"]
    if c["rotation"] is not None:
        limits["total_base_rotation_deg"] = c["rotation"]
    start = [-sx / 2, -sy / 2] if c["start"] is None else [c["start"][0] * sx, c["start"][1] * sy]
    return problem_from_dict({
        "workspace": {"size_mm": [sx, sy], "spacing_mm": 1.0},
        "phantom": {"regions": [{"shape": "rect", "center_mm": [0, 0], "size_mm": [sx / 2, sy / 2], "angle_deg": 0}],
                    "softness_inside": inside, "softness_outside": outside, "noise_std": 0.05,
                    "outlier_rate": c["rate"], "outlier_kind": c["kind"]},
        "model": {"level": c["level"], "soft_when": "low" if c["low"] else "high", "outliers": c["outliers"],
                  "kernel": "SE", "params": {"l_mm": 1.5}},
        "robot": {"model": "planar", "start_mm": start, "base_mm": [0.0, c["base_y"]]},
        "constraints": limits,
    }, source="<loop>")


def _loop(name, c, path=None):
    """Run the loop; resume from ``path`` every ``c['k']`` probes when given. Returns the record."""
    p = _problem(c)
    pl = Planner(p, name, seed=c["seed"], state_path=path, solver_options=OPTIONS.get(name))
    probe = p.phantom.probe(seed=c["seed"] + 1, grid_lookup=(p.workspace, p.grid_softness))
    rng = np.random.default_rng(c["seed"])
    half = np.asarray(p.workspace.size_mm) / 2
    told = []
    for t in range(c["steps"]):
        if path is not None and t and t % c["k"] == 0:
            pl.close()
            pl = Planner.load(path)
        first = None
        for _ in range(1 + int(rng.random() < 0.2)):              # re-asks now and then
            here, base, spent_d, spent_r = pl.position_mm, pl._base, pl.travel_mm, pl.rotation_deg
            prop = pl.ask()
            x = np.asarray(prop.point_mm, dtype=float)
            first = x if first is None else first
            assert np.array_equal(x, first)                        # a re-ask proposes the same probe
            b = base if np.array_equal(x, here) else float(p.robot.base_angle_deg(x[None, :])[0])
            d, r = float(np.hypot(*(x - here))), float(rotation_deg(base, b))
            assert not pl.limits.broken(d, r, spent_d, spent_r), (t, d, r, prop.fallback)
            assert prop.fallback != "guard" and prop.feasible
        u, off, anywhere = rng.random(), rng.uniform(-0.4, 0.4, 2), rng.uniform(-half, half)
        if u < c["dev"] / 2:                                       # lands a little off
            x = np.clip(x + off, -half, half)
        elif u < c["dev"]:                                         # or goes elsewhere
            x = anywhere
        pl.tell(x, probe(x))
        told.append(x.tolist())
    record = (told, pl.probes.tolist(), pl.gp.y.tolist(), pl.left_out.tolist(), pl.ask().point_mm.tolist())
    pl.close()
    return record


loops = st.fixed_dictionaries({
    "size": st.tuples(st.integers(3, 9), st.integers(2, 7)).map(lambda s: (float(s[0]), float(s[1]))),
    "M": st.sampled_from([1.0, 1.0 + 1e-7, 2 ** 0.5, 2.5]),
    "N": st.sampled_from([1e-6, 0.5, 5.0, 90.0]),
    "travel": st.one_of(st.none(), st.sampled_from([1.0, 3.3, 12.0])),
    "rotation": st.one_of(st.none(), st.sampled_from([0.5, 4.0, 25.0])),
    "start": st.one_of(st.none(), st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))),   # None: a corner
    "base_y": st.sampled_from([-50.0, -6.0]),
    "rate": st.sampled_from([0.0, 0.3, 0.5]),
    "kind": st.sampled_from(KINDS),
    "outliers": st.sampled_from(["reprobe", "off"]),
    "low": st.booleans(),
    "level": st.sampled_from([0.5, "adaptive"]),
    "dev": st.sampled_from([0.0, 0.4]),
    "seed": st.integers(0, 1000),
    "steps": st.integers(6, 10),
    "k": st.integers(1, 4),
})


@pytest.mark.parametrize("name", CONSTRAINED)
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(c=loops)
def test_a_loop_off_the_advice_keeps_the_limits_and_resumes_as_the_uninterrupted_one(tmp_path_factory, name, c):
    live = _loop(name, c)
    resumed = _loop(name, c, tmp_path_factory.mktemp("loop") / "s.json")
    assert resumed == live
