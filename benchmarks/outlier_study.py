"""Outlier study: F1 of solvers with noisy readings plus outliers, against the same runs clean.

    python benchmarks/outlier_study.py [--layouts 30] [--offset 0] [--trials 5] [-j 2]
        [--solvers lattice rasec] [--rates 0 0.05 0.1] [--kinds mixed] [--robust on off]

Every cell is the mean F1 over the episodes (60 probes, noise σ = 0.05 on a
0/1 phantom): ``--layouts`` random layouts (``random_rings``, layout seed =
offset + i, run seed i) plus ``--trials`` seeds of each fixed problem
(paper_two_rings, paper_three_rings). ``--offset 1000`` is the tuning set;
report on offset 0. Δ is the mean of the paired differences to the clean
(rate 0) run of the same episode. ``--robust off`` disables the planner's
outlier handling (the baseline). Prints the machine and the seconds taken.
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

FIXED = ("paper_two_rings", "paper_three_rings")


def _episode(args):
    import functools

    import rasec_opt.planner as planner_module
    from rasec_opt.episode import run_episode
    from rasec_opt.problem import load_problem
    from rasec_opt.screen import Screen

    name, layout, seed, solver, rate, kind, robust, noise = args
    p = load_problem(name)
    if layout is not None:
        p = p.with_layout(layout)
    p = p.with_overrides(noise_std=noise, outlier_rate=rate, outlier_kind=kind)
    kv = {}
    robust_mode = robust
    if robust not in ("default", "off", "reprobe"):  # tuning: reprobe with screen thresholds k=v,k=v
        kv = dict(item.split("=") for item in robust.split(","))
        kv = {k: type(getattr(Screen(), k))(v) for k, v in kv.items()}
        robust_mode = "reprobe"
    planner_module.Screen = functools.partial(Screen, **kv)
    opts = {} if robust_mode == "default" else {"outliers": robust_mode}
    r = run_episode(p, solver, seed=seed, record_every_step=False, planner_options=opts)
    reprobes = sum(1 for s in r.planner.steps if s.proposal.get("reprobe"))
    return args, float(r.f1[-1]), reprobes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layouts", type=int, default=30)
    ap.add_argument("--offset", type=int, default=0)
    ap.add_argument("--trials", type=int, default=5, help="seeds of each fixed problem")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--solvers", nargs="*", default=["lattice", "rasec"])
    ap.add_argument("--rates", nargs="*", type=float, default=[0.0, 0.05, 0.10])
    ap.add_argument("--kinds", nargs="*", default=["mixed"])
    ap.add_argument("--robust", nargs="*", default=["default"], help="planner outliers option(s)")
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--log", default=None, metavar="PATH",
                    help="append each finished episode as a JSON line (the table can be rebuilt from it)")
    ap.add_argument("--table", default=None, metavar="PATH", help="only print the table of a --log file")
    a = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
          f"python {platform.python_version()}, numpy {np.__version__}")
    eps = [("random_rings", a.offset + i, i) for i in range(a.layouts)]
    eps += [(n, None, s) for n in FIXED for s in range(a.trials)]
    jobs = []
    for name, layout, seed in eps:  # episode by episode, so a partial run has complete pairs
        for solver in a.solvers:
            for robust in a.robust:
                for rate in a.rates:
                    for kind in (a.kinds if rate > 0 else [a.kinds[0]]):
                        jobs.append((name, layout, seed, solver, rate, kind, robust, a.noise))
    t0 = time.perf_counter()
    if a.table:
        with open(a.table) as fh:
            out = [(tuple(r["job"]), r["f1"], r["reprobes"]) for r in map(json.loads, fh)]
    else:
        out = []
        with ProcessPoolExecutor(a.jobs) as ex:
            for k, f, n in ex.map(_episode, jobs, chunksize=1):
                out.append((k, f, n))
                if a.log:
                    with open(a.log, "a") as fh:
                        fh.write(json.dumps({"job": list(k), "f1": f, "reprobes": n}) + "\n")
    res = {tuple(k): (f, n) for k, f, n in out}
    done = [j for j in jobs if j in res]
    if len(done) < len(jobs):
        print(f"(partial: {len(done)} of {len(jobs)} episodes; cells average the episodes done in both)")
    print(f"\n{len(eps)} episodes per cell: {a.layouts} random layouts (offset {a.offset}) + "
          f"{a.trials} seeds x {', '.join(FIXED)}; noise σ = {a.noise}, 60 probes\n")
    print("| solver | outliers | rate | kind | F1 | Δ vs clean | worst Δ | re-probes | episodes |")
    print("|---|---|---|---|---|---|---|---|---|")
    for solver in a.solvers:
        for robust in a.robust:
            for rate in a.rates:
                for kind in (a.kinds if rate > 0 else [a.kinds[0]]):
                    pairs = [((n, l, s, solver, 0.0, a.kinds[0], robust, a.noise),
                              (n, l, s, solver, rate, kind, robust, a.noise)) for n, l, s in eps]
                    pairs = [(c, k) for c, k in pairs if c in res and k in res]
                    if not pairs:
                        continue
                    clean = np.array([res[c][0] for c, _ in pairs])
                    f = np.array([res[k][0] for _, k in pairs])
                    rp = np.mean([res[k][1] for _, k in pairs])
                    d = f - clean
                    print(f"| {solver} | {robust} | {rate:.2f} | {kind if rate else '-'} | {f.mean():.3f} | "
                          f"{d.mean():+.3f} | {d.min():+.3f} | {rp:.1f} | {len(pairs)} |")
    print(f"\n{time.perf_counter() - t0:.0f} s with {a.jobs} workers")


if __name__ == "__main__":
    main()
