import math

import numpy as np
import pytest

from rasec_opt.problem import (
    ProblemError,
    load_problem,
    problem_from_dict,
    problem_paths,
    problem_to_dict,
)


@pytest.mark.parametrize("path", problem_paths(), ids=lambda p: p.stem)
def test_every_problem_file_loads(path):
    p = load_problem(path)
    assert p.grid.shape[1] == 2
    assert p.truth_mask.any()


def test_paper_two_rings_layout():
    p = load_problem("paper_two_rings")
    assert p.grid.shape == (2601, 2)
    assert p.n_probes == 60
    # rings 30 x 10 mm: 31 x 11 grid points each, boundary included
    assert p.truth_mask.sum() == 2 * 31 * 11


BASE = {"phantom": {"regions": [{"shape": "rect", "center_mm": [0, 0], "size_mm": [30, 10]}]}}


@pytest.mark.parametrize(
    "change, key",
    [
        ({"colour": 1}, "colour"),
        ({"workspace": {"size_mm": [-50, 50]}}, "size_mm"),
        ({"phantom": {"regions": [{"shape": "rect", "center_mm": [20, 0], "size_mm": [30, 10]}]}}, "regions[0]"),
        ({"phantom": {"softness_inside": 0.0, "softness_outside": 1.0, "regions": BASE["phantom"]["regions"]}}, "softness_inside"),
        ({"phantom": {"regions": [{"shape": "rect", "size_mm": [30, 10]}]}}, "center_mm"),
        ({"phantom": {}}, "regions"),
        ({"constraints": {"max_step_mm": 0.5}}, "max_step_mm"),
        ({"model": {"kernel": "SE", "params": {"l_mm": 0}}}, "l_mm"),
        ({"model": {"prior_mean": "high"}}, "prior_mean"),
        ({"n_probes": 0}, "n_probes"),
        ({"robot": {"model": "kuka"}}, "robot"),
    ],
)
def test_bad_input_names_the_key(change, key):
    d = {**BASE, **change}
    with pytest.raises(ProblemError, match=key.replace("[", r"\[").replace("]", r"\]")) as e:
        problem_from_dict(d, source="bad.toml")
    assert "bad.toml" in str(e.value)


def test_bad_toml_file_names_the_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("name = \n")
    with pytest.raises(ProblemError, match="broken.toml"):
        load_problem(f)


def test_round_trip_through_dict():
    p = load_problem("paper_three_rings").with_overrides(max_step_mm=8.0)
    q = problem_from_dict(problem_to_dict(p))
    assert np.array_equal(p.truth_mask, q.truth_mask)
    assert q.constraints.max_step_mm == 8.0 and math.isinf(q.constraints.max_base_rotation_deg)


def test_boundary_points_get_mid_softness():
    p = load_problem("paper_single_ring")
    s = p.phantom.softness(np.array([[0, 0], [15, 0], [0, 5], [20, 0]]))
    assert s.tolist() == [1.0, 0.5, 0.5, 0.0]
