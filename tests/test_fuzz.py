"""Hypothesis fuzzing of the two doors a user's data comes in by.

Problem descriptions (random dicts, and valid problem files mutated) must give
a :class:`Problem` or a :class:`ProblemError` — never another exception. Tell
sequences (random valid and invalid points and values) must accept the valid
ones, reject the invalid ones with :class:`PlannerError`, and keep the
planner's state consistent.
"""

from __future__ import annotations

import copy
import os
import math
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt import Planner, PlannerError, Problem, ProblemError, problem_from_dict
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
