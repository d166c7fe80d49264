"""Recorded sessions offline: the readings CSV, Planner.from_readings and `rasec-opt estimate`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rasec_opt import Planner, PlannerError, load_problem, run_episode
from rasec_opt.cli import main
from rasec_opt.readings import ReadingsError, read_readings


def _csv(path, rows, header="x_mm,y_mm,value", sep=","):
    path.write_text(header + "\n" + "\n".join(sep.join(str(a) for a in r) for r in rows) + "\n")
    return path


def test_estimate_of_a_recorded_episode_is_the_episode_s_map(tmp_path):
    p = load_problem("paper_two_rings")
    res = run_episode(p, "lattice", seed=3, n_probes=30)
    path = _csv(tmp_path / "r.csv", res.probes.tolist())
    again = Planner.from_readings(p, path, solver="lattice")
    np.testing.assert_array_equal(again.region_mask(), res.planner.region_mask())
    assert again.estimate().incision.to_dict() == res.estimate.incision.to_dict()
    code = main(["estimate", str(path), "--problem", "paper_two_rings", "--solver", "lattice",
                 "--json", str(tmp_path / "e.json")])
    assert code == 0
    d = json.loads((tmp_path / "e.json").read_text())
    assert d["f1"] == pytest.approx(res.final["f1"]) and d["incision"] == res.estimate.incision.to_dict()
    assert np.array(d["map"]["soft"]).ravel().tolist() == res.planner.region_mask().tolist()


def test_formats_read_alike(tmp_path):
    rows = [(-3.0, 2.5, 0.1, 2.0), (4.0, -1.0, 0.9, 1.0)]
    plain = read_readings(_csv(tmp_path / "a.csv", rows, "x_mm,y_mm,value,timestamp"))
    bom = tmp_path / "b.csv"
    body = "\n".join(";".join(map(str, r)) for r in rows)
    bom.write_bytes(b"\xef\xbb\xbf" + f"x (mm);y [mm];reading;time\nmm;mm;kPa;s\n{body}\n".encode())
    other = read_readings(bom)
    for r in (plain, other):  # sorted by timestamp
        assert r.points_mm.tolist() == [[4.0, -1.0], [-3.0, 2.5]] and r.values.tolist() == [0.9, 0.1]
    assert other.lines == [4, 3]


@pytest.mark.parametrize("text, where", [
    ("x_mm,y_mm,value\n1,2,nan\n", "line 2: value: expected a finite number"),
    ("x_mm,y_mm,value\n1,2,3\n30,2,1\n", "line 3: point_mm: [30.0, 2.0] mm is outside the workspace"),
    ("x_mm,y_mm\n1,2\n", "line 1: missing column 'value'"),
    ("x_mm,y_mm,value,y_mm\n1,2,3,4\n", "line 1: duplicate column 'y_mm'"),
    ("x_mm,y_mm,value\n1,2\n", "line 2: expected 3 fields"),
    ("x_mm;y_mm;value\n1,5;2;3\n", "line 2: x_mm: expected a number, got '1,5' (a decimal comma"),
    ("x (m),y (m),value\n1,2,3\n", "coordinates must be in mm"),
    ("x_mm,y_mm,value\nm,m,kPa\n1,2,3\n", "line 2: units row: coordinates must be in mm"),
    ("x_mm,y_mm,value\n", "no readings"),
])
def test_bad_rows_are_refused_naming_the_line(tmp_path, capsys, text, where):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    assert main(["estimate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and where in err and str(path) in err


def test_array_readings_and_errors():
    pl = Planner.from_readings({"model": {"level": 0.5}}, np.array([[0, 0, 0.0], [3, 0, 1.0], [6, 0, 1.0]]))
    assert pl.n == 3 and pl.travel_mm == 6.0
    with pytest.raises(PlannerError, match=r"readings\[1\]: value: expected a finite number"):
        Planner.from_readings({"model": {"level": 0.5}}, [[0, 0, 0.0], [1, 1, float("nan")]])
    with pytest.raises(ReadingsError):
        read_readings(__file__)  # not a readings file: no x_mm column
