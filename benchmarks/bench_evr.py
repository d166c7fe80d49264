"""Speed and exactness of the `evr` score (expected variance reduction).

    python benchmarks/bench_evr.py [--seeds 3] [--steps 40] [--out benchmarks/results/bench_evr.md]

Runs `evr` episodes on a problem (default the two-ring sample, 51 x 51 grid)
and, at every step, times three ways of scoring all grid points:

- exact: the shipped score (FFT convolutions on the grid, all N points);
- brute: the dense posterior covariance, Σᵢ Cov(xᵢ, x)² for every x (N x N);
- top-256: the former shortcut (only the 256 highest-σ points scored).

It counts the steps where exact and brute pick different points, and where the
top-256 shortcut's pick differs from the exact argmax. Times are medians per
step, measured in this one run on this machine (single-threaded BLAS).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
from threadpoolctl import threadpool_limits

from rasec_opt.acquisition import evr_score
from rasec_opt.bench_report import machine_line
from rasec_opt.planner import Planner
from rasec_opt.problem import load_problem


def machine() -> str:
    return machine_line("BLAS 1 thread")


def brute(s) -> np.ndarray:
    gp = s.gp
    V = gp.grid_rows()
    C = gp.kernel(gp.grid) - V.T @ V
    var = s.sigma**2
    return np.minimum(np.sum(C * C, axis=0), var * var.sum()) / (var + gp.noise_var + 1e-12)


def top256(s, m: int = 256) -> np.ndarray:
    """The former shortcut: exact only for the m highest-σ points, −inf elsewhere."""
    gp = s.gp
    var = s.sigma**2
    cand = np.argsort(-var, kind="stable")[:m]
    C = gp.kernel(gp.grid, gp.grid[cand])
    V = gp.grid_rows()
    if len(V):
        C -= V.T @ V[:, cand]
    out = np.full(len(var), -np.inf)
    out[cand] = np.einsum("ij,ij->j", C, C) / (var[cand] + gp.noise_var + 1e-12)
    return out


def _pick(score, probed) -> int:
    sc = np.where(probed, -np.inf, score)
    return int(np.argmax(sc))


def _timed(f, s):
    t0 = time.perf_counter()
    v = f(s)
    return v, 1e3 * (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--problem", default="paper_two_rings")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--out", default="benchmarks/results/bench_evr.md")
    a = ap.parse_args()
    head = machine()
    print(head)
    p = load_problem(a.problem)
    t: dict[str, list[float]] = {"exact": [], "brute": [], "top256": []}
    late: dict[str, list[float]] = {"exact": [], "brute": [], "top256": []}
    steps = diff_brute = miss256 = 0
    with threadpool_limits(1):
        for seed in range(a.seeds):
            planner = Planner(p, "evr", seed=seed)
            probe = p.phantom
            for k in range(a.steps):
                prop = planner.ask()
                planner.tell(prop.point_mm, float(probe.softness(prop.point_mm[None, :])[0]))
                if k + 1 == a.steps:
                    break
                s = planner.state()
                ex, te = _timed(evr_score, s)
                br, tb = _timed(brute, s)
                tp, tt = _timed(top256, s)
                for key, v in (("exact", te), ("brute", tb), ("top256", tt)):
                    t[key].append(v)
                    if planner.n >= a.steps - 10:
                        late[key].append(v)
                i = _pick(ex, s.probed)
                steps += 1
                diff_brute += int(i != _pick(br, s.probed) and br[_pick(br, s.probed)] > br[i] * (1 + 1e-12))
                miss256 += int(_pick(tp, s.probed) != i)
    med = {k: float(np.median(v)) for k, v in t.items()}
    lines = [
        "# `evr`: exact score, step time",
        "",
        f"Machine: {head}",
        (f"`python benchmarks/bench_evr.py --seeds {a.seeds} --steps {a.steps}`: {a.problem} "
         f"(grid {p.workspace.shape[0]} x {p.workspace.shape[1]}), `evr` episodes, seeds 0..{a.seeds - 1}, "
         f"{steps} scored steps (n = 1..{a.steps - 1} probes in the GP)."),
        "",
        "| method | median ms / step | median ms, n >= " + f"{a.steps - 10} | ratio to exact |",
        "|---|---|---|---|",
    ]
    for k in ("exact", "brute", "top256"):
        lines.append(f"| {k} | {med[k]:.2f} | {np.median(late[k]):.2f} | {med[k] / med['exact']:.2f} |")
    lines += [
        "",
        f"exact vs brute force: different argmax on {diff_brute} of {steps} steps.",
        f"top-256 shortcut vs exact: different argmax on {miss256} of {steps} steps.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
