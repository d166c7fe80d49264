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
    assert mean_std([0.5]) == (0.5, 0.0)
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
