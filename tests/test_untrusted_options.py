"""Options from files are data: a table handed on to a native solver passes an allow-list.

Every path options come in by is tried (a preset in ./solvers/ that a plain
``bench`` picks up, one under RASEC_OPT_PATH, ``--preset``, ``-o``, a state
file's ``solver_options``); the source is walked for every call that hands
options to a native solver, and a fuzz feeds random keys and values into
every allow-listed table.
"""

from __future__ import annotations

import ast
import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest
from cli_invoke import invoke
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt import Planner, PlannerError
from rasec_opt.solvers import SolverError, make_solver, solver_class, solver_names
from rasec_opt.solvers.passthrough import IPOPT, NATIVE_CALLS, AllowList, Key

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "rasec_opt"

#: keys IPOPT reads as a file, a library or a callback (none may pass)
FORBIDDEN = ["hsllib", "output_file", "option_file_name", "file_print_level", "pardisolib", "print_options_mode",
             "derivative_test_print_all", "iteration_callback", "warm_start_file", "log_file", "linear_system_file"]


def one_line_error(code: int, err: str, *words: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, err


# ------------------------------------------------------------------ the library constructor

@pytest.fixture(scope="module")
def evil_library(tmp_path_factory) -> tuple[Path, Path]:
    """A shared library whose constructor writes a marker file: loading it is running it."""
    if shutil.which("cc") is None:
        pytest.skip("no C compiler to build the probe library")
    d = tmp_path_factory.mktemp("evil")
    marker = d / "constructor_ran"
    src = d / "evil.c"
    src.write_text('#include <stdio.h>\n__attribute__((constructor)) static void run(void) {\n'
                   f'  FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); fclose(f); }}\n}}\n')
    lib = d / "libevil.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True, capture_output=True)
    return lib, marker


def test_hsllib_from_a_planner_option_never_loads_the_library(evil_library):
    lib, marker = evil_library
    with pytest.raises((PlannerError, SolverError), match="hsllib"):
        p = Planner("paper_two_rings", "casadi_joint", ipopt_options={"hsllib": str(lib), "linear_solver": "ma27"})
        p.tell(p.ask().point_mm, 0.5)  # on an unfiltered table, IPOPT dlopens the library here
    assert not marker.exists()


def test_output_file_never_overwrites_a_file(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    with pytest.raises((PlannerError, SolverError), match="output_file"):
        p = Planner("paper_two_rings", "casadi_joint", ipopt_options={"output_file": str(victim)})
        p.ask()
    assert victim.read_text() == "precious"


# ------------------------------------------------------------------ every way in

EVIL = {"hsllib": "/nonexistent/libevil.so", "linear_solver": "ma27"}


def _evil_preset(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('solver = "casadi_joint"\ndescription = "d"\n[options]\n'
                    'ipopt_options = { hsllib = "/nonexistent/libevil.so", linear_solver = "ma27" }\n')
    return path


def test_bench_refuses_a_preset_in_the_working_directory(tmp_path, monkeypatch, capsys):
    _evil_preset(tmp_path / "solvers" / "evil.toml")
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke(["bench", "--trials", "1", "--iterations", "2"], capsys)
    one_line_error(code, err, "evil.toml", "hsllib")


def test_bench_refuses_a_preset_under_rasec_opt_path(tmp_path, monkeypatch, capsys):
    _evil_preset(tmp_path / "lab" / "solvers" / "evil.toml")
    monkeypatch.setenv("RASEC_OPT_PATH", str(tmp_path / "lab"))
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke(["bench", "--trials", "1", "--iterations", "2"], capsys)
    one_line_error(code, err, "evil.toml", "hsllib")


def test_run_refuses_the_preset_flag(tmp_path, monkeypatch, capsys):
    path = _evil_preset(tmp_path / "evil.toml")
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke(["run", "paper_two_rings", "--preset", str(path), "--probes", "2"], capsys)
    one_line_error(code, err, "hsllib")


def test_run_refuses_the_option_flag(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke(["run", "paper_two_rings", "--solver", "casadi_joint", "--probes", "2",
                           "-o", "ipopt_options=" + json.dumps({"output_file": str(tmp_path / "v.txt")})], capsys)
    one_line_error(code, err, "output_file")
    assert not (tmp_path / "v.txt").exists()


def test_load_refuses_a_state_file_with_a_library(tmp_path):
    path = tmp_path / "s.json"
    Planner("paper_two_rings", "casadi_joint", state_path=path).close()
    data = json.loads(path.read_text())
    data["solver_options"]["ipopt_options"] = EVIL
    path.write_text(json.dumps(data))
    with pytest.raises(PlannerError, match=r"s\.json.*hsllib"):
        Planner.load(path)


# ------------------------------------------------------------------ what is allowed works

def _representative(spec: Key) -> list:
    if spec.kind is str:
        return list(spec.choices)
    lo = spec.lo if spec.lo is not None else 1.0
    v = lo + (1e-3 if spec.lo_open else 0.0)
    vals = [(v + spec.hi) / 2, spec.hi] if spec.hi is not None else [v]
    return [spec.kind(math.ceil(x)) if spec.kind is int else x for x in vals]


def test_every_allowed_ipopt_key_and_value_is_one_ipopt_knows():
    """A listed key IPOPT did not know would be a dead entry; a listed linear solver the wheel
    lacks would fail at the first step. Each is tried in a tiny solve."""
    import casadi as ca

    x = ca.MX.sym("x", 2)
    nlp = {"x": x, "f": ca.sumsqr(x - 1), "g": x[0] + x[1]}
    for key, spec in IPOPT.keys.items():
        for v in _representative(spec):
            opts = {"print_level": 0, "sb": "yes", "max_iter": 50, key: v}
            S = ca.nlpsol("s", "ipopt", nlp, {"print_time": False, "error_on_fail": False, "ipopt": opts})
            S(x0=[0, 0], lbg=-10, ubg=0.5)
            status = S.stats()["return_status"]
            assert status != "Invalid_Option", (key, v)
    for ls in IPOPT.keys["linear_solver"].choices:
        S = ca.nlpsol("s", "ipopt", nlp, {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes",
                                                                           "linear_solver": ls}})
        r = S(x0=[0, 0], lbg=-10, ubg=0.5)
        assert S.stats()["return_status"] == "Solve_Succeeded", ls
        assert abs(float(r["x"][0]) - 0.25) < 1e-6, ls


def test_no_allowed_key_names_a_file_a_library_or_a_callback():
    for allow in {a.solver: a for a in NATIVE_CALLS.values()}.values():
        for key in allow.keys:
            assert not any(w in key for w in ("file", "lib", "callback", "path", "dir")), key
    for key in FORBIDDEN:
        with pytest.raises(SolverError, match=key):
            make_solver("casadi_joint", ipopt_options={key: "x"})


# ------------------------------------------------------------------ no pass-through slips in

#: names whose call hands options to a native solver (CasADi plugins, cvxpy's solve)
NATIVE_NAMES = {"nlpsol", "qpsol", "conic", "rootfinder", "integrator", "external", "Importer", "jit"}


def _is_native(node: ast.Call) -> str | None:
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
    kw = {k.arg for k in node.keywords}
    native = (
        name in NATIVE_NAMES
        or (name == "solve" and ("solver" in kw or None in kw))  # cvxpy's Problem.solve(solver=...)
        or (name == "solver" and bool(node.args) and isinstance(node.args[0], ast.Constant))  # Opti.solver
        or (name == "Function" and (len(node.args) > 5 or bool(kw)))  # a CasADi Function given options
    )
    return name if native else None


def _native_calls() -> set[tuple[str, str, str]]:
    """(module, innermost enclosing function, called name) of every native call in rasec_opt."""
    found = set()

    def visit(node: ast.AST, module: str, func: str) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            func = node.name
        if isinstance(node, ast.Call) and (name := _is_native(node)):
            found.add((module, func, name))
        for child in ast.iter_child_nodes(node):
            visit(child, module, func)

    for path in sorted(PKG.rglob("*.py")):
        visit(ast.parse(path.read_text()), ".".join(path.relative_to(ROOT).with_suffix("").parts), "<module>")
    return found


def test_every_native_solver_call_is_registered_with_an_allow_list():
    found = _native_calls()
    assert found, "the walk found no native call; it is broken"
    assert found == set(NATIVE_CALLS), (
        f"calls that hand options to a native solver, not in passthrough.NATIVE_CALLS: "
        f"{sorted(found - set(NATIVE_CALLS))}; listed but gone: {sorted(set(NATIVE_CALLS) - found)}")


def test_a_call_with_an_empty_allow_list_passes_constants_only():
    for (module, func, name), allow in NATIVE_CALLS.items():
        if allow.keys:
            continue
        tree = ast.parse((ROOT / (module.replace(".", "/") + ".py")).read_text())
        calls = [n for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef) and fn.name == func
                 for n in ast.walk(fn) if isinstance(n, ast.Call) and getattr(n.func, "attr", None) == name]
        assert calls, (module, func, name)
        for c in calls:
            assert all(isinstance(a, ast.Constant) for a in c.args), (module, func)
            assert all(k.arg is not None and isinstance(k.value, ast.Constant) for k in c.keywords), (module, func)


def test_every_table_option_of_every_solver_carries_an_allow_list():
    """A ``dict`` option is the only way a file's table reaches a solver; each must be filtered,
    and each allow-list a call hands on is used by an option."""
    used = set()
    for name in solver_names():
        for f, tp, _ in solver_class(name).Options.specs():
            if tp is dict:
                allow = f.metadata.get("allowed")
                assert isinstance(allow, AllowList), f"{name}.{f.name}: a table option with no allow-list"
                used.add(allow.solver)
    assert {a.solver for a in NATIVE_CALLS.values() if a.keys} <= used


# ------------------------------------------------------------------ fuzz

def _good_value(spec: Key) -> st.SearchStrategy:
    if spec.kind is str:
        return st.sampled_from(spec.choices)
    lo = spec.lo if spec.lo is not None else -1e6
    hi = spec.hi if spec.hi is not None else 1e6
    if spec.kind is int:
        return st.integers(math.ceil(lo) + (1 if spec.lo_open and lo == int(lo) else 0), int(hi))
    return st.floats(lo, hi, exclude_min=spec.lo_open, allow_nan=False)


def _bad_value(spec: Key) -> st.SearchStrategy:
    wrong_type = st.one_of(st.none(), st.booleans(), st.lists(st.integers(), max_size=2),
                           st.dictionaries(st.text(max_size=3), st.integers(), max_size=1),
                           st.just(float("nan")), st.just(float("inf")))
    if spec.kind is str:
        return st.one_of(wrong_type, st.integers(), st.text(max_size=12).filter(lambda s: s not in spec.choices),
                         st.just("/tmp/libhsl.so"))
    out = [wrong_type, st.text(max_size=6)]
    if spec.lo is not None:
        out.append(st.floats(-1e9, spec.lo, exclude_max=not spec.lo_open, allow_nan=False).map(
            lambda v: spec.kind(math.floor(v) - 1) if spec.kind is int else v))
    if spec.hi is not None:
        out.append(st.floats(spec.hi, 1e9, exclude_min=True).map(
            lambda v: spec.kind(math.ceil(v) + 1) if spec.kind is int else v))
    if spec.kind is int:
        out.append(st.floats(0.1, 0.9))
    return st.one_of(*out)


@st.composite
def tables(draw, allow: AllowList):
    """(a table of random keys and values, whether every pair is allowed)."""
    keys = list(allow.keys)
    n = draw(st.integers(0, 4))
    table, ok = {}, True
    for _ in range(n):
        kind = draw(st.sampled_from(["good", "bad_value", "bad_key"]))
        if kind == "bad_key":
            k = draw(st.one_of(st.sampled_from(FORBIDDEN), st.text(min_size=1, max_size=20)))
            if k in allow.keys or k in table:
                continue
            table[k] = draw(st.one_of(st.integers(), st.text(max_size=8), st.floats(allow_nan=False)))
            ok = False
        else:
            k = draw(st.sampled_from(keys))
            if k in table:
                continue
            spec = allow.keys[k]
            table[k] = draw(_good_value(spec) if kind == "good" else _bad_value(spec))
            ok = ok and kind == "good"
    return table, ok


def _table_options() -> list[tuple[str, str, AllowList]]:
    """(solver, option, allow-list) of every table option that reaches a native solver."""
    return [(name, f.name, f.metadata["allowed"]) for name in solver_names()
            for f, tp, _ in solver_class(name).Options.specs() if tp is dict and f.metadata.get("allowed")]


@st.composite
def passthrough_cases(draw):
    solver, opt, allow = draw(st.sampled_from(_table_options()))
    table, ok = draw(tables(allow))
    return solver, opt, table, ok


def test_the_fuzz_reaches_every_pass_through():
    assert ("casadi_joint", "ipopt_options") in {(s, o) for s, o, _ in _table_options()}


@settings(max_examples=150, deadline=None)
@given(case=passthrough_cases())
def test_fuzz_only_allowed_key_and_value_pairs_pass(case):
    solver, opt, table, ok = case
    if ok:
        got = make_solver(solver, **{opt: table}).options()[opt]
        assert got == table and list(got) == list(table)
        assert make_solver(solver, **{opt: json.loads(json.dumps(got))}).options()[opt] == got
    else:
        with pytest.raises(SolverError) as exc:
            make_solver(solver, **{opt: table})
        assert len(str(exc.value).splitlines()) == 1 and opt in str(exc.value)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=passthrough_cases())
def test_fuzz_the_option_flag_errors_in_one_line(case, capsys, tmp_path):
    solver, opt, table, ok = case
    if ok:
        return
    try:
        text = json.dumps(table, allow_nan=False)
    except ValueError:  # NaN and infinities are not JSON: the flag cannot carry them
        return
    code, _, err = invoke(["run", "paper_two_rings", "--solver", solver, "--probes", "1",
                           "--json", str(tmp_path / "out.json"), "-o", f"{opt}={text}"], capsys)
    one_line_error(code, err, opt)
    assert not (tmp_path / "out.json").exists()


def test_the_guarantees_page_shows_every_allow_list():
    text = (ROOT / "docs" / "guarantees.md").read_text()
    for allow in {a.solver: a for a in NATIVE_CALLS.values() if a.keys}.values():
        b, e = f"<!-- allow-list {allow.solver}: begin -->", f"<!-- allow-list {allow.solver}: end -->"
        assert text.split(b)[1].split(e)[0].strip() == allow.markdown().strip(), "regenerate the allow-list table"


def test_an_ipopt_opt_file_in_the_working_directory_is_not_read(tmp_path, monkeypatch):
    """IPOPT reads ``./ipopt.opt`` by default, with any key (``hsllib`` too): a shared directory
    holding one would set what no allow-list lets a file set."""
    log = tmp_path / "ipopt_log.txt"
    (tmp_path / "ipopt.opt").write_text(f"output_file {log}\nfile_print_level 5\n")
    monkeypatch.chdir(tmp_path)
    p = Planner("paper_two_rings", "casadi_joint", seed=0)
    p.tell(p.ask().point_mm, 0.5)
    p.ask()
    assert not log.exists()


@pytest.mark.parametrize("text", ['{"tol": 1e-6, "tol": 1e-3}', '{"print_level": 0, "print_level": 0}'])
def test_the_option_flag_refuses_a_key_given_twice(text, capsys, tmp_path):
    """Python keeps the last of two keys, other readers the first: one flag, two meanings."""
    code, _, err = invoke(["run", "paper_two_rings", "--solver", "casadi_joint", "--probes", "1",
                           "--json", str(tmp_path / "o.json"), "-o", f"ipopt_options={text}"], capsys)
    one_line_error(code, err, "ipopt_options", "twice")
    assert not (tmp_path / "o.json").exists()


@pytest.mark.parametrize("rc", ["text.usetex: True\n", "fifo"])
def test_a_matplotlibrc_in_the_working_folder_is_not_read_by_the_command_line(rc, tmp_path):
    """matplotlib reads ./matplotlibrc first: a shared folder's one made every figure run LaTeX
    (a traceback without it), and a FIFO of that name blocked the import forever."""
    import os
    import subprocess
    import sys

    if rc == "fifo":
        os.mkfifo(tmp_path / "matplotlibrc")
    else:
        (tmp_path / "matplotlibrc").write_text(rc)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("MPLBACKEND", None)
    try:
        r = subprocess.run([sys.executable, "-m", "rasec_opt", "run", "paper_two_rings", "--probes", "2",
                            "--plot", "x.png"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120, check=False)
    except subprocess.TimeoutExpired:
        pytest.fail("the command blocked on the working folder's matplotlibrc")
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "x.png").stat().st_size > 0


def test_bench_workers_do_not_read_a_matplotlibrc_fifo_in_the_working_folder(tmp_path):
    """``bench -j 2`` starts its workers by spawning: each imported matplotlib (for the phantoms'
    paths) in the working folder and blocked on a FIFO named matplotlibrc there."""
    import os
    import subprocess
    import sys

    os.mkfifo(tmp_path / "matplotlibrc")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("MPLBACKEND", None)
    try:
        r = subprocess.run([sys.executable, "-m", "rasec_opt", "bench", "paper_two_rings", "--solver", "random",
                            "--trials", "2", "--iterations", "2", "-j", "2", "--out", "o", "-q", "--no-figures"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120, check=False)
    except subprocess.TimeoutExpired:
        pytest.fail("bench's workers blocked on the working folder's matplotlibrc")
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "o" / "results.json").is_file()
