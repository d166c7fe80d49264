"""ask() + tell() time per probe: grid_exact on the 51 x 51 grid (target <= 2 ms).

Runs paper_two_rings with M = 10 mm, N = 5 deg for 500 probes and prints the
median and 90th percentile per phase of the session (probes 1-60, 61-200,
201-500): the Planner's default (BLAS limited to one thread inside ask/tell,
when threadpoolctl is installed), BLAS's own threading, and with a state file
(atomic JSON write per tell, with and without fsync).

    python benchmarks/bench_planner.py [--probes 500] [--solver grid_exact]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rasec_opt import Planner, SessionOptions, load_problem
from rasec_opt.bench_report import machine_line
from rasec_opt.phantoms import Probe

PHASES = ((0, 60), (60, 200), (200, 500))


def machine() -> str:
    return machine_line()


def session(problem, solver: str, probes: int, state_path=None, **kw) -> tuple[np.ndarray, np.ndarray]:
    planner = Planner(problem, solver, seed=0, session=SessionOptions(state_path=state_path, **kw))
    probe = Probe(problem.phantom, 0.0, seed=0)
    ask = np.zeros(probes)
    tell = np.zeros(probes)
    for t in range(probes):
        t0 = time.perf_counter()
        p = planner.ask()
        t1 = time.perf_counter()
        y = probe(p.point_mm)
        t2 = time.perf_counter()
        planner.tell(p.point_mm, y)
        t3 = time.perf_counter()
        ask[t], tell[t] = t1 - t0, t3 - t2
    return 1e3 * ask, 1e3 * tell


def report(label: str, ask: np.ndarray, tell: np.ndarray) -> None:
    print(f"{label}")
    print(f"  {'probes':>9}  {'ask med':>8}  {'tell med':>8}  {'ask+tell med':>12}  {'p90':>7}   (ms)")
    for a, b in PHASES:
        if a >= len(ask):
            break
        s = ask[a:b] + tell[a:b]
        ok = "ok" if np.median(s) <= 2.0 else "OVER 2 ms"
        print(f"  {a + 1:>4}-{min(b, len(ask)):<4}  {np.median(ask[a:b]):8.3f}  {np.median(tell[a:b]):8.3f}  "
              f"{np.median(s):12.3f}  {np.percentile(s, 90):7.3f}   {ok}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--probes", type=int, default=500)
    ap.add_argument("--solver", default="grid_exact")
    args = ap.parse_args()
    problem = load_problem("paper_two_rings").with_overrides(max_step_mm=10.0, max_base_rotation_deg=5.0)
    print(f"machine: {machine()}")
    print(f"{problem.name}, grid {problem.workspace.shape[1]} x {problem.workspace.shape[0]}, "
          f"solver {args.solver}, M = 10 mm, N = 5 deg, {args.probes} probes")
    session(problem, args.solver, 20)  # warm-up
    try:
        import threadpoolctl  # noqa: F401
    except ImportError:
        print("(threadpoolctl not installed: blas_threads=1 is a no-op)")
    report("Planner default (blas_threads=1), no state file", *session(problem, args.solver, args.probes))
    report("blas_threads=None (BLAS's own threading), no state file",
           *session(problem, args.solver, args.probes, blas_threads=None))
    n = min(args.probes, 200)
    with tempfile.TemporaryDirectory() as d:
        report("state file, atomic write + fsync per tell (default)",
               *session(problem, args.solver, n, Path(d) / "a.json"))
        report("state file, atomic write, state_fsync=False (survives a process crash, not a power cut)",
               *session(problem, args.solver, n, Path(d) / "b.json", state_fsync=False))

if __name__ == "__main__":
    main()
