"""Hostile inputs at the edges the other hostile-input tests leave: readings cells past the
``csv`` module's field limit, planner arguments of the wrong kind, grids coarser than the patch.

Each is a one-line error naming what was given and what was expected, never a library's
own exception.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from rasec_opt import Planner, PlannerError, SessionOptions
from rasec_opt.problem import ProblemError, problem_from_dict
from rasec_opt.readings import ReadingsError, read_readings
from rasec_opt.screen import Screen
from rasec_opt.sensor import Sensor


@pytest.mark.parametrize("text", [
    "x_mm,y_mm,value\n0,0," + "1" * 200_000 + "\n",            # a body cell
    "x_mm,y_mm,value," + "c" * 200_000 + "\n0,0,1,2\n",          # a header cell
    "x_mm,y_mm,value\n" + "m" * 200_000 + ",mm,kPa\n0,0,1\n",    # the units row's place
], ids=["body", "header", "units-row"])
def test_a_cell_past_the_csv_field_limit_is_a_readings_error(tmp_path, text):
    f = tmp_path / "r.csv"
    f.write_text(text)
    with pytest.raises(ReadingsError, match=r"r\.csv: line \d: .*(characters|field)") as e:
        read_readings(f)
    assert "\n" not in str(e.value) and len(str(e.value)) < 400


WORKSPACE = {"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]}}


@pytest.mark.parametrize("kw, names", [
    ({"sensor": {"zz": 1}}, ["sensor", "'zz'", "soft_when"]),
    ({"sensor": {1: "low"}}, ["sensor", "1", "soft_when"]),
    ({"sensor": {"kernel": "SE"}}, ["sensor", "'kernel'"]),        # a [model] key, not the sensor's
    ({"sensor": Sensor(rules=3)}, ["sensor", "rules", "Screen"]),
    ({"sensor": Sensor(rules=Screen(spike=math.nan))}, ["sensor", "rules.spike"]),
    ({"sensor": Sensor(rules=Screen(min_readings=2.5))}, ["sensor", "rules.min_readings"]),
    ({"sensor": Sensor(rules=Screen(edge_needs_midpoint="no"))}, ["sensor", "rules.edge_needs_midpoint"]),
    ({"solver_options": {1: 0.3}}, ["solver_options", "1", "option names"]),
    ({"solver_options": {None: 0.3}}, ["solver_options", "None", "option names"]),
])
def test_planner_arguments_of_the_wrong_kind_are_one_line_planner_errors(kw, names):
    with pytest.raises(PlannerError) as e:
        Planner(WORKSPACE, "rasec", **kw)
    msg = str(e.value)
    assert "\n" not in msg and all(n in msg for n in names), msg


def test_a_sensor_of_valid_keys_and_rules_is_taken():
    p = Planner(WORKSPACE, "rasec", sensor={"soft_when": "low", "noise_std": 0.01, "level": 0.4,
                                            "outliers": "reprobe"})
    assert (p.sensor.soft_when, p.sensor.noise_std, p.sensor.level) == ("low", 0.01, 0.4)
    p = Planner(WORKSPACE, "rasec", sensor=Sensor(outliers="reprobe", rules=Screen(spike=4.0, min_readings=4)))
    assert p.screen.rules.spike == 4.0


@pytest.mark.parametrize("region", [
    {"center_mm": [1e308, 0], "size_mm": [3, 3]},
    {"center_mm": [0, -1e308], "size_mm": [3, 3]},
    {"center_mm": [0, 0], "size_mm": [1e308, 3]},
])
def test_a_region_far_outside_the_patch_is_refused_without_numpy_warnings(region):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's overflow warning printed a line of its own before the error
        with pytest.raises(ProblemError, match=r"phantom\.regions\[0\]: region spans .* outside the workspace"):
            problem_from_dict({"phantom": {"regions": [{"shape": "rect", **region}]}})


@pytest.mark.parametrize("spacing", [51.0, 1e11, 1e30, 1e308])
def test_a_spacing_coarser_than_the_patch_names_the_spacing(spacing):
    with pytest.raises(ProblemError, match=r"workspace\.spacing_mm: .*expected a spacing") as e:
        problem_from_dict({"workspace": {"size_mm": [50, 50], "spacing_mm": spacing}, "model": {"level": 0.5}})
    assert "l1_mm" not in str(e.value)


def test_a_spacing_equal_to_the_patch_gives_its_corners():
    p = problem_from_dict({"workspace": {"size_mm": [50, 50], "spacing_mm": 50.0}, "model": {"level": 0.5}})
    assert p.workspace.shape == (2, 2)


@pytest.mark.parametrize("limits", [{"max_step_mm": 1e300}, {"max_step_mm": 1e300, "max_base_rotation_deg": 1e300}])
def test_casadi_joint_takes_a_step_limit_too_large_to_square(limits):
    """A finite M past 1e154 mm is no limit on the patch; its square overflowed Python's float power."""
    p = Planner({**WORKSPACE, "workspace": {"size_mm": [10, 10]}}, "casadi_joint", limits=limits)
    for _ in range(3):
        q = p.ask()
        p.tell(q.point_mm, 0.2)
    assert p.n == 3 and p.violations()["any"] == 0


