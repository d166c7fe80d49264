"""How often a plain first reading of a place is a wrong one: the odds a re-probe of it would pay.

    python benchmarks/first_reading_odds.py [--solver lattice] [--rate 0.1] [--kind uniform]
        [--layouts 40] [--offset 1000]

Runs the planner with the outlier screen on, on random layouts of ``random_rings`` (60 probes,
noise σ = 0.05, the simulator's outliers of ``--kind`` at ``--rate``; the run seeds of
``benchmarks/outlier_study.py``'s default pairing). A reading is a *plain first soft* one when it
lies within 3 noise-σ (0.15 C) of the soft value and no earlier such reading lies within 8 mm; the
same for hard. Stay moves (re-probes) are not counted. It prints how many there are per episode and
which share of them the simulator made wrong: pressing such a reading again pays when that share
times the F1 a kept wrong one costs exceeds what a late probe is worth. Prints the machine and the
seconds taken.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))


def main() -> None:
    from rasec_opt.planner import Planner
    from rasec_opt.problem import load_problem

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--solver", default="lattice")
    ap.add_argument("--rate", type=float, default=0.1)
    ap.add_argument("--kind", default="uniform")
    ap.add_argument("--layouts", type=int, default=40)
    ap.add_argument("--offset", type=int, default=1000)
    a = ap.parse_args()
    t0 = time.time()
    count = {"soft": [0, 0], "hard": [0, 0]}
    for layout in range(a.offset, a.offset + a.layouts):
        seed = layout - 1000 if layout >= 1000 else layout
        p = load_problem("random_rings").with_layout(layout).with_overrides(
            noise_std=0.05, outlier_rate=a.rate, outlier_kind=a.kind)
        planner = Planner(p, a.solver, seed=seed, sensor={"outliers": "reprobe"})
        probe_seed = int(np.random.SeedSequence([seed, 7919]).generate_state(1)[0])
        probe = p.phantom.probe(seed=probe_seed, grid_lookup=(p.workspace, p.grid_softness))
        lam, gam = p.phantom.softness_inside, p.phantom.softness_outside
        tol = 0.15 * abs(lam - gam)
        seen: list[tuple[np.ndarray, float]] = []
        for _ in range(p.n_probes):
            proposal = planner.ask()
            x = np.asarray(proposal.point_mm, dtype=float)
            y = probe(x)
            planner.tell(x, y)
            if not proposal.diagnostics.get("reprobe"):
                for cls, v in (("soft", lam), ("hard", gam)):
                    if abs(y - v) <= tol and not any(
                            np.hypot(*(xx - x)) <= 8.0 and abs(yy - v) <= tol for xx, yy in seen):
                        count[cls][0] += 1
                        count[cls][1] += bool(probe.outliers[-1])
            seen.append((x, y))
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, Python "
          f"{platform.python_version()}, numpy {np.__version__}; {a.layouts} episodes in {time.time() - t0:.0f} s")
    print(f"{a.solver}, {a.kind} outliers at {a.rate:g}, layouts {a.offset}..{a.offset + a.layouts - 1}, screen on\n")
    print("| reading | per episode | wrong | share wrong |")
    print("|---|---|---|---|")
    for cls, (n, bad) in count.items():
        print(f"| plain first {cls} | {n / a.layouts:.2f} | {bad} | {bad / max(n, 1):.3f} |")


if __name__ == "__main__":
    main()
