"""``route``'s options side by side on tuning layouts (>= 1000) of random_shapes and random_rings.

    python benchmarks/route_region_study.py [--layouts 21] [--first 1000] [--families random_shapes random_rings]
        [--variants '{}' '{"region_model": "bands"}'] [--ur5] [-j 2] [--json PATH]

Every variant (a JSON object of ``route`` options) runs the same episodes:
layouts ``first .. first + layouts - 1`` of each family (seed = layout; the
fixed problems ``two_rings``, ``three_rings``, ``oval``, ``c_groove``: their
one layout, those seeds), at
M = 10 mm, N = 5° (``--ur5``: also random_rings on the UR5, N = 0.5°) and
fixed episode budgets near RASEC's own mean consumption on these families
(docs/results.md, "Any shape": random_shapes 425 mm / 185°, random_rings
412 mm / 187°, UR5 402 mm / 18°; two rings 398 mm / 190°, three rings
405 mm / 187°, oval 464 mm / 208°, C-groove 409 mm / 165°), so the variants are compared without
running RASEC. Printed per family: mean F1 (± SE), per shape class, the
violations, the median and 90th percentile of ``route``'s step (ms) and the
wall time; for every variant after the first, its F1 less the first's on the
same episodes (mean ± SE of the paired differences, and per class).
Measurement only: choose on these layouts, report on 0..49.
"""

from __future__ import annotations

import argparse
import collections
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

SETTINGS = {
    "random_shapes": ("random_shapes", {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0,
                                        "total_travel_mm": 425.0, "total_base_rotation_deg": 185.0}),
    "random_rings": ("random_rings", {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0,
                                      "total_travel_mm": 412.0, "total_base_rotation_deg": 187.0}),
    "random_rings_ur5": ("random_rings", {"robot_model": "ur5", "max_step_mm": 10.0, "max_base_rotation_deg": 0.5,
                                          "total_travel_mm": 402.0, "total_base_rotation_deg": 18.0}),
    # fixed problems (one layout: the seed varies)
    "two_rings": ("paper_two_rings", {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0,
                                      "total_travel_mm": 398.0, "total_base_rotation_deg": 190.0}),
    "three_rings": ("paper_three_rings", {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0,
                                          "total_travel_mm": 405.0, "total_base_rotation_deg": 187.0}),
    "oval": ("oval", {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0,
                      "total_travel_mm": 464.0, "total_base_rotation_deg": 208.0}),
    "c_groove": ("c_groove", {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0,
                              "total_travel_mm": 409.0, "total_base_rotation_deg": 165.0}),
}
FIXED = {"two_rings", "three_rings", "oval", "c_groove"}


def _episode(job):
    fam, layout, opts = job
    name, over = SETTINGS[fam]
    p = load_problem(name)
    p = (p if fam in FIXED else p.with_layout(layout)).with_overrides(**over)
    t0 = time.perf_counter()
    r = run_episode(p, "route", seed=layout, solver_options=opts, record_every_step=False)
    return {"family": fam, "layout": layout, "cls": r.shape_class or "bands", "f1": float(r.final["f1"]),
            "violations": int(r.violations["any"]), "wall_s": time.perf_counter() - t0,
            "step_ms": [float(d.get("time_ms", np.nan)) for d in r.diagnostics[1:]]}


def _paired(first: list[dict], rows: list[dict]) -> str:
    """This variant's F1 less the first variant's on the same episodes: mean ± SE, and per class."""
    d = np.array([r["f1"] - q["f1"] for q, r in zip(first, rows)])
    se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
    by = collections.defaultdict(list)
    for q, r in zip(first, rows):
        by[r["cls"]].append(r["f1"] - q["f1"])
    per = ", ".join(f"{c} {np.mean(x):+.3f}" for c, x in sorted(by.items())) if len(by) > 1 else ""
    return f"against the first variant: {d.mean():+.4f} ± {se:.4f} (paired){'; ' + per if per else ''}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", type=int, default=21)
    ap.add_argument("--first", type=int, default=1000)
    ap.add_argument("--families", nargs="+", default=["random_shapes", "random_rings"], choices=sorted(SETTINGS))
    ap.add_argument("--ur5", action="store_true", help="also random_rings on the UR5")
    ap.add_argument("--variants", nargs="+", default=["{}"], help="JSON objects of route options")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    if a.first < 1000:
        raise SystemExit("--first: expected a tuning layout >= 1000 (0..49 are for reporting)")
    fams = list(a.families) + (["random_rings_ur5"] if a.ur5 else [])
    variants = [json.loads(v) for v in a.variants]
    jobs = [(f, a.first + i, v) for v in variants for f in fams for i in range(a.layouts)]
    t0 = time.time()
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(_episode, jobs, chunksize=1))
    wall = time.time() - t0
    for k, v in enumerate(variants):
        part = rows[k * len(fams) * a.layouts:(k + 1) * len(fams) * a.layouts]
        print(f"== {json.dumps(v)}")
        for f in fams:
            R = [r for r in part if r["family"] == f]
            f1 = np.array([r["f1"] for r in R])
            ms = np.concatenate([r["step_ms"] for r in R])
            print(f"  {f}: F1 {f1.mean():.3f} ± {f1.std(ddof=1) / np.sqrt(len(f1)):.3f} (n {len(f1)}), violations "
                  f"{sum(r['violations'] for r in R)}, step median {np.nanmedian(ms):.1f} ms, p90 "
                  f"{np.nanpercentile(ms, 90):.1f} ms, episode {np.mean([r['wall_s'] for r in R]):.1f} s")
            by = collections.defaultdict(list)
            for r in R:
                by[r["cls"]].append(r["f1"])
            if len(by) > 1:
                print("    " + ", ".join(f"{c} {np.mean(x):.3f}" for c, x in sorted(by.items())))
            if k:
                print("    " + _paired([r for r in rows[:len(fams) * a.layouts] if r["family"] == f], R))
    print(f"{len(rows)} episodes, {wall:.0f} s wall, -j {a.jobs}; {machine_line()}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"variants": variants, "rows": rows, "wall_s": wall}, fh)


if __name__ == "__main__":
    main()
