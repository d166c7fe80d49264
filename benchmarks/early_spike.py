"""One spike among the first readings: F1 with it against the same episode without it.

    python benchmarks/early_spike.py [--solver rasec] [--layouts 20] [--at 1] [--size 5]
        [--level adaptive|fixed]

Each episode is a random layout (layout seed 1000 + i, run seed the same), 60 probes, noise
σ = 0.05, the screen on (``outliers = "reprobe"``). In the spiked run, reading number ``--at``
(0-based) has ``--size`` · C added (C = 1, the phantom's contrast); every other reading is the
clean run's. Prints the mean paired ΔF1, the worst one and how many episodes lose more than
0.2, then the machine and the seconds taken.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))


def f1_of(p, solver: str, seed: int, at: int | None, size: float) -> float:
    from rasec_opt.metrics import prf1
    from rasec_opt.planner import Planner

    pl = Planner(p, solver, seed=seed)
    probe = p.phantom.probe(seed=seed, grid_lookup=(p.workspace, p.grid_softness))
    for t in range(p.n_probes):
        x = pl.ask().point_mm
        y = probe(x)
        pl.tell(x, y + size if t == at else y)
    return float(prf1(pl.region_mask(), p.truth_mask)[2])


def main() -> None:
    from rasec_opt.problem import load_problem

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solver", default="rasec")
    ap.add_argument("--layouts", type=int, default=20)
    ap.add_argument("--at", type=int, default=1, help="which reading spikes (0-based)")
    ap.add_argument("--size", type=float, default=5.0, help="the spike, in units of the contrast C")
    ap.add_argument("--level", default="adaptive", choices=["adaptive", "fixed"])
    a = ap.parse_args()
    t0 = time.time()
    d = []
    for i in range(a.layouts):
        p = load_problem("random_rings").with_layout(1000 + i).with_overrides(noise_std=0.05, outliers="reprobe")
        if a.level == "adaptive":
            p = p.with_overrides(model={"level": "adaptive"})
        d.append(f1_of(p, a.solver, 1000 + i, a.at, a.size) - f1_of(p, a.solver, 1000 + i, None, 0.0))
    d = np.asarray(d)
    print(f"{a.solver}, level {a.level}, spike {a.size:+g}C as reading {a.at} (0-based), {a.layouts} layouts: "
          f"ΔF1 {d.mean():+.3f} ± {d.std(ddof=1) / np.sqrt(len(d)):.3f}, worst {d.min():+.3f}, "
          f"{int(np.sum(d < -0.2))} lose more than 0.2")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cpus, Python {platform.python_version()}; "
          f"{time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
