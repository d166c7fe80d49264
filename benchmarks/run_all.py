"""Every speed benchmark in one run; results named by the machine.

1. GP update (``bench_gp.py``): GridGP.add vs dense refit vs scikit-learn.
2. Solver step time vs grid size (51², 101², 201²) and probes (60, 300): the
   median ``ask`` time of each solver over an episode; for ``grid_exact`` the
   pruned solve against the brute-force Eq. 1 argmax (score all points, mask,
   argmax) on the same states, same run.
3. The full default ``rasec-opt bench`` with ``-j 1`` and ``-j 2`` (no figures):
   wall time, speed-up, and whether the numbers are identical.

Writes ``benchmarks/results/run_all_<host>_<date>.json`` and ``.md``.

    python benchmarks/run_all.py [--quick] [--skip-bench]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_gp

from rasec_opt.bench import TIMING_KEYS, machine_info, run_bench
from rasec_opt.phantoms import Probe
from rasec_opt.planner import Planner
from rasec_opt.problem import load_problem
from rasec_opt.solvers.grid_exact import eq1_objective

SPACINGS = {"51x51": 1.0, "101x101": 0.5, "201x201": 0.25}
LIMITS = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0}


def _brute_eq1(s, theta=0.5, K_d=0.1, K_beta=0.1) -> int:
    """Reference: score every grid point, mask the infeasible and the probed, argmax."""
    g = eq1_objective(s, np.arange(len(s.grid)), theta, K_d, K_beta)
    ok = s.feasible_mask() & ~s.probed
    return int(np.argmax(np.where(ok, g, -np.inf)))


def solver_steps(quick: bool) -> list[dict]:
    base = load_problem("paper_two_rings")
    cases = [("rasec", {}), ("grid_exact", {"K_d": 0.1, "K_beta": 0.1}), ("lse", {}), ("ei", {}),
             ("unc", {}), ("ils-ucb", {}), ("random", {}), ("evr", {})]
    rows = []
    for gname, sp in SPACINGS.items():
        for n in (60, 300):
            if quick and gname == "201x201":
                continue
            for solver, opts in cases:
                big = gname != "51x51" or n == 300
                if big and solver not in ("rasec", "grid_exact"):
                    continue  # the scoring baselines scale like rasec; evr is O(N·n²) per step
                p = base.with_overrides(workspace=type(base.workspace)((50.0, 50.0), sp), n_probes=n, **LIMITS)
                pl = Planner(p, solver, seed=0, **opts)
                probe = Probe(p.phantom, 0.0, seed=0)
                ask_ms, ref_ms, same = [], [], 0
                for t in range(n):
                    if solver == "grid_exact" and t > 0:
                        st = pl.state()
                        t0 = time.perf_counter()
                        j = _brute_eq1(st)
                        ref_ms.append(1e3 * (time.perf_counter() - t0))
                    prop = pl.ask()
                    if solver == "grid_exact" and t > 0:
                        same += int(prop.index == j)
                        ask_ms.append(prop.diagnostics["time_ms"])
                    elif t > 0:
                        ask_ms.append(prop.diagnostics["time_ms"])
                    pl.tell(prop.point_mm, probe(prop.point_mm))
                row = {"solver": solver, "grid": gname, "grid_points": len(p.grid), "probes": n,
                       "step_ms_median": float(np.median(ask_ms)), "step_ms_max": float(np.max(ask_ms))}
                if ref_ms:
                    row.update({"brute_force_ms_median": float(np.median(ref_ms)),
                                "brute_over_pruned": float(np.median(ref_ms) / np.median(ask_ms)),
                                "same_argmax_fraction": same / (n - 1)})
                rows.append(row)
                print(f"  {solver:<11} {gname:<8} n={n:<4} step {row['step_ms_median']:.3f} ms"
                      + (f"  brute force {row['brute_force_ms_median']:.3f} ms ({row['brute_over_pruned']:.1f}x),"
                         f" same argmax {100 * row['same_argmax_fraction']:.0f} %" if ref_ms else ""), flush=True)
    return rows


def full_bench() -> dict:
    out = {}
    res = {}
    for jobs in (1, 2):
        t0 = time.perf_counter()
        r = run_bench(jobs=jobs)
        out[f"j{jobs}_s"] = time.perf_counter() - t0
        res[jobs] = r
        print(f"  bench -j {jobs}: {out[f'j{jobs}_s']:.1f} s ({r.machine['episodes']} episodes)", flush=True)
    strip = lambda rs: [{k: v for k, v in row.items() if k not in TIMING_KEYS} for row in rs]
    out["speedup"] = out["j1_s"] / out["j2_s"]
    out["identical"] = strip(res[1].rows) == strip(res[2].rows)
    out["episodes"] = res[1].machine["episodes"]
    out["presets"] = sorted({row["solver"] for row in res[1].rows})
    out["cpu_s_per_preset"] = {s: float(sum(e["episode_s"] for e in res[1].episodes if e["solver"] == s))
                               for s in out["presets"]}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--skip-bench", action="store_true", help="leave out the full -j 1 / -j 2 bench")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    ap.add_argument("--blas-threads", type=int, default=1,
                    help="BLAS threads for 1. and 2. (default 1, as inside bench tasks)")
    args = ap.parse_args(argv)
    bench_gp.limit_blas(args.blas_threads)
    m = machine_info()
    try:
        from threadpoolctl import threadpool_info
        m["blas_threads"] = [i.get("num_threads") for i in threadpool_info()]
    except ImportError:
        pass
    print(f"machine: {m['host']} · {m['cpu']} · {m['cores']} cores · Python {m['python']} · numpy {m['numpy']}")
    try:
        m["load_average"] = [round(float(a), 2) for a in __import__("os").getloadavg()]
        print(f"load average at start: {m['load_average']}")
    except OSError:
        pass
    rep: dict = {"machine": m}
    print("1. GP update")
    rep["gp_update"] = bench_gp.run(quick=args.quick)["rows"]
    print(bench_gp.format_rows({"rows": rep["gp_update"]}))
    print("2. solver step time")
    rep["solver_steps"] = solver_steps(args.quick)
    if not args.skip_bench:
        print("3. full bench (defaults, no figures)")
        rep["full_bench"] = full_bench()
        fb = rep["full_bench"]
        print(f"  speed-up -j 2 vs -j 1: {fb['speedup']:.2f}x; identical numbers: {fb['identical']}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"run_all_{m['host']}_{time.strftime('%Y%m%d-%H%M%S')}"
    (out / f"{stem}.json").write_text(json.dumps(rep, indent=1))
    md = [f"# Speed benchmarks on {m['host']} ({m['cpu']}, {m['cores']} cores), {m['date']}", "",
          (f"Python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}; load average at start "
          f"{m.get('load_average')}."), "", "## GP update", "", bench_gp.format_rows({"rows": rep["gp_update"]}), "",
          "## Solver step (median ask time)", "", "| solver | grid | probes | step (ms) | brute force (ms) | ratio | same argmax |",
          "|---|---|---|---|---|---|---|"]
    for r in rep["solver_steps"]:
        bf = r.get("brute_force_ms_median")
        if bf is None:
            extra = "— | — | —"
        else:
            extra = f"{bf:.3f} | {r['brute_over_pruned']:.1f}x | {100 * r['same_argmax_fraction']:.0f} %"
        md.append(f"| {r['solver']} | {r['grid']} | {r['probes']} | {r['step_ms_median']:.3f} | {extra} |")
    if "full_bench" in rep:
        fb = rep["full_bench"]
        md += ["", "## Full bench (defaults, no figures)", "",
               (f"{fb['episodes']} episodes: -j 1 {fb['j1_s']:.1f} s, -j 2 {fb['j2_s']:.1f} s, speed-up "
               f"{fb['speedup']:.2f}x, identical numbers: {fb['identical']}.")]
    (out / f"{stem}.md").write_text("\n".join(md) + "\n")
    print(f"wrote {out / stem}.json and .md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
