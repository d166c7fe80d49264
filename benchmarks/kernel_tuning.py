"""Every kernel's lengths chosen by one procedure, on layouts the fixed problems never see.

    python benchmarks/kernel_tuning.py [--layouts 30] [-j 2] [--out benchmarks/results/kernel_tuning]

Procedure (the same for SE, OU, TP and SE-OU, and for both prior means):
RASEC (θ = K_d = K_β = 0.5, 60 noise-free probes) runs on the random ring
layouts ``random_rings`` with layout seeds 1000..1000+L−1 (start seed = layout
seed), for every value of the kernel's length grid below, with σ_f = 1. The
value with the highest mean F1 is chosen (ties: the first in grid order). The
fixed problems (paper_single_ring, two rings, three rings) are never run here.

Grids: SE ``l_mm``; OU ``l_mm``; TP ``R_mm`` (the paper's training-set R or a
fixed R); SE-OU ``alpha`` x ``beta`` at the paper's l₁ = 4 mm, l₂ = 3.5 mm
(its SE length is l₁/√α, its OU length l₂/β). Prior means: 0 (the paper's) and
"level" (ours).

Writes ``<out>.json`` (every setting's per-layout F1 and the choice) and
``<out>.md``; ``rasec_opt/studies/kernel_sets.py`` holds the chosen values as
the parameter set ``TUNED`` that ``rasec-opt reproduce`` uses.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rasec_opt.bench import Task, machine_info, run_tasks
from rasec_opt.presets import Preset
from rasec_opt.problem import load_problem
from rasec_opt.stats import mean_se, paired_diff

GRIDS: dict[str, list[dict]] = {
    "SE": [{"l_mm": v} for v in (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 11.0)],
    "OU": [{"l_mm": v} for v in (2.0, 4.0, 7.0, 10.0, 14.0, 20.0, 28.0)],
    "TP": [{"R_mm": "training"}] + [{"R_mm": v} for v in (35.0, 50.0, 70.7, 100.0, 141.0)],
    "SE-OU": [{"alpha": a, "beta": b} for a in (0.1, 0.25, 0.5, 1.0) for b in (0.05, 0.1, 0.25, 0.5, 1.0)],
}
PRIORS = (0.0, "level")
FIRST_SEED = 1000


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layouts", type=int, default=30)
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--out", default="benchmarks/results/kernel_tuning")
    a = ap.parse_args()
    base = load_problem("random_rings")
    seeds = list(range(FIRST_SEED, FIRST_SEED + a.layouts))
    cells, tasks = [], []
    for prior in PRIORS:
        for kernel, grid in GRIDS.items():
            for params in grid:
                pre = Preset(name="rasec", solver="rasec",
                             problem={"kernel": kernel, "kernel_params": params, "prior_mean": prior})
                cells.append((prior, kernel, params))
                tasks += [Task(base, pre, s, None, len(tasks)) for s in seeds]
    t0 = time.perf_counter()
    eps, mode = run_tasks(tasks, jobs=a.jobs)
    seconds = time.perf_counter() - t0
    L = len(seeds)
    results = []
    for c, (prior, kernel, params) in enumerate(cells):
        f1 = [e["f1"] for e in eps[c * L:(c + 1) * L]]
        m, se = mean_se(f1)
        results.append({"prior_mean": prior, "kernel": kernel, "params": params, "f1_mean": m, "f1_se": se,
                        "f1": f1})
    chosen: dict[str, dict[str, dict]] = {}
    for prior in PRIORS:
        for kernel in GRIDS:
            rows = [r for r in results if r["prior_mean"] == prior and r["kernel"] == kernel]
            best = max(rows, key=lambda r: r["f1_mean"])  # max keeps the first of equals
            chosen.setdefault(str(prior), {})[kernel] = best["params"]
    machine = machine_info()
    machine.update({"execution": mode, "seconds": seconds, "episodes": len(tasks)})
    out = {"command": f"python benchmarks/kernel_tuning.py --layouts {a.layouts} -j {a.jobs}",
           "layout_seeds": [seeds[0], seeds[-1]], "solver": "rasec", "machine": machine,
           "chosen": chosen, "results": results}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out + ".json").write_text(json.dumps(out, indent=1))
    lines = ["# Kernel lengths chosen by one procedure on random layouts", "",
             (f"`{out['command']}`: RASEC, 60 noise-free probes, random_rings layouts {seeds[0]}..{seeds[-1]} "
              f"(start seed = layout seed); {len(tasks)} episodes in {seconds:.0f} s ({mode}) on "
              f"{machine['cpu']}, {machine['cores']} cores, Python {machine['python']}, numpy {machine['numpy']}. "
              "F1 mean ± standard error over the layouts (ddof = 1); ★ = chosen (highest mean)."), ""]
    for prior in PRIORS:
        lines += [f"## prior mean = {prior}", "", "| kernel | parameters | F1 | vs chosen (paired) |", "|---|---|---|---|"]
        for kernel in GRIDS:
            rows = [r for r in results if r["prior_mean"] == prior and r["kernel"] == kernel]
            best = next(r for r in rows if r["params"] == chosen[str(prior)][kernel])
            for r in rows:
                d, se = paired_diff(r["f1"], best["f1"])
                star = " ★" if r is best else ""
                ps = ", ".join(f"{k} = {v}" for k, v in r["params"].items())
                lines.append(f"| {kernel}{star} | {ps} | {r['f1_mean']:.3f} ± {r['f1_se']:.3f} | "
                             + ("—" if r is best else f"{d:+.3f} ± {se:.3f}") + " |")
        lines.append("")
    lines += ["## best of each kernel: prior mean 0 vs level (paired over the same layouts)", "",
              "| kernel | F1, prior 0 (chosen) | F1, prior level (chosen) | level − 0 |", "|---|---|---|---|"]
    for kernel in GRIDS:
        b = {p: next(r for r in results if r["prior_mean"] == p and r["kernel"] == kernel
                     and r["params"] == chosen[str(p)][kernel]) for p in PRIORS}
        d, se = paired_diff(b["level"]["f1"], b[0.0]["f1"])
        lines.append(f"| {kernel} | {b[0.0]['f1_mean']:.3f} | {b['level']['f1_mean']:.3f} | {d:+.3f} ± {se:.3f} |")
    lines.append("")
    text = "\n".join(lines)
    Path(a.out + ".md").write_text(text)
    print(text)
    print("chosen:", json.dumps(chosen))


if __name__ == "__main__":
    main()
