"""Regression table: a reduced, seeded benchmark kept as a reviewed file.

``tests/test_regression/bench_table.csv`` holds 2 problems x 4 presets x 2
trials x 30 probes. A change that moves a number beyond its tolerance fails
and prints the cells that moved (expected, obtained, tolerance). To accept a
reviewed change: ``python -m pytest tests/test_regression.py --force-regen``
and commit the new file.
"""

import csv
import math
from pathlib import Path

import pytest
from pytest_regressions.common import perform_regression_check

from rasec_opt.bench import run_bench

PROBLEMS = ("paper_two_rings", "phantom_b")
PRESETS = ("rasec", "ras", "grid_exact_hybrid", "lse")
TRIALS, ITERATIONS = 2, 30

#: column -> absolute tolerance. Seeded runs are bit-for-bit reproducible on one
#: machine; the tolerances absorb BLAS/NumPy rounding across machines, which
#: can flip an argmax tie now and then and move a mean by a little.
TOLERANCES = {
    "precision_mean": 0.02, "recall_mean": 0.02, "f1_mean": 0.02, "f1_std": 0.03,
    "travel_mm_mean": 5.0, "rotation_deg_mean": 3.0, "violations": 0.5, "fallbacks": 0.5,
}
KEYS = ("problem", "solver", "trials")


def _write(rows, path: Path) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(KEYS) + list(TOLERANCES))
        for r in rows:
            w.writerow([r[k] for k in KEYS] + [f"{r[k]:.6g}" for k in TOLERANCES])


def _read(path: Path) -> list[dict]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _compare(obtained: Path, expected: Path) -> None:
    got, exp = _read(obtained), _read(expected)
    ident = lambda rows: [tuple(r[k] for k in KEYS) for r in rows]
    assert ident(got) == ident(exp), (
        f"rows differ: expected {ident(exp)}, obtained {ident(got)} (obtained table: {obtained})")
    bad = []
    for g, e in zip(got, exp):
        for col, tol in TOLERANCES.items():
            a, b = float(e[col]), float(g[col])
            if not (math.isclose(a, b, abs_tol=tol) or (math.isnan(a) and math.isnan(b))):
                bad.append(f"  {g['problem']:<16} {g['solver']:<18} {col:<18} expected {a:>10.4g}  "
                           f"obtained {b:>10.4g}  diff {b - a:+.4g}  (tolerance {tol:g})")
    assert not bad, ("benchmark table moved beyond tolerance:\n" + "\n".join(bad)
                     + f"\nobtained table: {obtained}\nreview, then accept with --force-regen")


@pytest.fixture(scope="module")
def reduced_bench():
    return run_bench(list(PROBLEMS), list(PRESETS), trials=TRIALS, iterations=ITERATIONS, jobs=1)


def test_reduced_benchmark_table(reduced_bench, datadir, original_datadir, request):
    rows = reduced_bench.rows
    assert len(rows) == len(PROBLEMS) * len(PRESETS)
    perform_regression_check(
        datadir=datadir,
        original_datadir=original_datadir,
        request=request,
        check_fn=_compare,
        dump_fn=lambda path: _write(rows, path),
        extension=".csv",
        basename="bench_table",
    )


def test_hard_limits_hold_in_reduced_benchmark(reduced_bench):
    by = {(r["problem"], r["solver"]): r for r in reduced_bench.rows}
    for prob in PROBLEMS:
        assert by[(prob, "grid_exact_hybrid")]["violations"] == 0.0
        assert by[(prob, "grid_exact_hybrid")]["fallbacks"] == 0.0
