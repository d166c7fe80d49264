"""Fixed vs adaptive level h, and the GP prior mean (0 vs h), measured.

With a zero prior mean every unexplored point looks like background (μ = 0 < h),
so level-set strategies stop at the first ring they find; a prior mean at the
level makes unexplored points look like boundary, which is what they are until
probed. The adaptive level (mid-range of the data) is what a real robot uses
when λ and γ are unknown.

    python benchmarks/level_prior_study.py [--layouts 30]
"""

from __future__ import annotations

import argparse
import platform
from pathlib import Path

import numpy as np

from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem, problem_from_dict

SETTINGS = (("level", "fixed"), (0.0, "fixed"), ("level", "adaptive"), (0.0, "adaptive"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layouts", type=int, default=30)
    ap.add_argument("--out", default="benchmarks/results/level_prior_study.md")
    args = ap.parse_args()
    rnd = problem_from_dict({"name": "random_rings", "phantom": {"random": {"seed": 0}}}, source="<study>")
    sets = {
        "random layouts (2000+)": [(rnd.with_layout(2000 + i), i) for i in range(args.layouts)],
        "paper_two_rings": [(load_problem("paper_two_rings"), s) for s in range(10)],
        "paper_three_rings": [(load_problem("paper_three_rings"), s) for s in range(10)],
    }
    lines = ["# Level h and prior mean", "",
             f"Machine: {platform.node()} ({platform.machine()}), numpy {np.__version__}. 60 probes, noise-free.",
             "F1 mean ± standard error.", "",
             "| problems | solver | prior mean | level | F1 |", "|---|---|---|---|---|"]
    for name, runs in sets.items():
        for solver in ("rasec", "ras", "lse"):
            for prior, level in SETTINGS:
                f = np.array([run_episode(p.with_overrides(prior_mean=prior, level=level), solver, s).final["f1"]
                              for p, s in runs])
                row = f"| {name} | {solver} | {prior} | {level} | {f.mean():.3f} ± {f.std(ddof=1) / np.sqrt(len(f)):.3f} |"
                lines.append(row)
                print(row, flush=True)
    Path(args.out).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
