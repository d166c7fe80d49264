"""Parsers refuse ambiguity: duplicated JSON keys, masked values, min above max."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from cli_invoke import invoke
from hypothesis import given, settings
from hypothesis import strategies as st

from rasec_opt import Planner, PlannerError
from rasec_opt.config import DuplicateKeyError, json_loads
from rasec_opt.solvers import SolverError, make_solver, solver_class, solver_names

WS = {"name": "w", "workspace": {"size_mm": [6, 6], "spacing_mm": 1.0}, "model": {"level": 0.5}, "n_probes": 8}


# ------------------------------------------------------------------ duplicated JSON keys

def _session(tmp_path, n: int = 5):
    f = tmp_path / "s.json"
    with Planner(WS, "grid_exact", state_path=f) as p:
        for _ in range(n):
            p.tell(p.ask().point_mm, 0.3)
    return f


def test_a_state_file_with_a_duplicated_key_is_refused_and_left_as_it_is(tmp_path):
    f = _session(tmp_path)
    text = f.read_text()
    assert text.endswith("}")
    evil = text[:-1] + ',"probes":[]}'  # the last "probes" wins in Python: 5 probes would be lost
    f.write_text(evil)
    with pytest.raises(PlannerError, match=r"s\.json: .*'probes' appears twice"):
        Planner.load(f)
    assert f.read_text() == evil  # nothing rewritten
    assert len(json.loads(text)["probes"]) == 5


def test_a_duplicated_key_deep_inside_a_state_file_is_refused(tmp_path):
    f = _session(tmp_path, 1)
    text = f.read_text().replace('"workspace":{', '"workspace":{"spacing_mm":0.5,', 1)
    assert text != f.read_text()
    f.write_text(text)
    with pytest.raises(PlannerError, match="'spacing_mm' appears twice"):
        Planner.load(f, state_path=None)


def test_results_json_with_a_duplicated_key_is_one_line_exit_2(tmp_path, capsys):
    src = tmp_path / "results.json"
    src.write_text('[{"problem": "paper_two_rings", "problem": "other", "solver": "rasec"}]')
    code, _, err = invoke(["plot", "pareto", "--results", str(src), "--out", str(tmp_path / "o")], capsys)
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "results.json" in err and "'problem' appears twice" in err


@pytest.mark.parametrize("kind", ["problem", "preset"])
def test_toml_files_with_a_duplicated_key_are_refused_in_one_line(kind, tmp_path, capsys):
    path = tmp_path / "x.toml"
    if kind == "problem":
        path.write_text('name = "x"\nn_probes = 5\nn_probes = 50\n')
        argv = ["run", str(path)]
    else:
        path.write_text('solver = "rasec"\nsolver = "grid_exact"\n')
        argv = ["run", "paper_two_rings", "--preset", str(path), "--probes", "2"]
    code, out, err = invoke(argv, capsys)
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "x.toml" in err
    assert out == ""


@settings(max_examples=60, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.integers() | st.text(max_size=4),
                    lambda kids: st.lists(kids, max_size=3)
                    | st.lists(st.tuples(st.sampled_from("abc"), kids), max_size=4), max_leaves=12))
def test_json_loads_refuses_exactly_the_objects_with_a_key_twice(tree):
    """Objects are written as lists of (key, value) pairs, so a key can repeat."""
    def text(t) -> str:
        if isinstance(t, list) and t and all(isinstance(x, tuple) for x in t):
            return "{" + ",".join(f'"{k}":{text(v)}' for k, v in t) + "}"
        if isinstance(t, list):
            return "[" + ",".join(text(x) for x in t) + "]"
        return json.dumps(t)

    def has_dup(t) -> bool:
        if isinstance(t, list) and t and all(isinstance(x, tuple) for x in t):
            keys = [k for k, _ in t]
            return len(keys) != len(set(keys)) or any(has_dup(v) for _, v in t)
        return isinstance(t, list) and any(has_dup(x) for x in t)

    s = text(tree)
    if has_dup(tree):
        with pytest.raises(DuplicateKeyError):
            json_loads(s)
    else:
        assert json_loads(s) == json.loads(s)


# ------------------------------------------------------------------ masked values

MASKED = {
    "masked constant": lambda: np.ma.masked,
    "masked element": lambda: np.ma.array([0.2, 0.9], mask=[False, True])[1],
    "masked 0-d array": lambda: np.ma.array(0.9, mask=True),
    "list holding one": lambda: [np.ma.masked],
}


@pytest.mark.parametrize("what", list(MASKED))
def test_a_masked_value_is_refused_not_stored_as_zero(what):
    p = Planner(WS, "grid_exact")
    x = p.ask().point_mm
    with pytest.raises(PlannerError, match="tell: value: .*masked"):
        p.tell(x, MASKED[what]())
    assert p.n == 0
    p.tell(x, np.ma.array(0.4))  # an unmasked masked array is a number
    assert p.n == 1 and p.steps[0].value == 0.4


def test_a_masked_point_or_recorded_row_is_refused():
    p = Planner(WS, "grid_exact")
    with pytest.raises(PlannerError, match="point_mm: .*masked"):
        p.tell(np.ma.array([1.0, 2.0], mask=[False, True]), 0.3)
    rows = np.ma.array([[0, 0, 0.2], [1, 0, 0.9]], mask=[[0, 0, 0], [0, 0, 1]])
    with pytest.raises(PlannerError, match="readings: .*masked"):
        Planner.from_readings(WS, rows)
    assert p.n == 0


# ------------------------------------------------------------------ min above max

def _relations() -> list[tuple[str, str, str]]:
    return [(name, lo, hi) for name in solver_names() for lo, hi in solver_class(name).Options.relations()]


def test_every_min_max_pair_of_every_solver_is_declared():
    """A ``min_X`` beside a ``max_X`` (or ``X_min`` / ``X_max``, ``lo_X`` / ``hi_X``) must be declared
    with ``at_most``; a new pair without it fails here."""
    found = []
    for name in solver_names():
        opts = solver_class(name).Options
        names = set(opts.names())
        for n in names:
            for lo_pat, hi_pat in ((r"^min_(.+)$", "max_{}"), (r"^(.+)_min$", "{}_max"), (r"^lo_(.+)$", "hi_{}"),
                                   (r"^(.+)_lo$", "{}_hi"), (r"^lower_(.+)$", "upper_{}")):
                m = re.match(lo_pat, n)
                if m and hi_pat.format(m.group(1)) in names:
                    found.append((name, n, hi_pat.format(m.group(1))))
    assert found, "no pair found: the search is broken (route has two)"
    assert sorted(found) == sorted(_relations())


def test_every_declared_relation_names_a_numeric_option():
    for name, lo, hi in _relations():
        specs = {f.name: tp for f, tp, _ in solver_class(name).Options.specs()}
        assert specs[lo] in (int, float) and specs[hi] in (int, float), (name, lo, hi)


@pytest.mark.parametrize("solver,lo,hi", _relations())
def test_min_above_max_is_refused_in_every_way_in(solver, lo, hi, tmp_path, capsys):
    dflt = {r[0]: json.loads(r[1]) for r in solver_class(solver).Options.describe()}
    big, small = dflt[hi] * 2, dflt[hi] / 4
    with pytest.raises(SolverError, match=rf"option {lo}: expected at most {hi}"):
        make_solver(solver, **{lo: big, hi: small})
    make_solver(solver, **{lo: small, hi: small})  # equal is a fixed size, allowed
    preset = tmp_path / "p.toml"
    preset.write_text(f'solver = "{solver}"\n[options]\n{lo} = {big}\n{hi} = {small}\n')
    code, _, err = invoke(["run", "paper_two_rings", "--preset", str(preset), "--probes", "2"], capsys)
    assert code == 2 and len(err.splitlines()) == 1 and "p.toml" in err and lo in err, err
    code, _, err = invoke(["run", "paper_two_rings", "--solver", solver, "--probes", "2",
                           "-o", f"{lo}={big}"], capsys)
    if big > dflt[hi]:
        assert code == 2 and lo in err, err
    f = tmp_path / "s.json"
    Planner("paper_two_rings", solver, state_path=f).close()
    d = json.loads(f.read_text())
    d["solver_options"][lo], d["solver_options"][hi] = big, small
    f.write_text(json.dumps(d))
    with pytest.raises((PlannerError, SolverError), match=lo):
        Planner.load(f)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(_relations()), st.floats(0.5, 60), st.floats(0.5, 60))
def test_a_pair_passes_exactly_when_min_is_at_most_max(rel, a, b):
    solver, lo, hi = rel
    if a <= b:
        opts = make_solver(solver, **{lo: a, hi: b}).options()
        assert (opts[lo], opts[hi]) == (a, b)
    else:
        with pytest.raises(SolverError, match=lo):
            make_solver(solver, **{lo: a, hi: b})


@pytest.mark.parametrize("header", ["x_mm,y_mm,value,X_MM", "x_mm,y_mm,value, x mm ", "x_mm,y_mm,value,x_mm\u200b",
                                    "\u200bx_mm,x_mm,y_mm,value", "x_mm,y_mm,value,\uff58_mm",
                                    "x_mm,y_mm,Value,value\u2060", "x_mm,y_mm,value,\ufeffvalue"])
def test_a_csv_header_naming_a_column_twice_in_another_spelling_is_refused(header, tmp_path):
    """A reader sees these columns as one name twice: the parser must not pick one silently."""
    from rasec_opt.readings import ReadingsError, read_readings

    f = tmp_path / "r.csv"
    f.write_text(header + "\n" + ",".join(["1"] * header.count(",")) + ",2\n", encoding="utf-8")
    with pytest.raises(ReadingsError, match="duplicate column"):
        read_readings(f)


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_estimate_refuses_a_readings_path_that_is_not_a_regular_file_without_blocking(kind, tmp_path, capsys):
    """A FIFO blocked the read until a writer came (forever); a device is not a CSV."""
    import os
    import stat
    import threading
    import time

    path = tmp_path / "r.csv"
    if kind == "fifo":
        os.mkfifo(path)
    else:
        try:
            os.mknod(path, stat.S_IFCHR | 0o666, os.stat("/dev/null").st_rdev)
        except (PermissionError, OSError):
            os.symlink("/dev/null", path)
    done = threading.Event()

    def unblock():  # a reader blocked on the FIFO gets an empty file after 5 s, so a failing test ends
        t0 = time.monotonic()
        while kind == "fifo" and not done.is_set() and time.monotonic() - t0 < 60:
            if time.monotonic() - t0 > 5:
                try:
                    os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
                except OSError:
                    pass
            time.sleep(0.05)

    threading.Thread(target=unblock, daemon=True).start()
    try:
        code, _, err = invoke(["estimate", str(path)], capsys)
    finally:
        done.set()
    assert code == 2 and "not a regular file" in err and len(err.splitlines()) == 1, err
