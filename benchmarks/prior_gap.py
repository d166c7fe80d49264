"""The gap to the paper's RASEC F1, starting from the paper's own setting (m₀ = 0).

    python benchmarks/prior_gap.py [--trials 10] [--out benchmarks/results/prior_gap.md]

RASEC (60 noise-free probes, seeds 0..T−1) on the two-ring and single-ring
samples, one change at a time from the paper's setting: prior mean 0 with
α = β = 1 (SE-OU, l₁ = 4, l₂ = 3.5 mm); our default α, β; the α, β chosen for
m₀ = 0 on layouts 1000-1029 (benchmarks/kernel_tuning.py); then m₀ = h with
the default and with the α, β chosen for it. Prints F1, recall, and F1 with
the boundary grid points (S = h) left out (``f1_interior``), mean ± std (ddof = 1).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rasec_opt.bench import machine_info
from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem
from rasec_opt.stats import mean_std, paired_diff
from rasec_opt.studies.kernel_sets import TUNED

STEPS = (
    ("paper: m₀ = 0, α = β = 1", 0.0, {"alpha": 1.0, "beta": 1.0}),
    ("m₀ = 0, default α = 0.25, β = 0.5", 0.0, {}),
    ("m₀ = 0, α, β chosen for m₀ = 0", 0.0, TUNED["0.0"]["SE-OU"]),
    ("ours: m₀ = h, default α = 0.25, β = 0.5", "level", {}),
    ("m₀ = h, α, β chosen for m₀ = h", "level", TUNED["level"]["SE-OU"]),
)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--out", default="benchmarks/results/prior_gap.md")
    a = ap.parse_args()
    m = machine_info()
    lines = ["# From the paper's setting to ours: RASEC, SE-OU", "",
             (f"`python benchmarks/prior_gap.py --trials {a.trials}` on {m['cpu']}, {m['cores']} cores, "
              f"Python {m['python']}, numpy {m['numpy']}. 60 noise-free probes, seeds 0..{a.trials - 1}; "
              "mean ± std (ddof = 1). Paper: F1 0.952 (Table III, two rings), 0.951 (Table II, single ring)."), "",
             "| problem | setting | F1 | recall | F1 without boundary points | F1 − ours (paired ± SE) |",
             "|---|---|---|---|---|---|"]
    for name in ("paper_two_rings", "paper_single_ring"):
        p = load_problem(name)
        runs = []
        for label, prior, params in STEPS:
            q = p.with_overrides(prior_mean=prior, kernel_params=dict(params))
            runs.append([run_episode(q, "rasec", seed=s, record_every_step=False).final for s in range(a.trials)])
        ours = [x["f1"] for x in runs[3]]
        for (label, _, _), res in zip(STEPS, runs):
            f, r, fi = (mean_std([x[k] for x in res]) for k in ("f1", "recall", "f1_interior"))
            d, se = paired_diff([x["f1"] for x in res], ours)
            lines.append(f"| {name} | {label} | {f[0]:.3f} ± {f[1]:.3f} | {r[0]:.3f} ± {r[1]:.3f} | "
                         f"{fi[0]:.3f} ± {fi[1]:.3f} | {d:+.3f} ± {se:.3f} |")
            print(lines[-1], flush=True)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
