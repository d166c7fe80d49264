"""The estimated region in `run --json` and `episodes.json`: F1 recomputed from the JSON alone."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rasec_opt.bench import Task, run_task
from rasec_opt.cli import main, run_json
from rasec_opt.episode import run_episode
from rasec_opt.presets import Preset
from rasec_opt.problem import problem_from_dict
from rasec_opt.region_record import f1_from_record, mask_from_record, rle_decode, rle_encode
from rasec_opt.solvers import Solver, solver_class, solver_names

SMALL = {"name": "small", "n_probes": 12, "workspace": {"size_mm": [24, 20], "spacing_mm": 1.0},
         "phantom": {"regions": [{"shape": "rect", "center_mm": [0, -4], "size_mm": [14, 5]},
                                 {"shape": "rect", "center_mm": [1, 5], "size_mm": [12, 4]}]}}
#: the solvers that keep their own map of the region (Solver.estimate overridden)
OWN_MAP = {n for n in solver_names() if solver_class(n).estimate is not Solver.estimate}


@given(st.lists(st.booleans(), max_size=300))
def test_rle_round_trip(bits):
    m = np.array(bits, dtype=bool)
    runs = rle_encode(m)
    assert sum(runs) == m.size
    np.testing.assert_array_equal(rle_decode(runs, m.size), m)


@pytest.mark.parametrize("solver", solver_names())
def test_f1_from_run_json_alone(solver):
    p = problem_from_dict(SMALL, source="<test>")
    res = run_episode(p, solver, seed=1)
    d = json.loads(json.dumps(run_json(res, p)))
    rec = d["region"]
    own = type(res.planner.solver).estimate is not Solver.estimate
    assert rec["source"] in (("solver",) if solver in OWN_MAP else ("solver", "gp_mean") if own else ("gp_mean",))
    P, R, F = f1_from_record(rec)
    assert abs(F - d["f1"]) <= 1e-12 and abs(P - d["precision"]) <= 1e-12 and abs(R - d["recall"]) <= 1e-12
    # the grid definition alone rebuilds the grid points, and the truth is the phantom's
    xs = np.linspace(*rec["grid"]["x_mm"][:2], rec["grid"]["x_mm"][2])
    ys = np.linspace(*rec["grid"]["y_mm"][:2], rec["grid"]["y_mm"][2])
    X, Y = np.meshgrid(xs, ys)
    np.testing.assert_array_equal(np.column_stack([X.ravel(), Y.ravel()]), p.grid)
    np.testing.assert_array_equal(mask_from_record(rec, "truth_rle").ravel(), p.truth_mask)


@pytest.mark.parametrize("solver", ["rasec", "bands", "lattice"])
def test_f1_from_episodes_json_alone(solver):
    base = problem_from_dict({**SMALL, "phantom": {"random": {"seed": 0, "count": [1, 2], "length_mm": [8, 14],
                                                                   "width_mm": [3, 5]}}}, source="<test>")
    ep = json.loads(json.dumps(run_task(Task(base, Preset(name=solver, solver=solver), seed=1003))))
    assert abs(f1_from_record(ep["region"])[2] - ep["f1"]) <= 1e-12


def test_cli_run_json_has_region(tmp_path, capsys):
    (tmp_path / "p.toml").write_text(
        'name = "p"\nn_probes = 8\n[workspace]\nsize_mm = [20, 16]\n'
        '[phantom]\nregions = [{ shape = "rect", center_mm = [0, 0], size_mm = [10, 4] }]\n')
    out = tmp_path / "run.json"
    assert main(["run", str(tmp_path / "p.toml"), "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert abs(f1_from_record(d["region"])[2] - d["f1"]) <= 1e-12
