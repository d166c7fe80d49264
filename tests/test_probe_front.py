"""benchmarks/probe_front.py: its arguments, the probes-needed reading, and a tiny run that resumes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from script_module import load_script

ROOT = Path(__file__).resolve().parents[1]


def _script():
    return load_script("benchmarks/probe_front.py")


def test_bad_arguments_are_one_line_errors(capsys):
    mod = _script()
    assert mod._args(["--probes", "90", "60"]).probes == [60, 90]
    assert mod._args([]).rings_layouts == 25
    for bad, said in ((["--probes", "60", "60"], "--probes: expected distinct"), (["--probes", "1"], "--probes"),
                      (["--families", "nope"], "--families: unknown nope"), (["--seeds", "0"], "--seeds"),
                      (["--rings-layouts", "0"], "--rings-layouts"), (["--scales", "0"], "--scales")):
        with pytest.raises(SystemExit) as e:
            mod._args(bad)
        assert e.value.code == 2
        assert said in capsys.readouterr().err


def test_probes_needed_reads_the_curve_where_it_crosses_the_bar():
    mod = _script()
    assert mod._needed([60, 90, 120], [0.80, 0.86, 0.92], 0.89) == "≈ 105"
    assert mod._needed([60, 90], [0.95, 0.96], 0.90) == "≤ 60"
    assert mod._needed([60, 90], [0.80, 0.85], 0.90) == "> 90"


def test_a_tiny_run_writes_its_tables_keeps_the_limits_and_resumes(tmp_path):
    mod = _script()
    argv = ["--probes", "6", "9", "--families", "oval", "--seeds", "1", "--scales", "2", "--out", str(tmp_path / "f")]
    mod.main(argv)
    out = json.loads((tmp_path / "f.json").read_text())
    rows = {(r["kind"], r["probes"], r["budget_scale"]): r for r in out["rows"]}
    assert set(rows) == {("rasec", 6, 1.0), ("rasec", 9, 1.0), ("route", 6, 1.0), ("route", 9, 1.0),
                         ("route", 6, 2.0), ("lattice", 6, 1.0), ("lattice", 9, 1.0)}
    assert rows[("lattice", 9, 1.0)]["lattice_probes"] == 9 and out["episodes_run"] == 5
    for k in (("route", 6, 1.0), ("route", 9, 1.0)):  # held to RASEC's consumption at the same count
        assert rows[k]["travel_mm"] <= rows[("rasec", k[1], 1.0)]["travel_mm"] + 1e-9
        assert rows[k]["violations"] == rows[k]["budget_violations"] == 0
    assert "| oval | 1 |" in (tmp_path / "f.md").read_text()
    mod.main(argv)
    assert json.loads((tmp_path / "f.json").read_text())["episodes_run"] == 0
    mod.main(["--plot", str(tmp_path / "f.json")])
    assert (tmp_path / "f.png").stat().st_size > 1000
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(SystemExit) as e:
        mod.main(["--plot", str(tmp_path / "bad.json")])
    assert e.value.code == 2


def test_the_lattice_is_mapped_by_routes_own_map():
    from rasec_opt.planner import Planner
    from rasec_opt.problem import load_problem

    mod = _script()
    p = load_problem("oval").with_overrides(n_probes=4, **mod.FREE)
    planner = Planner(p, "route", seed=0)
    for q in ((-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (0.0, 0.0)):
        planner.tell(q, 1.0)
    assert planner.map.region_map(planner.state, planner.n)[2] == "solver"
