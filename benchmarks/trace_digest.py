"""A digest of seeded episodes' traces, to show that a speed-only change leaves results bit-identical.

    python benchmarks/trace_digest.py [--seeds 10] [--solvers route route_ur5] > before.txt
    (change the code)
    python benchmarks/trace_digest.py [--seeds 10] [--solvers route route_ur5] > after.txt
    diff before.txt after.txt

For every preset, problem (two rings; random layouts with layout = seed) and
seed it runs one episode and prints the SHA-256 of every probed point, reading,
per-step travel and rotation, F1 after each probe and the final region mask
(their float64 bytes), then one digest of all of them. No timings are printed.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.episode import run_episode
from rasec_opt.presets import load_presets
from rasec_opt.problem import load_problem


def digest(res) -> str:
    h = hashlib.sha256()
    for a in (res.probes, res.step_travel_mm, res.step_rotation_deg, res.f1,
              np.asarray(res.estimate.mask, dtype=float)):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--solvers", nargs="+", default=["route", "route_ur5"], help="preset names")
    ap.add_argument("--problems", nargs="+", default=["paper_two_rings", "random_rings"])
    ap.add_argument("--outlier-rate", type=float, default=None,
                    help="the phantom's outlier_rate (default: the problem's)")
    ap.add_argument("--outlier-kind", default=None, help="the phantom's outlier_kind (default: the problem's)")
    ap.add_argument("--outliers", choices=("reprobe", "off"), default=None,
                    help="the planner's outlier screening (default: the problem's)")
    args = ap.parse_args()
    flat = {k: v for k, v in (("outlier_rate", args.outlier_rate), ("outlier_kind", args.outlier_kind))
            if v is not None}
    model = {k: v for k, v in (("outliers", args.outliers),) if v is not None}
    total = hashlib.sha256()
    for preset in load_presets(args.solvers):
        for name in args.problems:
            for seed in range(args.seeds):
                p = load_problem(name)
                if name == "random_rings":
                    p = p.with_layout(seed)
                p = preset.apply(p)
                if flat:
                    p = p.with_overrides(**flat)
                if model:
                    p = p.with_overrides(model=model)
                r = run_episode(p, preset.solver, seed=seed, solver_options=preset.options)
                d = digest(r)
                total.update(d.encode())
                print(f"{preset.name} {name} seed {seed}: {d} F1 {r.final['f1']:.6f}")
    print(f"all: {total.hexdigest()}")


if __name__ == "__main__":
    main()
