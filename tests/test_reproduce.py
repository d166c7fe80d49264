import json
from pathlib import Path

from rasec_opt.cli import main
from rasec_opt.studies.kernel_sets import PAPER, PRIOR_MEANS, TUNED
from rasec_opt.studies.reproduce import PAPER_TABLE2, PAPER_TABLE3, format_report, reproduce_all

ROOT = Path(__file__).resolve().parent.parent


def test_sections_show_both_prior_means_and_the_paper_numbers():
    rep = reproduce_all(trials=2, sections=("table2", "energy"))
    priors = [p for _, p in PRIOR_MEANS]
    assert priors == [0.0, "level"]
    t2 = rep["table2"]
    for pset in ("paper", "tuned"):
        for prior in priors:
            for problem in ("paper_single_ring", "random_rings"):
                cell = [r for r in t2 if (r["params"], r["prior_mean"], r["problem"]) == (pset, prior, problem)]
                assert sorted(r["kernel"] for r in cell) == sorted(PAPER_TABLE2)
    assert all(0.0 <= r["f1"] <= 1.0 and len(r["f1_trials"]) == 2 for r in t2)
    assert {r["prior_mean"] for r in rep["energy"]} == set(priors)
    by = {(r["solver"], r["prior_mean"]): r for r in rep["energy"]}
    assert by[("rasec", "level")]["travel_reduction_pct"] > 0 and by[("rasec", 0.0)]["rotation_reduction_pct"] > 0
    text = format_report(rep)
    assert "Table II" in text and "paper 71.4 %" in text and "m₀ = 0" in text and "m₀ = h" in text
    assert "wins" in text  # the winner lines with paired standard errors


def test_table3_pairs_the_paper_rows_with_both_readings():
    assert PAPER_TABLE3["unc"][1:] == PAPER_TABLE3["evr"][1:]
    assert PAPER_TABLE3["unc"][0].startswith("EVR") and PAPER_TABLE3["evr"][0].startswith("EVR")
    assert PAPER_TABLE3["ei"][0].startswith("IE")


def test_tuned_parameter_set_is_the_tuning_benchmarks_choice():
    res = json.loads((ROOT / "benchmarks/results/kernel_tuning.json").read_text())
    assert res["chosen"] == TUNED
    assert res["layout_seeds"][0] >= 1000  # never the fixed problems' or the report's layouts
    assert PAPER["SE-OU"] == {"sigma_f": 1.0, "l1_mm": 4.0, "l2_mm": 3.5, "alpha": 1.0, "beta": 1.0}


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
