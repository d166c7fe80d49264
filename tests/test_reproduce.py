import json

from rasec_opt.cli import main
from rasec_opt.studies.reproduce import PAPER_TABLE2, format_report, reproduce_all


def test_sections_have_the_schema_and_paper_numbers():
    rep = reproduce_all(trials=2, sections=("table2", "energy"))
    assert sorted(r["kernel"] for r in rep["table2"]) == sorted(PAPER_TABLE2)
    assert all(0.0 <= r["f1"] <= 1.0 for r in rep["table2"])
    ras, rasec = rep["energy"]
    assert (ras["solver"], rasec["solver"]) == ("ras", "rasec")
    assert rasec["travel_reduction_pct"] > 0 and rasec["rotation_reduction_pct"] > 0
    text = format_report(rep)
    assert "Table II" in text and "paper 71.4 %" in text


def test_constrained_rows_count_penalty_violations(tmp_path):
    out = tmp_path / "rep.json"
    assert main(["reproduce", "--trials", "1", "--section", "constrained", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["constrained"]
    keys = {"solver", "robot", "max_step_mm", "max_base_rotation_deg", "f1", "travel_mm", "rotation_deg", "violations"}
    assert all(keys <= set(r) for r in rows)
    assert {r["robot"] for r in rows} == {"planar", "ur5"}
    assert all(r["violations"] == 0 for r in rows if r["solver"] == "grid_exact")
    tight = [r for r in rows if r["solver"] == "ras" and r["max_step_mm"] == 5.0]
    assert all(r["violations"] > 0 for r in tight)