def test_a_state_file_of_more_probes_than_a_session_holds_is_refused_before_replay():
    from rasec_opt.session import MAX_SESSION_PROBES

    d = Planner(WORKSPACE, "grid_exact").to_dict()
    d["probes"] = [[0.0, 0.0, 0.5]] * (MAX_SESSION_PROBES + 1)
    d["asks"] = [0] * len(d["probes"])
    with pytest.raises(PlannerError, match=rf"edited\.json: probes: {MAX_SESSION_PROBES + 1} probes; expected at most"):
        Planner.from_dict(d, source="edited.json")  # replaying them would take hours


def test_a_tell_past_the_most_probes_changes_nothing_and_the_file_still_loads(tmp_path, monkeypatch):
    from rasec_opt import session

    monkeypatch.setattr(session, "MAX_SESSION_PROBES", 3)
    path = tmp_path / "s.json"
    p = Planner(WORKSPACE, "grid_exact", session=SessionOptions(state_path=path))
    for v in (0.1, 0.9, 0.2):
        p.tell(p.ask().point_mm, v)
    with pytest.raises(PlannerError, match=r"tell: 3 probes told, the most a session records"):
        p.tell((1.0, 1.0), 0.5)
    assert p.n == 3
    p.close()
    again = Planner.load(path)
    assert again.n == 3 and again.probes.tolist() == p.probes.tolist()


def _unbounded_numeric_options():
    import dataclasses

    from rasec_opt import solver_names
    from rasec_opt.solvers import solver_class

    for name in solver_names():
        for f in dataclasses.fields(solver_class(name).Options):
            m, d = f.metadata, f.default
            numeric = not isinstance(d, bool) and isinstance(d, (int, float))
            if numeric and m.get("le") is None and m.get("lt") is None:
                yield name, f.name, isinstance(d, float) and m.get("gt") == 0, m.get("at_most")


@pytest.mark.parametrize("solver, option, positive, at_most", list(_unbounded_numeric_options()))
def test_a_numeric_option_past_any_sane_magnitude_is_refused_by_name(solver, option, positive, at_most):
    from rasec_opt.solvers import SolverError, make_solver
    from rasec_opt.solvers.kit import OPTION_MAGNITUDE, OPTION_TINY

    for bad in [1e308, 10**12] + ([1e-308] if positive else []):
        with pytest.raises(SolverError, match=rf"option {option}: expected .*at most 1e\+09"):
            make_solver(solver, **{option: bad})
    if at_most is None:  # a min_* below its max_* (route's band sizes: at most 1000 mm)
        make_solver(solver, **{option: int(OPTION_MAGNITUDE)})
    if positive:
        make_solver(solver, **{option: OPTION_TINY})


@pytest.mark.parametrize("solver, option, value", [
    ("bands", "y_scale", 1e9), ("bands", "w_explore", 1e9), ("boundary", "kappa", 1e-12),
    ("edge", "w_explore", 1e9), ("ei", "xi", 1e9), ("lattice", "area_weight", 1e9),
    ("route", "min_length_mm", 1e-12), ("casadi_joint", "K_d", 1e9),
])
def test_an_option_at_its_extreme_runs_without_numeric_warnings(solver, option, value):
    """At 1e308 (or 1e-308) each of these overflowed the solver's scores: numpy's warnings, or NaN in
    casadi_joint's NLP; at the kit's extremes the loop runs quietly."""
    problem = {"n_probes": 5, "workspace": {"size_mm": [12, 12]}, "robot": {"start_mm": [0, 0]},
               "phantom": {"regions": [{"shape": "rect", "center_mm": [0, 0], "size_mm": [8, 4]}]}}
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        p = Planner(problem, solver, solver_options={option: value})
        for v in (0.0, 1.0, 0.0, 1.0, 0.0):
            p.tell(p.ask().point_mm, v)
    assert p.n == 5


