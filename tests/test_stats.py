"""One mean ± std (ddof = 1) for every table."""

import math
import re
from pathlib import Path

import numpy as np

from rasec_opt.stats import DDOF, mean_se, mean_std, paired_diff, std

PKG = Path(__file__).resolve().parent.parent / "rasec_opt"


def test_sample_std_and_paired_standard_error():
    v = [0.8, 0.9, 0.85, 0.7]
    assert DDOF == 1
    m, s = mean_std(v)
    assert m == np.mean(v) and s == np.std(v, ddof=1)
    m1, s1 = mean_std([0.5])
    assert m1 == 0.5 and math.isnan(s1)  # one trial has no std
    d, se = paired_diff([1.0, 2.0, 4.0], [0.0, 1.0, 1.0])
    assert math.isclose(d, 5 / 3) and math.isclose(se, np.std([1, 1, 3], ddof=1) / math.sqrt(3))
    assert math.isnan(mean_se([1.0])[1])
    np.testing.assert_array_equal(std(np.array([[1.0, 2.0], [3.0, 6.0]]), axis=0), [np.sqrt(2), np.sqrt(8)])


def test_no_other_module_computes_a_std():
    """Spread over trials comes only from rasec_opt.stats (no second ddof anywhere)."""
    offenders = []
    for f in PKG.rglob("*.py"):
        if f.name == "stats.py":
            continue
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if re.search(r"(\.std\(|ddof=)", line):
                offenders.append(f"{f.relative_to(PKG)}:{i}: {line.strip()}")
    assert not offenders, offenders


def test_one_trial_prints_n_1_and_gives_no_verdict():
    from rasec_opt.stats import NO_VERDICT, plus_minus, verdict

    assert plus_minus(0.873, 0.042) == "0.873 ± 0.042"
    assert plus_minus(0.873, math.nan) == plus_minus(0.873, None) == "0.873 (n = 1)"
    assert plus_minus(-0.016, math.nan, signed=True) == "-0.016 (n = 1)"
    assert plus_minus(math.nan, math.nan) == "—"
    d, se = paired_diff([0.5], [0.516])
    assert verdict(d, se) == NO_VERDICT  # was "lower": a verdict without a standard error
    assert verdict(0.1, 0.01) == "higher" and verdict(-0.1, 0.01) == "lower" and verdict(0.01, 0.01) == "no clear difference"


def _no_spread_shown(text: str) -> None:
    assert "n = 1" in text
    for bad in ("± nan", "± 0.000", "± 0.0 ", "(higher)", "(lower)"):
        assert bad not in text, bad


def test_bench_with_one_trial_prints_n_1(tmp_path, capsys):
    import json

    from rasec_opt.cli import main

    out = tmp_path / "b"
    assert main(["bench", "paper_two_rings", "--solver", "rasec", "--trials", "1", "--iterations", "3", "-q",
                 "--no-figures", "--out", str(out)]) == 0
    _no_spread_shown(capsys.readouterr().out)
    _no_spread_shown((out / "results.md").read_text())
    (row,) = json.loads((out / "results.json").read_text())
    assert row["trials"] == 1 and row["f1_std"] is None  # no std: null, not 0


def test_reproduce_with_one_trial_gives_no_verdict():
    from rasec_opt.paper import PAPER_TABLE2
    from rasec_opt.studies.reproduce import PRIOR_MEANS, format_report

    rows = []
    for _, prior in PRIOR_MEANS:
        for i, k in enumerate(PAPER_TABLE2):
            f1 = 0.9 - 0.05 * i
            rows.append({"params": "paper", "prior_mean": prior, "problem": "paper_single_ring", "kernel": k,
                         "kernel_params": {}, "f1": f1, "f1_std": mean_std([f1])[1], "f1_trials": [f1],
                         "paper_f1": PAPER_TABLE2[k]})
    text = format_report({"trials": 1, "table2": rows})
    _no_spread_shown(text)
    assert "no verdict" in text


def test_summary_table_with_one_trial_prints_n_1():
    from script_module import load_script

    mod = load_script("benchmarks/summary_table.py")
    base = {"trials": 1, "f1_mean": 0.9, "travel_mm_mean": 400.0, "rotation_deg_mean": 190.0, "violations": 0.0}
    # an older results.json stored a std of 0 for one trial: still "n = 1"
    rows = [{**base, "problem": "paper_two_rings", "solver": "rasec", "f1_std": 0.0},
            {**base, "problem": "paper_two_rings", "solver": "route", "f1_std": None}]
    text = mod.table(rows)
    assert text.count("(n = 1)") == 2 and "±" not in text.split("\n", 2)[2]
