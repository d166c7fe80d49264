"""Issue 8 quality study: F1, travel, rotation, step time per solver and problem.

    python benchmarks/quality_study.py [--trials 10] [--layouts 50] [--offset 0] [--limits]

Prints the machine, then the markdown table. ``--offset 1000`` evaluates on
the tuning layouts; report on offset 0.
"""

import argparse
import os
import platform
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.studies.quality import DEFAULT_SOLVERS, quality_rows, quality_table


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--layouts", type=int, default=50)
    ap.add_argument("--offset", type=int, default=0)
    ap.add_argument("--limits", action="store_true", help="hard limits M = 10 mm, N = 5 deg")
    ap.add_argument("--solvers", nargs="*", default=None, help="solver names (default: the study's set)")
    a = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
          f"python {platform.python_version()}")
    limits = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0} if a.limits else None
    solvers = a.solvers if a.solvers else DEFAULT_SOLVERS
    t0 = time.perf_counter()
    rows = quality_rows(a.trials, a.layouts, solvers, layout_offset=a.offset, limits=limits)
    print(quality_table(rows))
    print(f"\n{time.perf_counter() - t0:.0f} s total" + (" (hard limits M = 10 mm, N = 5 deg)" if limits else ""))


if __name__ == "__main__":
    main()
