"""``route``'s step time at 60 probes, planar and UR5, beside reference solvers in the same run.

    python benchmarks/bench_route_speed.py [--seeds 5] [--probes 60] [--spacing-mm 1.0] [--profile N] [--json PATH]

For every seed the solvers run one 60-probe episode each, interleaved
(route, grid_exact, lattice, then the next seed), so a shared machine's load
falls on all of them alike. Per step it measures the solver's ``propose``
(a wrapper around the solver's method) and the planner's ``ask()`` +
``tell()`` (everything the caller waits for). The first probe (made at the
start, not planned) is left out. Reported: median and 90th percentile over
all steps, the median over probes 41-60, the ask+tell's CPU time (less
sensitive to a shared machine's load than the wall clock), and each median
as a ratio to ``grid_exact``'s in the same run. Planar: M = 10 mm, N = 5°, budgets
400 mm / 190°; UR5: M = 10 mm, N = 0.5°, budgets 415 mm / 18° (the presets'),
on two rings and random layouts (layout = seed). ``lattice`` runs without limits or budgets (its own preset). ``--profile N``:
cProfile over N route episodes per robot, the top functions by own time.
``--spacing-mm 0.5``: the 50 mm patch on a 101 x 101 grid instead of 51 x 51.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rasec_opt import Planner, load_problem
from rasec_opt.bench_report import machine_line
from rasec_opt.phantoms import Probe

ROBOTS = {
    "planar": {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0, "total_travel_mm": 400.0,
               "total_base_rotation_deg": 190.0},
    "ur5": {"robot_model": "ur5", "max_step_mm": 10.0, "max_base_rotation_deg": 0.5, "total_travel_mm": 415.0,
            "total_base_rotation_deg": 18.0},
}
SOLVERS = ("route", "grid_exact", "lattice")
#: the grid spacing of every problem (mm); --spacing-mm sets it
SPACING = {"mm": 1.0}


def problem_for(robot: str, solver: str, name: str = "paper_two_rings", layout: int | None = None):
    over = dict(ROBOTS[robot])
    if solver == "lattice":  # run without limits or budgets
        over = {k: v for k, v in over.items() if k == "robot_model"}
    p = load_problem(name)
    if layout is not None:
        p = p.with_layout(layout)
    if SPACING["mm"] != p.workspace.spacing_mm:
        over["workspace"] = {"spacing_mm": SPACING["mm"]}
    return p.with_overrides(**over)


def episode(problem, solver: str, seed: int, probes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """(propose ms, ask+tell ms, ask+tell CPU ms, points) per planned step of one seeded episode."""
    planner = Planner(problem, solver, seed=seed)
    probe = Probe(problem.phantom, problem.phantom.noise_std, seed=seed)
    inner = planner.solver.propose
    spent: list[float] = []

    def timed(s):
        t0 = time.perf_counter()
        out = inner(s)
        spent.append(1e3 * (time.perf_counter() - t0))
        return out

    planner.solver.propose = timed
    prop_ms, step_ms, cpu_ms, points = [], [], [], []
    for _ in range(probes):
        n0 = len(spent)
        c0, t0 = time.process_time(), time.perf_counter()
        p = planner.ask()
        c1, t1 = time.process_time(), time.perf_counter()
        y = probe(p.point_mm)
        c2, t2 = time.process_time(), time.perf_counter()
        planner.tell(p.point_mm, y)
        c3, t3 = time.process_time(), time.perf_counter()
        points.append([float(a) for a in p.point_mm])
        if len(spent) > n0:  # a planned step (not the start probe, not a stay without asking)
            prop_ms.append(sum(spent[n0:]))
            step_ms.append(1e3 * ((t1 - t0) + (t3 - t2)))
            cpu_ms.append(1e3 * ((c1 - c0) + (c3 - c2)))
        else:
            prop_ms.append(np.nan)
            step_ms.append(np.nan)
            cpu_ms.append(np.nan)
    return np.array(prop_ms), np.array(step_ms), np.array(cpu_ms), points


def summary(a: np.ndarray) -> dict:
    """Median, p90, max over all planned steps; median over probes 41-60 (``a``: (episodes, probes))."""
    ok = a[np.isfinite(a)]
    late = a[:, 40:60]
    late = late[np.isfinite(late)]
    return {"median": float(np.median(ok)), "p90": float(np.percentile(ok, 90)), "max": float(ok.max()),
            "median_41_60": float(np.median(late)) if len(late) else float("nan"), "steps": len(ok)}


_FRESH = """
import sys, time
sys.path.insert(0, {root!r})
sys.argv = ["x"]
sys.path.insert(0, {here!r})
import bench_route_speed as b
b.SPACING["mm"] = {spacing!r}
from rasec_opt import Planner
from rasec_opt.phantoms import Probe
p = b.problem_for({robot!r}, "route")
pl = Planner(p, "route", seed=0)
pr = Probe(p.phantom, p.phantom.noise_std, seed=0)
q = pl.ask(); pl.tell(q.point_mm, pr(q.point_mm))
t = time.perf_counter(); q = pl.ask(); pl.tell(q.point_mm, pr(q.point_mm))
print(1e3 * (time.perf_counter() - t))
"""


def first_step_fresh(robot: str, runs: int = 3) -> list[float]:
    """The first planned step (ask + tell, ms) in a fresh process: one-time imports and the tour included."""
    import subprocess

    here = str(Path(__file__).resolve().parent)
    code = _FRESH.format(root=str(Path(here).parent), here=here, robot=robot, spacing=SPACING["mm"])
    return [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                 check=True).stdout.strip()) for _ in range(runs)]


def profile(robot: str, episodes: int, probes: int, top: int = 22) -> str:
    pr = cProfile.Profile()
    problem = problem_for(robot, "route")
    episode(problem, "route", 99, 5)  # warm-up: one-time imports and caches are not a step's cost
    for seed in range(episodes):
        planner = Planner(problem, "route", seed=seed)
        probe = Probe(problem.phantom, problem.phantom.noise_std, seed=seed)
        for _ in range(probes):
            pr.enable()
            p = planner.ask()
            pr.disable()
            y = probe(p.point_mm)
            pr.enable()
            planner.tell(p.point_mm, y)
            pr.disable()
    out = io.StringIO()
    st = pstats.Stats(pr, stream=out)
    st.sort_stats("tottime").print_stats(top)
    st.sort_stats("cumulative").print_stats(top)
    return out.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--probes", type=int, default=60)
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    ap.add_argument("--problems", nargs="+", default=["paper_two_rings", "random_rings"],
                    help="random_rings: layout = seed")
    ap.add_argument("--profile", type=int, default=0, metavar="N", help="cProfile N route episodes per robot")
    ap.add_argument("--spacing-mm", type=float, default=1.0, help="grid spacing (0.5: a 101 x 101 grid)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    SPACING["mm"] = args.spacing_mm
    if args.seeds < 1 or args.probes < 2:
        print("bench_route_speed: --seeds must be >= 1 and --probes >= 2", file=sys.stderr)
        raise SystemExit(2)
    print(f"machine: {machine_line()}")
    n = round(50 / args.spacing_mm) + 1
    print(f"{', '.join(args.problems)}; {n} x {n} grid; {args.probes} probes, seeds 0..{args.seeds - 1}, "
          "interleaved per seed")
    out: dict = {"machine": machine_line(), "probes": args.probes, "seeds": args.seeds, "rows": []}
    for robot in args.robots:
        episode(problem_for(robot, "route"), "route", 99, 5)  # warm-up (imports, IK cache)
        acc = {s: ([], [], []) for s in SOLVERS}
        for seed in range(args.seeds):
            for name in args.problems:
                lay = seed if name == "random_rings" else None
                for s in SOLVERS:
                    pm, sm, cm, _ = episode(problem_for(robot, s, name, lay), s, seed, args.probes)
                    acc[s][0].append(pm)
                    acc[s][1].append(sm)
                    acc[s][2].append(cm)
        ref = None
        print(f"\n{robot}: {', '.join(f'{k} = {v:g}' for k, v in ROBOTS[robot].items() if k != 'robot_model')}"
              f" (lattice without limits); {len(acc['route'][0])} episodes per solver")
        print(f"  {'solver':<11} {'steps':>5}  {'propose med':>11} {'p90':>7} {'41-60':>7}  "
              f"{'ask+tell med':>12} {'p90':>7} {'max':>7} {'41-60':>7}  {'CPU med':>7} {'p90':>7}  "
              f"{'ratio to grid_exact (med, CPU med)':>34}")
        for s in SOLVERS:
            P = summary(np.vstack(acc[s][0]))
            S = summary(np.vstack(acc[s][1]))
            C = summary(np.vstack(acc[s][2]))
            if s == "grid_exact":
                ref = (S["median"], C["median"])
            out["rows"].append({"robot": robot, "solver": s, "propose_ms": P, "ask_tell_ms": S, "ask_tell_cpu_ms": C})
        for row in out["rows"]:
            if row["robot"] != robot:
                continue
            P, S, C = row["propose_ms"], row["ask_tell_ms"], row["ask_tell_cpu_ms"]
            row["ratio_to_grid_exact"] = S["median"] / ref[0]
            row["cpu_ratio_to_grid_exact"] = C["median"] / ref[1]
            print(f"  {row['solver']:<11} {S['steps']:>5}  {P['median']:11.2f} {P['p90']:7.2f} "
                  f"{P['median_41_60']:7.2f}  {S['median']:12.2f} {S['p90']:7.2f} {S['max']:7.1f} "
                  f"{S['median_41_60']:7.2f}  {C['median']:7.2f} {C['p90']:7.2f}  "
                  f"{row['ratio_to_grid_exact']:26.1f}, {row['cpu_ratio_to_grid_exact']:5.1f}")
    for robot in args.robots:
        fresh = first_step_fresh(robot)
        out.setdefault("first_step_fresh_ms", {})[robot] = fresh
        print(f"\n{robot}: the first planned step in a fresh process (imports, tour planning): "
              + ", ".join(f"{v:.0f}" for v in fresh) + " ms")
    print("\n(ms; propose = the solver's method; ask+tell = what the caller waits for per probe, wall clock;"
          " CPU = this process's CPU time for ask+tell, less sensitive to other jobs)")
    print(f"machine after: {machine_line()}")
    if args.profile:
        for robot in args.robots:
            print(f"\n=== cProfile: {args.profile} route episodes, {robot}, ask() + tell() only ===")
            print(profile(robot, args.profile, args.probes))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
