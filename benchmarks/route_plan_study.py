"""Where ``route``'s probes and budgets go, per phase and per band count, on tuning layouts (>= 1000).

    python benchmarks/route_plan_study.py [--variants planar ur5] [--first 1000] [--layouts 40]
                                          [--options '{"pin_share": 0.5}'] [-j 2]

For each variant (planar: M = 10 mm, N = 5°; ur5: M = 10 mm, N = 0.5° of
shoulder pan, checked on the IK joints), RASEC (θ = K_d = K_β = 0.5) first
runs on random layouts ``first .. first + layouts - 1`` (seed = layout); its
mean travel and rotation there become ``route``'s hard budgets, measured in
the same run, as in ``bench_route.py``. Then ``route`` runs with
``--options`` and prints: F1 overall and by the layout's number of bands,
the violations, the travel and rotation used against the budgets, and for
every phase (``tour``, ``explore``, ``extend``, ``pin``, ``stay``) the mean
probes, travel (mm) and rotation (deg) per episode, overall and by band count.
Measurement only; use it on layouts >= 1000 (the report layouts are 0..49 and
5000..5029).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.bench_report import machine_line
from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem

VARIANTS = {"planar": {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0},
            "ur5": {"robot_model": "ur5", "max_step_mm": 10.0, "max_base_rotation_deg": 0.5}}
RASEC = {"theta": 0.5, "K_d": 0.5, "K_beta": 0.5}


def _episode(job):
    over, layout, solver, opts = job
    p = load_problem("random_rings").with_layout(layout).with_overrides(**over)
    r = run_episode(p, solver, seed=layout, solver_options=opts, record_every_step=False)
    phase = [d.get("phase") or "start" for d in r.diagnostics]
    per = {}
    for k in set(phase):
        m = np.array([q == k for q in phase])
        per[k] = [int(m.sum()), float(r.step_travel_mm[m].sum()), float(r.step_rotation_deg[m].sum())]
    return {"f1": r.final["f1"], "travel_mm": r.final["travel_mm"], "rotation_deg": r.final["rotation_deg"],
            "violations": int(r.violations["any"]), "bands": len(p.phantom.regions), "phases": per}


def _phases(rows) -> str:
    acc: dict[str, np.ndarray] = {}
    for e in rows:
        for k, v in e["phases"].items():
            acc[k] = acc.get(k, np.zeros(3)) + np.array(v) / len(rows)
    return ", ".join(f"{k} {v[0]:.1f} probes / {v[1]:.0f} mm / {v[2]:.1f}°" for k, v in sorted(acc.items()))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=["planar", "ur5"])
    ap.add_argument("--first", type=int, default=1000, help="first layout (use >= 1000 for tuning)")
    ap.add_argument("--layouts", type=int, default=40)
    ap.add_argument("--options", default="{}", help="route's options as JSON")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    a = ap.parse_args()
    opts = json.loads(a.options)
    print(machine_line(f"{a.jobs} worker(s)"), flush=True)
    layouts = range(a.first, a.first + a.layouts)
    pool = ProcessPoolExecutor(a.jobs) if a.jobs > 1 else None
    run = (lambda jobs: list(pool.map(_episode, jobs))) if pool else (lambda jobs: [_episode(j) for j in jobs])
    for v in a.variants:
        t0 = time.perf_counter()
        over = VARIANTS[v]
        ras = run([(over, lay, "rasec", RASEC) for lay in layouts])
        bt = float(np.mean([e["travel_mm"] for e in ras]))
        br = float(np.mean([e["rotation_deg"] for e in ras]))
        rt = run([({**over, "total_travel_mm": bt, "total_base_rotation_deg": br}, lay, "route", opts)
                  for lay in layouts])
        f1, nb = np.array([e["f1"] for e in rt]), np.array([e["bands"] for e in rt])
        by = ", ".join(f"{k} band(s) {f1[nb == k].mean():.3f} (n={int((nb == k).sum())})" for k in sorted(set(nb)))
        print(f"\n{v}, layouts {a.first}..{a.first + a.layouts - 1}, options {opts}: route F1 {f1.mean():.4f} "
              f"(RASEC {np.mean([e['f1'] for e in ras]):.4f}); {by}")
        print(f"  violations {sum(e['violations'] for e in rt)}; used {np.mean([e['travel_mm'] for e in rt]):.0f} of "
              f"{bt:.0f} mm, {np.mean([e['rotation_deg'] for e in rt]):.1f} of {br:.1f}°")
        print(f"  phases per episode: {_phases(rt)}")
        for k in sorted(set(nb)):
            print(f"    {k} band(s): {_phases([e for e, n in zip(rt, nb) if n == k])}")
        print(f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    if pool:
        pool.shutdown()


if __name__ == "__main__":
    main()