@pytest.mark.parametrize("entry", ["x" * 5000, "/" + "d/" * 3000], ids=["long-name", "long-path"])
def test_a_search_folder_the_system_cannot_name_is_skipped_like_a_missing_one(monkeypatch, entry):
    """A RASEC_OPT_PATH entry too long for the file system made every lookup fail ('File name too
    long', naming neither the variable nor the problem), where a missing folder is skipped."""
    from rasec_opt.datafiles import search_dirs
    from rasec_opt.problem import load_problem

    monkeypatch.setenv("RASEC_OPT_PATH", entry)
    assert search_dirs("problems") and search_dirs("solvers")
    assert load_problem("paper_two_rings").name == "paper_two_rings"


@pytest.mark.parametrize("robot, key", [
    ({"base_mm": [0, -1e308]}, "base_mm"),                        # casadi_joint: CasADi's NaN warnings
    ({"base_mm": [1e7, 0]}, "base_mm"),
    ({"model": "ur5", "tissue_center_mm": [1e308, 0, 100]}, "tissue_center_mm"),  # numpy's overflow
    ({"model": "ur5", "tcp_offset_mm": [0, 0, 1e308]}, "tcp_offset_mm"),          # blamed on tissue_center_mm
])
def test_a_robot_key_past_a_kilometre_is_refused_by_name(robot, key):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(ProblemError, match=rf"robot\.{key}: expected .*at most 1e\+06 mm"):
            problem_from_dict({"model": {"level": 0.5}, "robot": robot})


def test_a_long_double_past_float64_is_refused_without_numpy_warnings():
    p = Planner(WORKSPACE, "grid_exact")
    big = np.longdouble(10) ** 400
    if not np.isfinite(big):
        pytest.skip("this platform's long double is float64")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # numpy's 'overflow encountered in cast' line
        with pytest.raises(PlannerError, match=r"tell: value: expected a finite number"):
            p.tell((0.0, 0.0), big)
        with pytest.raises(PlannerError, match=r"tell: point_mm: expected finite coordinates"):
            p.tell(np.array([big, 0], dtype=np.longdouble), 0.5)
    assert p.n == 0


@pytest.mark.parametrize("address", ["nonsense", ""])
def test_a_malformed_dask_address_names_the_flag(address, tmp_path, capsys):
    pytest.importorskip("distributed")
    from cli_invoke import invoke

    code, _, err = invoke(["bench", "paper_two_rings", "--solver", "grid_exact", "--trials", "1", "--iterations",
                           "2", "--no-figures", "-q", "--out", str(tmp_path), "--dask", address], capsys)
    assert code == 2 and "\n" not in err, err
    assert err.startswith(f"rasec-opt: error: --dask {address!r}: cannot connect") and "tcp://host:8786" in err


@pytest.mark.parametrize("solver", ["lattice", "bands", "route"])
def test_readings_a_subnormal_apart_map_without_numpy_warnings(solver):
    """Readings 5e-324 apart (legal: finite, small) made σ subnormal: P(soft) = Φ((μ − h)/σ) printed
    numpy's 'overflow encountered in divide'; the quotient's limit ±inf is the answer."""
    p = Planner({"workspace": {"size_mm": [30, 30]}, "model": {"level": "adaptive"}, "robot": {"start_mm": [0, 0]}},
                solver)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for x, v in [((-10, 0), 5e-324), ((10, 0), 0.0), ((0, 0), 5e-324)]:
            p.tell(x, v)
        e = p.estimate()
    assert np.isfinite(e.mu).all() and np.isfinite(e.sigma).all()


@pytest.mark.parametrize("argv, what", [
    (["run", ""], "problem"),
    (["run", "   "], "problem"),
    (["bench", " ", "--trials", "1"], "problem"),
    (["run", "paper_two_rings", "--preset", " "], "preset"),
    (["estimate", "READINGS", "--problem", ""], "problem"),    # was taken as no problem at all
    (["estimate", "READINGS", "--problem", "  "], "problem"),
])
def test_a_blank_problem_or_preset_name_is_refused_naming_it(argv, what, tmp_path, capsys):
    from cli_invoke import invoke

    readings = tmp_path / "r.csv"
    readings.write_text("x_mm,y_mm,value\n0,0,1\n1,0,0\n")
    argv = [str(readings) if a == "READINGS" else a for a in argv]
    code, _, err = invoke(argv + (["--out", str(tmp_path / "o")] if argv[0] == "bench" else []), capsys)
    assert code == 2 and "\n" not in err, err
    assert err.startswith(f"rasec-opt: error: {what}: expected a {what} name or a .toml path, got '"), err


