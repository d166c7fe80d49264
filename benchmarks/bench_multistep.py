"""Speed and quality of the multistep solver (prints the machine and the numbers).

    python benchmarks/bench_multistep.py [--seeds 3] [--quick]

1. Per-step time of the exact variant (H = 2, 3) and the SCP variant on the
   51 x 51 grid, planar robot, (M, N) = (10, 5), over 60-probe episodes
   (the GP holds up to n = 60 probes), pure and hybrid; the steps at n >= 50
   are reported separately ("late"). Targets: exact H=2 <= 20 ms, H=3 <= 100 ms
   typical, SCP <= 100 ms.
2. Zero constraint violations in every run.
3. SCP vs exact: planning-objective gain of the continuous polish and the
   final F1 on paired seeds.

    python benchmarks/bench_multistep.py --budget-study [--options JSON] [--problems ...]

4. How often the per-step budget binds: H = 2, 3, 4 at (M, N) = (5, 3), (10, 5),
   (20, 10), pure and hybrid, one seed per problem: steps cut short by the node
   budget (``node_capped``) and by the clock (``timed_out``), nodes per step, the
   per-step time and nodes per second. ``--options`` sets solver options for every
   run, e.g. '{"time_limit_ms": 1000, "max_nodes": null}' for a wall-clock limit.
   Run two at once to see a busy machine.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # tiny linear algebra: threads only hurt

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from rasec_opt.bench_report import machine_line
from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem


def machine() -> str:
    return machine_line()


def step_times(res) -> np.ndarray:
    return np.array([d.get("time_ms", np.nan) for d in res.diagnostics[1:]])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--problem", default="paper_two_rings")
    ap.add_argument("--M", type=float, default=10.0)
    ap.add_argument("--N", type=float, default=5.0)
    ap.add_argument("--budget-study", action="store_true", help="section 4 only")
    ap.add_argument("--options", default="{}", help="solver options for the budget study (JSON)")
    ap.add_argument("--problems", nargs="+", default=["paper_two_rings", "paper_three_rings", "random_rings"],
                    help="problems of the budget study (random_rings: layout = seed)")
    a = ap.parse_args()
    print(machine())
    if a.budget_study:
        budget_study(a.problems, json.loads(a.options), a.seeds)
        return
    p = load_problem(a.problem).with_overrides(max_step_mm=a.M, max_base_rotation_deg=a.N)
    print(f"problem {a.problem}, grid {p.workspace.shape}, (M, N) = ({a.M:g}, {a.N:g}), "
          f"{p.n_probes} probes, seeds 0..{a.seeds - 1}\n")
    configs = [
        ("grid_exact", {}),
        ("multistep", {"horizon": 2}),
        ("multistep", {"horizon": 3}),
        ("multistep", {"horizon": 2, "variant": "scp"}),
        ("multistep", {"horizon": 3, "variant": "scp"}),
    ]
    print(f"{'solver':34s} {'K':>4s} {'median':>7s} {'p90':>7s} {'max':>7s} {'late med':>8s} "
          f"{'F1':>6s} {'travel':>7s} {'viol':>4s} {'nodes med':>9s} {'ep s':>5s}")
    results: dict[tuple, list] = {}
    for K in (0.0, 0.1):
        for name, opts in configs:
            o = {**opts, "K_d": K, "K_beta": K} if name == "multistep" else {"K_d": K, "K_beta": K}
            ts, late, f1, tr, viol, nodes, eps = [], [], [], [], 0, [], []
            for seed in range(a.seeds):
                t0 = time.perf_counter()
                r = run_episode(p, name, seed=seed, solver_options=o)
                eps.append(time.perf_counter() - t0)
                st = step_times(r)
                ts.append(st[1:])  # step 1 builds the neighbour table (once per episode)
                late.append(st[49:])
                f1.append(r.final["f1"])
                tr.append(r.final["travel_mm"])
                viol += r.violations["steps"]
                nodes += [d.get("nodes", 0) for d in r.diagnostics[1:]]
                results[(name, tuple(sorted(o.items())), seed)] = r
            t = np.concatenate(ts)
            lt = np.concatenate(late)
            label = name + (" " + " ".join(f"{k}={v}" for k, v in opts.items()) if opts else "")
            print(f"{label:34s} {K:4.1f} {np.median(t):7.2f} {np.percentile(t, 90):7.2f} {t.max():7.1f} "
                  f"{np.median(lt):8.2f} {np.mean(f1):6.3f} {np.mean(tr):7.0f} {viol:4d} "
                  f"{np.median(nodes):9.0f} {np.mean(eps):5.2f}")
    print("\ntimes in ms per step (the solver's own time_ms); viol = steps over M or N, summed over seeds")

    print("\nSCP vs exact (paired seeds): planning-objective gain of the polish, final F1 difference")
    for K in (0.0, 0.1):
        for H in (2, 3):
            gains, df1, improved, fb = [], [], 0, 0
            for seed in range(a.seeds):
                ex = results[("multistep", tuple(sorted({"horizon": H, "K_d": K, "K_beta": K}.items())), seed)]
                sc = results[("multistep", tuple(sorted({"horizon": H, "variant": "scp", "K_d": K,
                                                          "K_beta": K}.items())), seed)]
                g = [d.get("scp_gain", 0.0) for d in sc.diagnostics[1:]]
                gains += g
                improved += sum(d.get("scp_status") == "improved" for d in sc.diagnostics[1:])
                fb += sum(bool(d.get("fallback")) for d in sc.diagnostics[1:])
                df1.append(sc.final["f1"] - ex.final["f1"])
            df1 = np.array(df1)
            se = df1.std(ddof=1) / np.sqrt(len(df1)) if len(df1) > 1 else float("nan")
            print(f"  H={H} K={K:g}: steps improved {improved}/{len(gains)}, mean gain {np.mean(gains):.4f} "
                  f"(objective units), fallbacks {fb}, F1(scp) − F1(exact) = {df1.mean():+.3f} ± {se:.3f}")


def budget_study(problems: list[str], options: dict, seeds: int) -> None:
    """Section 4: how often the per-step budget (nodes or clock) binds, and what a step costs."""
    print(f"budget study: options {options or 'defaults'}, problems {', '.join(problems)}, "
          f"seeds 0..{seeds - 1}, pure and hybrid (K = 0.1)\n")
    print(f"{'H':>2s} {'M, N':>7s} {'steps':>6s} {'capped':>6s} {'timed':>6s} {'nodes med':>9s} {'p99':>6s} "
          f"{'max':>6s} {'ms med':>7s} {'ms p99':>7s} {'ms max':>7s} {'nodes/s':>8s} {'gap max':>8s} probes")
    for H in (2, 3, 4):
        for M, N in ((5.0, 3.0), (10.0, 5.0), (20.0, 10.0)):
            nodes, ms, capped, timed, gaps = [], [], 0, 0, [0.0]
            trace = hashlib.sha256()
            for name in problems:
                for seed in range(seeds):
                    p = load_problem(name)
                    p = (p.with_layout(seed) if name == "random_rings" else p).with_overrides(
                        max_step_mm=M, max_base_rotation_deg=N)
                    for K in (0.0, 0.1):
                        r = run_episode(p, "multistep", seed=seed,
                                        solver_options={"horizon": H, "K_d": K, "K_beta": K, **options})
                        trace.update(np.ascontiguousarray(r.probes, dtype=np.float64).tobytes())
                        for i, d in enumerate(r.diagnostics[1:]):
                            nodes.append(d.get("nodes", 0))
                            ms.append(d.get("time_ms", np.nan) if i else np.nan)  # step 1 builds the table
                            cut = bool(d.get("node_capped")) or bool(d.get("timed_out"))
                            capped += bool(d.get("node_capped"))
                            timed += bool(d.get("timed_out"))
                            if cut:
                                gaps.append(np.inf if d.get("bound_gap") is None else d["bound_gap"])
            n, t = np.array(nodes), np.array(ms)
            big = (n >= 500) & np.isfinite(t)  # steps with a real search, not only a step's fixed cost
            rate = np.median(1e3 * n[big] / t[big]) if big.any() else np.nan
            print(f"{H:2d} {f'{M:g}, {N:g}':>7s} {len(n):6d} {capped:6d} {timed:6d} {np.median(n):9.0f} "
                  f"{np.percentile(n, 99):6.0f} {n.max():6d} {np.nanmedian(t):7.1f} {np.nanpercentile(t, 99):7.0f} "
                  f"{np.nanmax(t):7.0f} {rate:8.0f} {max(gaps):8.3g} {trace.hexdigest()[:12]}")
    print("\ncapped: steps the node budget cut short; timed: steps the clock cut short (their plan depends on "
          "the machine); times from step 2 on (step 1 builds the neighbour table); nodes/s: median over steps of "
          ">= 500 nodes; gap max: largest bound_gap of a cut step; probes: digest of the row's probe "
          "traces (two runs agree on it where the result does not depend on the machine)")


if __name__ == "__main__":
    main()
