"""``route`` against its targets: F1 at RASEC's own energy, under hard limits and budgets.

    python benchmarks/bench_route.py [--trials 10] [--layouts 50] [--heldout 30] [-j 2] [--json PATH]

For every case, RASEC (θ = K_d = K_β = 0.5) runs first under the same robot
and limits, unbudgeted; its mean travel and rotation over the case's episodes
become ``route``'s hard episode budgets, measured in the same run. Then
``route`` runs with those budgets (same seeds, same layouts, paired), and
with probe noise σ = 0.1 at the same budgets. Prints the machine, a table of
the targets with the measured values, and the median ``route`` step time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem

PLANAR = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0}
UR5 = {"robot_model": "ur5", "max_step_mm": 10.0, "max_base_rotation_deg": 0.5}
RASEC = {"theta": 0.5, "K_d": 0.5, "K_beta": 0.5}


def _episode(job):
    name, over, seed, layout, solver, opts = job
    p = load_problem(name)
    if layout is not None:
        p = p.with_layout(layout)
    p = p.with_overrides(**over)
    r = run_episode(p, solver, seed=seed, solver_options=opts, record_every_step=False)
    v = r.violations
    return {"f1": r.final["f1"], "travel_mm": r.final["travel_mm"], "rotation_deg": r.final["rotation_deg"],
            "violations": int(v["any"]), "step_ms": [float(a) for a in r.step_ms[1:]],
            "pan_max_deg": (float(np.abs(np.diff(r.joints_deg[:, 0])).max()) if r.joints_deg is not None else None)}


def _runs(pool, name, over, seeds, layouts, solver, opts):
    jobs = [(name, over, s, lay, solver, opts) for s, lay in zip(seeds, layouts)]
    return list(pool.map(_episode, jobs)) if pool else [_episode(j) for j in jobs]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=10, help="seeds on the fixed problems")
    ap.add_argument("--layouts", type=int, default=50, help="random layouts 0..n-1")
    ap.add_argument("--heldout", type=int, default=30, help="random layouts 5000..5000+n-1")
    ap.add_argument("--ur5-layouts", type=int, default=50)
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
          f"python {platform.python_version()}, {a.jobs} worker(s)", flush=True)
    T = list(range(a.trials))
    cases = [  # label, problem, overrides, seeds, layouts, target, noise check
        ("two rings", "paper_two_rings", PLANAR, T, [None] * len(T), 0.95, True),
        ("three rings", "paper_three_rings", PLANAR, T, [None] * len(T), 0.93, True),
        (f"random 0..{a.layouts - 1}", "random_rings", PLANAR, list(range(a.layouts)), list(range(a.layouts)),
         0.92, True),
        (f"random 5000..{5000 + a.heldout - 1}", "random_rings", PLANAR, list(range(5000, 5000 + a.heldout)),
         list(range(5000, 5000 + a.heldout)), 0.92, False),
        ("UR5 two rings", "paper_two_rings", UR5, T, [None] * len(T), 0.93, False),
        (f"UR5 random 0..{a.ur5_layouts - 1}", "random_rings", UR5, list(range(a.ur5_layouts)),
         list(range(a.ur5_layouts)), 0.90, False),
        ("phantom_a (17 probes)", "phantom_a", PLANAR, T, [None] * len(T), 0.80, False),
        ("phantom_b (40 probes)", "phantom_b", PLANAR, T, [None] * len(T), 0.85, False),
    ]
    pool = ProcessPoolExecutor(a.jobs) if a.jobs > 1 else None
    t0 = time.perf_counter()
    rows, ms = [], []
    for label, name, over, seeds, layouts, target, noisy in cases:
        ras = _runs(pool, name, over, seeds, layouts, "rasec", RASEC)
        bt = float(np.mean([e["travel_mm"] for e in ras]))
        br = float(np.mean([e["rotation_deg"] for e in ras]))
        bud = {**over, "total_travel_mm": bt, "total_base_rotation_deg": br}
        rt = _runs(pool, name, bud, seeds, layouts, "route", {})
        ms += [m for e in rt for m in e["step_ms"]]
        row = {"case": label, "target": target, "budget_travel_mm": bt, "budget_rotation_deg": br,
               "rasec_f1": float(np.mean([e["f1"] for e in ras])),
               "rasec_violations": int(sum(e["violations"] for e in ras)),
               "f1": float(np.mean([e["f1"] for e in rt])), "f1_std": float(np.std([e["f1"] for e in rt], ddof=1)),
               "travel_mm": float(np.mean([e["travel_mm"] for e in rt])),
               "rotation_deg": float(np.mean([e["rotation_deg"] for e in rt])),
               "violations": int(sum(e["violations"] for e in rt)), "n": len(rt)}
        if rt[0]["pan_max_deg"] is not None:
            row["pan_max_deg"] = max(e["pan_max_deg"] for e in rt)
        if noisy:
            rn = _runs(pool, name, {**bud, "noise_std": 0.1}, seeds, layouts, "route", {})
            row["f1_noise"] = float(np.mean([e["f1"] for e in rn]))
            row["violations"] += int(sum(e["violations"] for e in rn))
        rows.append(row)
        print(f"  {label}: done ({time.perf_counter() - t0:.0f} s)", flush=True)
    if pool:
        pool.shutdown()
    print("\n| case | n | RASEC F1 | budget (RASEC's use) | route F1 ± std | target | met | σ = 0.1 F1 (drop) "
          "| route travel / rotation | violations (route, RASEC) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        noise = (f"{r['f1_noise']:.3f} ({r['f1'] - r['f1_noise']:+.3f})" if "f1_noise" in r else "—")
        print(f"| {r['case']} | {r['n']} | {r['rasec_f1']:.3f} | {r['budget_travel_mm']:.0f} mm / "
              f"{r['budget_rotation_deg']:.1f}° | {r['f1']:.3f} ± {r['f1_std']:.3f} | ≥ {r['target']:.2f} | "
              f"{'yes' if r['f1'] >= r['target'] else 'NO'} | {noise} | {r['travel_mm']:.0f} / "
              f"{r['rotation_deg']:.1f} | {r['violations']}, {r['rasec_violations']} |")
    print(f"\nroute step: median {np.median(ms):.1f} ms, 90th percentile {np.percentile(ms, 90):.1f} ms "
          f"over {len(ms)} steps (ask time, shared machine)")
    print(f"{time.perf_counter() - t0:.0f} s total")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"rows": rows, "step_ms_median": float(np.median(ms))}, fh, indent=1)


if __name__ == "__main__":
    main()