def test_plot_pareto_with_a_blank_problem_is_refused_not_drawn_for_all(tmp_path, capsys):
    import json

    from cli_invoke import invoke

    row = {"problem": "p", "solver": "s", "f1_mean": 0.5, "travel_mm_mean": 10.0, "rotation_deg_mean": 1.0}
    results = tmp_path / "results.json"
    results.write_text(json.dumps([row, {**row, "solver": "t", "f1_mean": 0.6}]))
    code, _, err = invoke(["plot", "pareto", "", "--results", str(results), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "'' is not a problem in" in err and not (tmp_path / "o" / "pareto.png").exists(), err


@pytest.mark.parametrize("sep", ["\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"],
                         ids=lambda s: f"U+{ord(s):04X}")
def test_readings_lines_are_counted_as_an_editor_counts_them(tmp_path, sep):
    """A form feed or a Unicode line separator is not a line break in a CSV: splitting there put
    the error on the wrong line (line 6 for the fifth) and cut a row in two."""
    f = tmp_path / "r.csv"
    f.write_text(f"x_mm,y_mm,value\n0,0,1{sep}\n1,1{sep},0\n2,2,0\n3,3,x\n", encoding="utf-8")
    with pytest.raises(ReadingsError, match=r"r\.csv: line 5: value: expected a number, got 'x'"):
        read_readings(f)
    f.write_text(f"x_mm,y_mm,value\r\n0,0,1{sep}\r\n1,1,0\r2,2,0\n", encoding="utf-8")
    r = read_readings(f)
    assert r.lines == [2, 3, 4] and r.values.tolist() == [1.0, 0.0, 0.0]


@pytest.mark.parametrize("name", ["fig.png", "fig.svg"])
def test_a_figure_replaces_a_link_it_is_named_by_and_never_writes_through_it(tmp_path, capsys, name):
    """--json and bench's files replace a link at their path; a figure wrote through one into the
    file it points to (a user's notes.txt became a PNG)."""
    from cli_invoke import invoke

    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    (tmp_path / name).symlink_to(notes)
    code, _, err = invoke(["run", "paper_two_rings", "--probes", "2", "--plot", str(tmp_path / name)], capsys)
    assert code == 0, err
    assert notes.read_text() == "mine" and not (tmp_path / name).is_symlink()
    assert (tmp_path / name).stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, "notes.txt"])  # no temp file left


@pytest.mark.parametrize("limits, key", [
    ({"max_step_mm": True}, "max_step_mm"),              # was taken as M = 1 mm
    ({"max_step_mm": "5"}, "max_step_mm"),               # was taken as M = 5 mm
    ({"max_base_rotation_deg": "2"}, "max_base_rotation_deg"),
    ({"max_step_mm": [5]}, "max_step_mm"),
    ({"max_base_rotation_deg": -1.0}, "max_base_rotation_deg"),
    ({1: 2.0}, "1"),
    ({"travel_mm": 2.0}, "'travel_mm'"),
])
def test_a_limits_dict_refuses_what_is_no_limit_by_name(limits, key):
    with pytest.raises(PlannerError, match=r"^limits: ") as e:
        Planner(WORKSPACE, "grid_exact", limits=limits)
    assert key in str(e.value) and "\n" not in str(e.value) and "float()" not in str(e.value), str(e.value)


def test_a_limits_dict_key_of_none_keeps_the_problems_limit():
    base = {**WORKSPACE, "constraints": {"max_step_mm": 4.0, "total_travel_mm": 80.0}}
    p = Planner(base, "grid_exact", limits={"max_step_mm": None, "total_travel_mm": None,
                                            "max_base_rotation_deg": 3.0})
    assert (p.limits.max_step_mm, p.limits.total_travel_mm, p.limits.max_base_rotation_deg) == (4.0, 80.0, 3.0)


@pytest.mark.parametrize("sigma_f", [1e-75, 1e75])
def test_sigma_f_at_the_bound_its_error_states_is_taken(sigma_f):
    """The error says 1e-75 <= sigma_f <= 1e+75, but 1e-75 ** 2 rounds below 1e-150 and was refused."""
    p = problem_from_dict({"model": {"level": 0.5, "kernel": "SE-OU", "params": {"sigma_f": sigma_f}}})
    assert p.kernel().params()["sigma_f"] == sigma_f
    with pytest.raises(ProblemError, match=r"sigma_f: .*expected 1e-75 <= sigma_f <= 1e\+75"):
        problem_from_dict({"model": {"level": 0.5, "kernel": "SE-OU", "params": {"sigma_f": sigma_f * 1.01 ** (
            1 if sigma_f > 1 else -1)}}})
