"""Speed and quality of ``casadi_joint`` (IPOPT over the UR5 joint space).

Prints the machine, then per problem and seed: step time (wall and CPU;
median / p90 over the episode's planned steps), IPOPT iterations per start,
the fallback rate and reasons, the gain over ``grid_exact`` at the same state
(never negative by construction; checked here), and constraint violations
re-checked on the executed joint configurations with pinocchio FK. Then the
step time at a fixed state with 60 probes (the target: median <= 20 ms).

    python benchmarks/bench_casadi_joint.py            # 3 seeds x 60 probes
    python benchmarks/bench_casadi_joint.py --quick    # 1 seed x 20 probes

On a shared machine the wall clock also counts time spent waiting for a core;
the CPU column (process time, all threads) is the solver's own cost. BLAS
threads matter a lot for these tiny matrices: compare with
``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_casadi_joint.py``.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.bench_report import machine_line
from rasec_opt.planner import Planner
from rasec_opt.problem import load_problem
from rasec_opt.robots import rotation_deg
from rasec_opt.solvers.grid_exact import GridExact


def machine() -> str:
    import casadi

    return machine_line(f"casadi {casadi.__version__}")


def check_step(problem, step, prev, M, N) -> list[str]:
    """Violations of one executed step, from pinocchio FK of the recorded joints."""
    bad = []
    x = np.asarray(step.point_mm)
    if np.hypot(*(x - prev.point_mm)) > M + 1e-9:
        bad.append("travel")
    if rotation_deg(prev.base_deg, step.base_deg) > N + 1e-9:
        bad.append("rotation")
    robot = problem.robot
    if step.joints_deg is not None:
        q = np.asarray(step.joints_deg)
        tip, axis = robot.fk_tip_m(np.deg2rad(q))
        if np.linalg.norm(tip - robot.plane_to_base_m(x[None, :])[0]) > 1e-9:
            bad.append("fk_point")
        if np.linalg.norm(axis + robot.tissue_frame[:3, 2]) > 1e-6:
            bad.append("alignment")
        if np.any(q < robot.joint_lower_deg) or np.any(q > robot.joint_upper_deg):
            bad.append("joint_limits")
        if abs(q[0] - step.base_deg) > 1e-9:
            bad.append("pan_branch")
    if not problem.workspace.contains(x[None, :], tol_mm=1e-9)[0]:
        bad.append("workspace")
    return bad


def episode(problem, seed: int, n: int, opts: dict):
    t0 = time.perf_counter()
    pl = Planner(problem, "casadi_joint", seed=seed, **opts)
    build_s = time.perf_counter() - t0
    probe = problem.phantom.probe(seed=seed)
    ref = GridExact(theta=opts.get("theta", 0.5), K_d=opts.get("K_d", 0.0), K_beta=opts.get("K_beta", 0.0))
    rows = []
    for t in range(n):
        g = ref.propose(pl.state()).objective if t else None
        prop = pl.ask()
        if t:
            rows.append((prop.diagnostics, prop.objective - g))
        pl.tell(prop.point_mm, probe(prop.point_mm))
    viol = collections.Counter()
    M, N = problem.constraints.max_step_mm, problem.constraints.max_base_rotation_deg
    for a, b in zip(pl.steps[:-1], pl.steps[1:]):
        viol.update(check_step(problem, b, a, M, N))
    return pl, rows, viol, build_s


def report(name, problem, seeds, n, opts):
    lim = problem.constraints
    print(f"\n## {name}: M = {lim.max_step_mm} mm, N = {lim.max_base_rotation_deg} deg, "
          f"robot {problem.robot_config.model}, {n} probes, options {opts or 'defaults'}")
    print("seed | wall ms med/p90 | cpu ms med/p90 | iters/start | fallback | gain min/mean | "
          "obj >= grid | violations | build s")
    allfb = collections.Counter()
    for seed in seeds:
        pl, rows, viol, build_s = episode(problem, seed, n, opts)
        d = [r[0] for r in rows]
        wall = np.array([x["time_ms"] for x in d])
        cpu = np.array([x["cpu_ms"] for x in d])
        its = np.array([x["iterations"] / max(x["starts"], 1) for x in d])
        fb = [x["fallback_reason"] for x in d if x.get("fallback_reason")]
        allfb.update(str(f).split(" (")[0] for f in fb)
        gains = np.array([r[1] for r in rows])
        ok = int(np.sum(gains >= 0))
        print(f"{seed} | {np.median(wall):.1f} / {np.percentile(wall, 90):.1f} | "
              f"{np.median(cpu):.1f} / {np.percentile(cpu, 90):.1f} | {its.mean():.1f} | "
              f"{len(fb)}/{len(d)} | {gains.min():.2e} / {gains.mean():.4f} | {ok}/{len(d)} | "
              f"{dict(viol) or 0} (planner: {pl.violations()['steps']}) | {build_s:.2f}")
    if allfb:
        print("fallback reasons:", dict(allfb))
    return pl


def fixed_state(problem, n_probes: int, reps: int, opts: dict):
    """Median propose time at one state with ``n_probes`` probes (grid_exact's path)."""
    pl = Planner(problem, "grid_exact", seed=0)
    probe = problem.phantom.probe(seed=0)
    for _ in range(n_probes):
        prop = pl.ask()
        pl.tell(prop.point_mm, probe(prop.point_mm))
    s = pl.state()
    from rasec_opt.solvers import SolverContext, make_solver

    sol = make_solver("casadi_joint", **opts)
    sol.reset(SolverContext.of(problem), np.random.default_rng(0))
    sol.propose(s)
    wall, cpu = [], []
    for _ in range(reps):
        d = sol.propose(s).diagnostics
        wall.append(d["time_ms"])
        cpu.append(d["cpu_ms"])
    print(f"fixed state, n = {n_probes} probes ({reps} repeats): wall median {np.median(wall):.1f} ms, "
          f"cpu median {np.median(cpu):.1f} ms, iterations {d['iterations']} over {d['starts']} starts, "
          f"gain {d['gain_over_grid']:.4f}, fallback {d['fallback_reason']}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--probes", type=int, default=60)
    args = ap.parse_args(argv)
    seeds = range(1 if args.quick else args.seeds)
    n = 20 if args.quick else args.probes
    print(machine())
    base = load_problem("paper_two_rings")
    ur5 = base.with_overrides(robot_model="ur5", max_step_mm=8.0, max_base_rotation_deg=1.0)
    t0 = time.perf_counter()
    _ = ur5.robot  # builds the grid IK cache once, outside the timed steps
    print(f"UR5 grid IK cache: {time.perf_counter() - t0:.2f} s")
    report("UR5, pure Eq. 1", ur5, seeds, n, {})
    report("UR5, hybrid Eq. 1", ur5, seeds, n, {"K_d": 0.2, "K_beta": 0.2})
    report("UR5, exact Hessian", ur5, seeds[:1], n, {"hessian": "exact"})
    planar = base.with_overrides(max_step_mm=8.0, max_base_rotation_deg=10.0)
    report("planar (task space)", planar, seeds, n, {})
    fixed_state(ur5, 60, 10 if args.quick else 30, {})
    print("\nload average now:", os.getloadavg() if hasattr(os, "getloadavg") else "?")


if __name__ == "__main__":
    main()
