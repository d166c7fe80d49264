"""Choose the SE-OU α, β and the GP prior mean by experiment, not by assumption.

The paper fixes σ_f = 1, l₁ = 4 mm, l₂ = 3.5 mm and leaves α, β open. This
sweep runs RASEC and RAS (60 probes) on random ring layouts that none of the
shipped problems use (layout seeds 2000-2029; 1-3 bands of 20-35 x 6-12 mm,
rotated ±20°) for every (α, β, prior mean) and prints mean F1 with its
standard error. The fixed problems are reported afterwards for the chosen
setting only, so nothing is tuned on them.

    python benchmarks/alpha_beta_sweep.py [--layouts 30] [--out benchmarks/results/alpha_beta_sweep.md]
"""

from __future__ import annotations

import argparse
import itertools
import platform
import time
from pathlib import Path

import numpy as np

from rasec_opt.episode import run_episode
from rasec_opt.kernels import SEOU
from rasec_opt.problem import load_problem, problem_from_dict

ALPHAS = (0.1, 0.25, 0.5, 1.0)
BETAS = (0.05, 0.1, 0.25, 0.5, 1.0)
PRIORS = ("level", 0.0)


def random_problem():
    return problem_from_dict({"name": "random_rings", "phantom": {"random": {"seed": 0}}}, source="<sweep>")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layouts", type=int, default=30)
    ap.add_argument("--solvers", nargs="+", default=["rasec", "ras"])
    ap.add_argument("--out", default="benchmarks/results/alpha_beta_sweep.md")
    ap.add_argument("--fixed-only", action="store_true", help="only the fixed-problem table")
    args = ap.parse_args()
    base = random_problem()
    layouts = [base.with_layout(2000 + i) for i in range(args.layouts)]
    t0 = time.perf_counter()
    rows = []
    grid = [] if args.fixed_only else itertools.product(args.solvers, PRIORS, ALPHAS, BETAS)
    for solver, prior, a, b in grid:
        f1 = []
        for i, p in enumerate(layouts):
            q = p.with_overrides(kernel_params={"alpha": a, "beta": b}, prior_mean=prior)
            f1.append(run_episode(q, solver, seed=i).final["f1"])
        f1 = np.array(f1)
        rows.append((solver, prior, a, b, f1.mean(), f1.std(ddof=1) / np.sqrt(len(f1))))
        print(f"{solver:6s} prior={prior!s:5s} alpha={a:<5g} beta={b:<5g} F1 {f1.mean():.3f} ± {rows[-1][-1]:.3f}", flush=True)
    lines = [
        "# SE-OU α, β and prior mean: sweep on random layouts",
        "",
        (f"Machine: {platform.node()} ({platform.processor() or platform.machine()}), "
        f"Python {platform.python_version()}, numpy {np.__version__}; {time.perf_counter() - t0:.0f} s."),
        (f"{args.layouts} random layouts (seeds 2000-{1999 + args.layouts}), one seeded start each, 60 probes, "
        "noise-free, σ_f = 1, l₁ = 4 mm, l₂ = 3.5 mm. F1 mean ± standard error."),
        "",
        "| solver | prior mean | α | β | F1 |",
        "|---|---|---|---|---|",
    ]
    for solver, prior, a, b, m, se in sorted(rows, key=lambda r: (r[0], -r[4])):
        lines.append(f"| {solver} | {prior} | {a:g} | {b:g} | {m:.3f} ± {se:.3f} |")
    lines.append("")
    lines.append("Chosen setting (the package default), on the fixed problems (10 seeds):")
    lines.append("")
    d = SEOU()
    lines.append(f"| problem | solver | F1 (default α={d.alpha:g}, β={d.beta:g}, prior = level) | F1 (α=β=1, prior 0) |")
    lines.append("|---|---|---|---|")
    for name in ("paper_single_ring", "paper_two_rings", "paper_three_rings"):
        p = load_problem(name)
        for solver in args.solvers:
            ours = np.mean([run_episode(p, solver, s).final["f1"] for s in range(10)])
            q = p.with_overrides(kernel_params={"alpha": 1.0, "beta": 1.0}, prior_mean=0.0)
            naive = np.mean([run_episode(q, solver, s).final["f1"] for s in range(10)])
            lines.append(f"| {name} | {solver} | {ours:.3f} | {naive:.3f} |")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
