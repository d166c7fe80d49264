"""Hypothesis fuzzing of the two doors a user's data comes in by.

Problem descriptions (random dicts, and valid problem files mutated) must give
a :class:`Problem` or a :class:`ProblemError` — never another exception. Tell
sequences (random valid and invalid points and values) must accept the valid
ones, reject the invalid ones with :class:`PlannerError`, and keep the
planner's state consistent.
"""

from __future__ import annotations

import copy
import json
import math
import os
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt import Planner, PlannerError, Problem, ProblemError, problem_from_dict
from rasec_opt.planner import MAX_ABS_VALUE
from rasec_opt.problem import _SECTIONS, _TOP, problem_paths

FUZZ = settings(max_examples=int(os.environ.get("RASEC_FUZZ_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.too_slow])

KEYS = sorted(_TOP | set().union(*_SECTIONS.values()) | {"shape", "center_mm", "size_mm", "vertices_mm",
                                                          "angle_deg", "count", "seed", "l1_mm", "sigma_f"})
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.sampled_from(["SE", "OU", "TP", "SE-OU", "planar", "ur5", "level", "fixed", "adaptive",
                     "random", "rect", "polygon"]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=5), inner, max_size=4)),
    max_leaves=8,
)
random_dicts = st.dictionaries(st.sampled_from(sorted(_TOP)) | st.text(max_size=5), values, max_size=6)


def _valid_dicts() -> list[dict]:
    return [tomllib.loads(p.read_text()) for p in problem_paths()]


def _paths(d, prefix=()):
    """Every (path) to a value in a nested dict/list."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


@st.composite
def mutated_dicts(draw):
    d = copy.deepcopy(draw(st.sampled_from(_valid_dicts())))
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(d))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = d
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["replace", "delete", "add"]))
        if op == "replace":
            parent[path[-1]] = draw(values)
        elif op == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(KEYS))] = draw(values)
        else:
            parent.append(draw(values))
    return d


def _build(d):
    try:
        p = problem_from_dict(d, source="fuzz.toml")
    except ProblemError as exc:
        assert str(exc).startswith("fuzz.toml"), str(exc)
        assert "\n" not in str(exc)
        return None
    assert isinstance(p, Problem)
    return p


@pytest.mark.parametrize(
    "d",
    [
        {"robot": {"tissue_center_mm": [500, "a", 100]}},
        {"robot": {"tcp_offset_mm": [None, 0, 0]}},
        {"robot": {"model": "ur5", "tissue_center_mm": [500, 0.0, float("nan")]}},
        {"phantom": {"random": {"count": [3, 1]}}},
        {"workspace": {"size_mm": [1e9, 1e9]}},
    ],
    ids=["center-str", "tcp-none", "center-nan", "count-reversed", "huge-grid"],
)
def test_holes_found_by_fuzzing_are_closed(d):
    with pytest.raises(ProblemError):
        problem_from_dict(d, source="fuzz.toml")


@FUZZ
@given(random_dicts)
def test_random_dicts_give_problem_or_problem_error(d):
    _build(d)


@FUZZ
@given(mutated_dicts())
def test_mutated_problem_files_give_problem_or_problem_error(d):
    p = _build(d)
    if p is not None:  # a valid problem is usable: grid, kernel, level
        assert p.grid.shape[1] == 2 and np.isfinite(p.kernel().diag(p.grid[:3])).all()


# ------------------------------------------------------------------ tell
WS = {
    "workspace": {"size_mm": [20, 20]},
    "model": {"level": "adaptive", "noise_std": 1e-3},
    "robot": {"start_mm": [0, 0]},
    "constraints": {"max_step_mm": 6.0},
}
coord = st.one_of(
    st.floats(-10, 10),                                   # inside
    st.sampled_from([-10.0, 10.0, 0.0, 3.0]),             # edges and grid points (duplicates)
    st.floats(allow_nan=True, allow_infinity=True),       # anything
)
points = st.one_of(
    st.tuples(coord, coord),
    st.lists(coord, min_size=0, max_size=4),
    st.tuples(st.text(max_size=3), coord),
    st.none(),
    coord,
)
tell_values = st.one_of(
    st.floats(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e100, -1e100, 2.5e305]),            # the largest accepted reading, and beyond
    st.integers(-3, 3),
    st.text(max_size=3),
    st.none(),
    st.lists(st.floats(0, 1), max_size=2),
)


def _valid(point, value) -> bool:
    if isinstance(value, (str, list, type(None), bool)) or not math.isfinite(value) or abs(value) > MAX_ABS_VALUE:
        return False
    if point is None or isinstance(point, float):
        return False
    if len(point) != 2 or not all(isinstance(a, float) for a in point):
        return False
    return all(math.isfinite(a) and abs(a) <= 10 + 1e-6 for a in point)


@FUZZ
@given(st.lists(st.tuples(st.booleans(), points, tell_values), min_size=1, max_size=25))
def test_tell_sequences_accept_valid_reject_invalid(ops):
    planner = Planner(WS, "lse", seed=0)
    accepted = []
    for ask_first, point, value in ops:
        if ask_first:
            planner.ask()
        n, mean = planner.n, planner.gp.mean.copy()
        if _valid(point, value):
            planner.tell(point, value)
            accepted.append([float(point[0]), float(point[1]), float(value)])
            assert planner.n == n + 1 and np.array_equal(planner.gp.X[-1], np.array(point, float))
        else:
            with pytest.raises(PlannerError):
                planner.tell(point, value)
            assert planner.n == n and planner.gp.n == n
            assert np.array_equal(planner.gp.mean, mean)
    assert planner.probes.tolist() == accepted and planner.gp.n == len(accepted)
    est = planner.estimate()
    assert np.isfinite(est.mu).all() and (est.sigma >= 0).all()
    # the state is consistent: a rebuilt planner from its dict has the same map
    again = Planner.from_dict(json.loads(json.dumps(planner.to_dict())))
    assert again.probes.tolist() == accepted
    assert np.array_equal(again.estimate().mu, est.mu)
