"""Hostile reading sequences through every region-model solver's whole loop.

Whatever a sensor returns — all in-between values, coin flips between the
classes, wild values, a flat record, flipped readings — the ask/tell loop and
the map must go on: every ask gives a probe inside the patch, the estimate is
finite, and the region mask has the grid's shape. With the outlier screen on
and off, with a fixed and an adaptive level.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from rasec_opt import Planner
from rasec_opt.problem import load_problem

EXAMPLES = int(os.environ.get("RASEC_FUZZ_EXAMPLES", "60")) // 6
HOSTILE = settings(max_examples=max(EXAMPLES, 4), deadline=None, derandomize=True,
                   suppress_health_check=[HealthCheck.too_slow])
PROBES = 60

patterns = st.sampled_from(["uniform", "wild", "coin", "flat", "flip", "clean"])


def _reading(pattern: str, s: float, rng: np.random.Generator) -> float:
    if pattern == "uniform":
        return float(rng.uniform(0.0, 1.0))
    if pattern == "wild":
        return float(rng.uniform(-1.0, 2.0)) if rng.random() < 0.3 else s + float(rng.normal(0, 0.05))
    if pattern == "coin":
        return float(rng.integers(0, 2))
    if pattern == "flat":
        return 0.5 + float(rng.normal(0, 0.05))
    if pattern == "flip":
        return (1.0 - s if rng.random() < 0.2 else s) + float(rng.normal(0, 0.05))
    return s + float(rng.normal(0, 0.05))


@pytest.mark.parametrize("solver", ["route", "lattice", "bands"])
@HOSTILE
@given(pattern=patterns, layout=st.integers(0, 10_000), outliers=st.sampled_from(["off", "reprobe"]),
       level=st.sampled_from(["fixed", "adaptive"]))
@example(pattern="uniform", layout=3, outliers="reprobe", level="adaptive")  # route's map once raised on these
@example(pattern="flat", layout=9, outliers="reprobe", level="fixed")
def test_any_readings_keep_the_loop_and_the_map_going(solver, pattern, layout, outliers, level):
    p = load_problem("random_rings").with_layout(layout).with_overrides(outliers=outliers, level=level)
    rng = np.random.default_rng(layout)
    planner = Planner(p, solver, seed=layout)
    for _ in range(PROBES):
        x = np.asarray(planner.ask().point_mm, dtype=float)
        assert p.workspace.contains(x, tol_mm=1e-6)[0]
        planner.tell(x, _reading(pattern, float(p.truth_mask[p.workspace.nearest_index(x)]), rng))
    est = planner.estimate()
    assert np.isfinite(est.mu).all() and (est.sigma >= 0).all()
    assert planner.region_mask().shape == p.truth_mask.shape
