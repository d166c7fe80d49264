"""The freedom check on chosen layouts: each solver free against itself under M, N and RASEC's budgets.

    python benchmarks/freedom_check.py FAMILY SOLVER[,SOLVER...] FIRST N

Layouts (random families) or seeds (fixed problems) FIRST..FIRST+N−1 (tune on 1000 and up).
RASEC (θ = 0.5, K_d = K_β = 0.5), counted against M = 10 mm, N = 5° but not stopped by them,
sets the budgets: its mean travel and rotation on those layouts. Then each solver runs under
M, N and those budgets, and with no limits or budgets at all, paired by layout; it prints the
mean F1 of both, the mean paired difference (free − limited) ± its standard error and the
differences one by one. The check holds when the free mean is at least the limited one − 0.01.
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem

STEP = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0}
FREE = dict.fromkeys(("max_step_mm", "max_base_rotation_deg", "total_travel_mm", "total_base_rotation_deg"), math.inf)


def main() -> None:
    if len(sys.argv) != 5:
        sys.exit(__doc__.split("\n\n")[1].strip())
    fam, solvers, first, n = sys.argv[1], sys.argv[2].split(","), int(sys.argv[3]), int(sys.argv[4])
    base = load_problem(fam)
    layouts = range(first, first + n)
    P = {k: base.with_layout(k) for k in layouts}
    ras = [run_episode(P[k].with_overrides(**STEP), "rasec", seed=k, record_every_step=False,
                       solver_options={"theta": 0.5, "K_d": 0.5, "K_beta": 0.5}) for k in layouts]
    B = float(np.mean([r.final["travel_mm"] for r in ras])), float(np.mean([r.final["rotation_deg"] for r in ras]))
    print(f"# {fam} {first}..{first + n - 1}: budgets {B[0]:.1f} mm / {B[1]:.1f} deg; "
          f"RASEC F1 {np.mean([r.final['f1'] for r in ras]):.3f}", flush=True)
    for s in solvers:
        t0 = time.process_time()
        lim = [run_episode(P[k].with_overrides(**STEP, total_travel_mm=B[0], total_base_rotation_deg=B[1]), s, seed=k,
                           record_every_step=False).final["f1"] for k in layouts]
        free = [run_episode(P[k].with_overrides(**FREE), s, seed=k, record_every_step=False).final["f1"]
                for k in layouts]
        d = np.array(free) - np.array(lim)
        se = d.std(ddof=1) / math.sqrt(len(d)) if len(d) > 1 else math.nan
        print(f"{s}: limited {np.mean(lim):.3f} free {np.mean(free):.3f} free − limited {d.mean():+.3f} ± {se:.3f} "
              f"({time.process_time() - t0:.0f} s CPU)", " ".join(f"{x:+.2f}" for x in d), flush=True)


if __name__ == "__main__":
    main()
