"""The solver kit: options declared once, checked, parsed and documented from one declaration."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rasec_opt.solvers import SolverError, make_solver, solver_class, solver_names
from rasec_opt.solvers.kit import OptionError

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("name", solver_names())
def test_every_solver_declares_its_options_and_defaults_round_trip(name):
    cls = solver_class(name)
    opts = make_solver(name).options()
    assert list(opts) == cls.Options.names()
    assert make_solver(name, **opts).options() == opts
    for n, default, expected, doc in cls.Options.describe():
        assert doc and expected, f"{name}.{n}: every option has a range and a line of documentation"


@pytest.mark.parametrize("name, option, bad, text", [
    ("rasec", "theta", 1.5, "in [0, 1]"),
    ("grid_exact", "K_d", -0.1, ">= 0"),
    ("bands", "tau_mm", 0.0, "> 0"),          # once silently replaced by 1e-3
    ("bands", "y_scale", 0.0, "> 0"),         # once silently replaced by 1.0
    ("multistep", "scp_iterations", -1, ">= 0"),
    ("casadi_joint", "tol", 0.0, "> 0"),
    ("casadi_joint", "hessian", "newton", "'limited-memory'"),
    ("lattice", "split", 1, "true or false"),
    ("boundary", "candidates", 2.5, "integer"),
    ("rasec", "theta", math.nan, "in [0, 1]"),
    ("rasec", "theta", "0.5", "in [0, 1]"),
])
def test_a_bad_value_names_the_option_and_the_range(name, option, bad, text):
    with pytest.raises(SolverError) as err:
        make_solver(name, **{option: bad})
    msg = str(err.value)
    assert option in msg and text in msg and "\n" not in msg
    assert err.value.option == option


def test_unknown_option_lists_the_known_ones():
    with pytest.raises(SolverError, match=r"unknown option 'gamma'.*'theta'"):
        make_solver("rasec", gamma=1)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_range_check_is_exact(v):
    ok = math.isfinite(v) and 0.0 <= v <= 1.0
    try:
        s = make_solver("rasec", theta=v)
    except SolverError:
        assert not ok
    else:
        assert ok and s.theta == v


@pytest.mark.parametrize("name, key, text, value", [
    ("rasec", "theta", "0.25", 0.25),
    ("multistep", "horizon", "3", 3),
    ("multistep", "max_nodes", "none", None),
    ("lattice", "split", "false", False),
    ("casadi_joint", "hessian", "exact", "exact"),
    ("casadi_joint", "ipopt_options", '{"print_level": 0}', {"print_level": 0}),
])
def test_cli_text_parses_to_the_declared_type(name, key, text, value):
    assert solver_class(name).Options.parse(key, text) == value


def test_cli_text_of_the_wrong_type_is_refused():
    with pytest.raises(OptionError, match="horizon"):
        solver_class("multistep").Options.parse("horizon", "two")


def test_docs_solvers_page_is_generated_from_the_options():
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_solvers.py"), "--check"], cwd=ROOT, check=False)
    assert r.returncode == 0, "docs/solvers.md is stale: run `python docs/gen_solvers.py`"


def test_cli_lists_the_declared_options(capsys):
    from rasec_opt.cli import main

    assert main(["solvers", "grid_exact"]) == 0
    out = capsys.readouterr().out
    assert "grid_exact (constrained)" in out and "theta = 0.5" in out and "a number in [0, 1]" in out


def test_a_second_class_under_a_registered_name_is_refused(monkeypatch):
    from rasec_opt.solvers import base
    from rasec_opt.solvers.route import Route

    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))

    class Impostor(base.Solver):
        def propose(self, state):  # pragma: no cover - never built
            raise AssertionError

    with pytest.raises(SolverError) as err:
        base.register("route")(Impostor)
    msg = str(err.value)
    assert "\n" not in msg and "rasec_opt.solvers.route.Route" in msg and "Impostor" in msg
    assert solver_class("route") is Route and Route.name == "route"
    assert base.register("route")(Route) is Route  # the same class again is no conflict
