"""The "any shape" table (``reproduce --section shapes``) with a chosen set of solvers and trials.

    python benchmarks/any_shape.py [--trials 10] [--solvers route lattice grid_exact multistep casadi_joint]
                                   [--free-solvers ...] [-j 2] [--out benchmarks/results/any_shape]

Writes ``OUT.json`` (every row, per-trial F1 included) and ``OUT.md`` (the tables
and the machine it ran on). Random families run layouts 0..5·trials−1, fixed
problems seeds 0..trials−1; see :mod:`rasec_opt.studies.shapes`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.bench import EpisodeBatch
from rasec_opt.bench_report import machine_line
from rasec_opt.config import json_text
from rasec_opt.studies.shapes import (
    SHAPE_FAMILIES,
    SHAPE_SOLVERS,
    shapes_followup,
    shapes_plan,
    shapes_rows,
    shapes_text,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--solvers", nargs="+", default=list(SHAPE_SOLVERS))
    ap.add_argument("--free-solvers", nargs="+", default=None,
                    help="the solvers of the freedom check (default: --solvers)")
    ap.add_argument("--families", nargs="+", default=None, help="problem names (default: every family)")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--out", default="benchmarks/results/any_shape")
    a = ap.parse_args()
    fams = [f for f in SHAPE_FAMILIES if a.families is None or f[0] in a.families]
    t0 = time.time()
    b = EpisodeBatch(a.trials)
    plan = shapes_plan(b, fams, tuple(a.solvers), free_solvers=a.free_solvers)
    res = b.run(jobs=a.jobs)
    later = EpisodeBatch(a.trials)
    plan = shapes_followup(plan, res, later, tuple(a.solvers))
    res.update(later.run(jobs=a.jobs))
    rows = shapes_rows(plan, res)
    wall = time.time() - t0
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json_text({"trials": a.trials, "solvers": a.solvers, "wall_s": wall,
                                                   "rows": rows}, indent=1))
    text = shapes_text(rows, a.trials)
    cmd = "python benchmarks/any_shape.py " + " ".join(sys.argv[1:])
    text += ["", f"`{cmd}`: {wall:.0f} s wall, {machine_line()}.", ""]
    out.with_suffix(".md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
