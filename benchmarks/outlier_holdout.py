"""Hold-out outlier patterns: F1 lost to bad readings the screen was never tuned on.

    python benchmarks/outlier_holdout.py [--layouts 20] [--offset 9000] [-j 2]
        [--solvers lattice rasec route] [--rates 0.05 0.1] [--kinds uniform saturate slip double]
        [--screen off reprobe] [--level fixed|adaptive] [--robot planar|ur5] [--soft-when high|low]

The screen's rules were chosen on ``benchmarks/outlier_study.py``'s own outlier
model; these patterns were written separately, to check them on cases they
were not made for. Each episode is a random layout of ``random_rings``
(layout seed = run seed), 60 probes, a 0/1 phantom with Gaussian noise σ
(``--noise``, default 0.05). The readings are made here, not by the
simulator, and a bad reading replaces the clean one (C = 1 the contrast):

- ``uniform``: an arbitrary in-range value, uniform in [0, 1];
- ``saturate``: the sensor pegged at its top, 1.5 (the same value every time);
- ``slip``: half a contact, the mean of the clean reading and the other class, ± 0.02;
- ``double``: two bad readings in a row (so the re-probe of the first is bad too),
  each uniform in [0, 1]; pairs start with probability rate / 2;
- ``heavy``: heavy-tailed noise, a Cauchy draw of scale 0.5 added;
- ``step``: no bad readings, but the sensor's zero steps by +0.3 after a random probe
  (10th to 49th) and stays there.

With ``--soft-when low`` the sensor reads 40 − 25·S (a hardness sensor). ``Δ`` is the
mean paired difference to the same layout's clean run with the same screen setting
(the clean noise stream is the same), ± its standard error; the last column is the
difference to the clean run with the screen off, ± its standard error (on the clean rows: what the
screen costs on clean readings), and the re-probes (stay moves) per episode. ``--rates`` with
no value runs the clean episodes only.
Prints the machine and the seconds taken.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

KINDS = ("uniform", "saturate", "slip", "double", "heavy", "step")


class Corrupt:
    """The bad readings of one episode (module docstring), on softness readings S in [0, 1]."""

    def __init__(self, kind: str, rate: float, seed: int):
        self.kind, self.rate = kind, rate
        self.rng = np.random.default_rng([seed, 12])
        self.left = 0
        self.t = 0
        self.step_at = int(self.rng.integers(10, 50))

    def __call__(self, clean: float) -> tuple[float, bool]:
        rng, kind, rate = self.rng, self.kind, self.rate
        self.t += 1
        if kind == "step":
            return clean + (0.3 if self.t > self.step_at else 0.0), False
        if kind == "double":
            if self.left or rng.random() < rate / 2:
                self.left = 0 if self.left else 1
                return float(rng.uniform(0.0, 1.0)), True
            return clean, False
        if rng.random() >= rate:
            return clean, False
        if kind == "uniform":
            return float(rng.uniform(0.0, 1.0)), True
        if kind == "saturate":
            return 1.5, True
        if kind == "slip":
            other = 0.0 if clean >= 0.5 else 1.0
            return 0.5 * clean + 0.5 * other + float(rng.normal(0.0, 0.02)), True
        if kind == "heavy":
            return clean + 0.5 * float(rng.standard_cauchy()), True
        raise ValueError(f"--kinds: unknown kind {kind!r}; expected one of {list(KINDS)}")


def episode(job: tuple) -> tuple[tuple, float]:
    from rasec_opt.metrics import prf1
    from rasec_opt.planner import Planner
    from rasec_opt.problem import load_problem

    layout, solver, rate, kind, screen, level, robot, soft_when, noise = job
    a, b = (40.0, -25.0) if soft_when == "low" else (0.0, 1.0)  # the sensor reads a + b·S
    p0 = load_problem("random_rings").with_layout(layout)
    S = (p0.grid_softness - p0.phantom.softness_outside) / (p0.phantom.softness_inside - p0.phantom.softness_outside)
    over = {"outliers": screen, "level": level, "soft_when": soft_when,
            "phantom": {"noise_std": 0.0, "outlier_rate": 0.0, "softness_inside": a + b, "softness_outside": a}}
    if robot == "ur5":
        over.update(robot_model="ur5", max_step_mm=10.0, max_base_rotation_deg=0.5)
    p = p0.with_overrides(**over)
    planner = Planner(p, solver, seed=layout)
    noise_rng = np.random.default_rng([layout, 11])
    bad = Corrupt(kind, rate, layout) if kind != "clean" else None
    reprobes = 0
    for _ in range(p.n_probes):
        proposal = planner.ask()
        x = proposal.point_mm
        reprobes += bool(proposal.diagnostics.get("reprobe"))
        y = float(S[p.workspace.nearest_index(np.asarray(x, dtype=float))]) + float(noise_rng.normal(0.0, noise))
        if bad is not None:
            y, _ = bad(y)
        planner.tell(x, a + b * y)
    return job, (float(prf1(planner.region_mask(), p.truth_mask)[2]), reprobes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--layouts", type=int, default=20)
    ap.add_argument("--offset", type=int, default=9000)
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--solvers", nargs="*", default=["lattice", "rasec", "route"])
    ap.add_argument("--rates", nargs="*", type=float, default=[0.05, 0.1])
    ap.add_argument("--kinds", nargs="*", default=list(KINDS[:4]), choices=KINDS)
    ap.add_argument("--screen", nargs="*", default=["off", "reprobe"], choices=["off", "reprobe"])
    ap.add_argument("--level", default="fixed", choices=["fixed", "adaptive"])
    ap.add_argument("--robot", default="planar", choices=["planar", "ur5"])
    ap.add_argument("--soft-when", default="high", choices=["high", "low"])
    ap.add_argument("--noise", type=float, default=0.05)
    a = ap.parse_args()
    layouts = range(a.offset, a.offset + a.layouts)
    rest = (a.level, a.robot, a.soft_when, a.noise)
    cells = [(s, r, 0.0, "clean") for s in a.solvers for r in a.screen]
    cells += [(s, r, rate, k) for s in a.solvers for r in a.screen for rate in a.rates for k in a.kinds
              if not (k == "step" and rate != a.rates[0])]
    jobs = [(lay, s, rate, k, r, *rest) for s, r, rate, k in cells for lay in layouts]
    jobs += [(lay, s, 0.0, "clean", "off", *rest) for s in a.solvers for lay in layouts if "off" not in a.screen]
    t0 = time.time()
    with ProcessPoolExecutor(a.jobs) as ex:
        done = dict(ex.map(episode, jobs, chunksize=2))
    f1 = {k: v[0] for k, v in done.items()}
    stays = {k: v[1] for k, v in done.items()}
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, Python "
          f"{platform.python_version()}, numpy {np.__version__}; {len(jobs)} episodes in {time.time() - t0:.0f} s "
          f"with {a.jobs} workers")
    print(f"layouts {a.offset}..{a.offset + a.layouts - 1} of random_rings, 60 probes, noise σ = {a.noise}, "
          f"level {a.level}, robot {a.robot}, soft reads {a.soft_when}\n")
    print("| solver | screen | rate | kind | F1 | Δ vs clean | ± SE | Δ vs clean, screen off | re-probes |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s, r, rate, k in cells:
        f = np.array([f1[(lay, s, rate, k, r, *rest)] for lay in layouts])
        clean = np.array([f1[(lay, s, 0.0, "clean", r, *rest)] for lay in layouts])
        off = np.array([f1[(lay, s, 0.0, "clean", "off", *rest)] for lay in layouts])
        d = f - clean
        se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
        se_off = (f - off).std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
        print(f"| {s} | {r} | {rate:.2f} | {'-' if k == 'clean' else k} | {f.mean():.3f} | {d.mean():+.3f} | "
              f"{se:.3f} | {np.mean(f - off):+.3f} ± {se_off:.3f} | "
              f"{np.mean([stays[(lay, s, rate, k, r, *rest)] for lay in layouts]):.2f} |")


if __name__ == "__main__":
    main()
