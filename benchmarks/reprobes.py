"""Count in-place re-probes of the constrained solvers at RASEC's own budgets (a cheap detector).

    python benchmarks/reprobes.py [--seeds 3] [--solvers route lattice ...] [--families ...] [--robots planar ur5]

For every family (random layouts: layout = seed) and robot it runs RASEC (θ = 0.5,
K_d = K_β = 0.5, unconstrained) on the seeds, takes its mean travel and rotation as
the episode budgets (as the "any shape" study does), then every constrained solver
under M = 10 mm, N = 5° (the robot's ``study_rotation_scale`` scales N) and those
budgets on the same seeds. It steps each episode itself and, at every probe, counts

- ``same``: the probe equals the previous one (within 1e-6 mm),
- ``near``: it lies within 0.5 mm of an earlier probe (``same`` included),
- ``fresh``: of the ``near`` ones, those made while some unprobed grid point (none
  within 0.5 mm of a probe) was within M, N and what was left of both budgets,
- ``fixed``: of the ``near`` ones, those made while a move of one grid spacing that
  keeps the base angle (a base-fixed move) was within the limits and budgets,

the probes the outlier screen asks to repeat aside. A line per episode with any,
then the totals per solver and its mean final F1. No timings.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.limits import SLACK, reference_limits
from rasec_opt.metrics import prf1
from rasec_opt.planner import Planner
from rasec_opt.presets import Preset
from rasec_opt.problem import load_problem
from rasec_opt.robots import default_robot, rotation_deg

SOLVERS = ("route", "lattice", "grid_exact", "multistep", "casadi_joint")
FAMILIES = ("random_shapes", "random_rings", "paper_three_rings", "c_groove")
NEAR_MM = 0.5


def problem_for(family: str, seed: int):
    p = load_problem(family)
    return p.with_layout(seed) if p.phantom is not None and p.phantom.random is not None else p


def base_fixed_move_left(pl: Planner, s, M: float) -> bool:
    """A move of one grid spacing that keeps the base angle (within SLACK deg) and stays in the
    workspace, within M and what is left of the travel budget."""
    h = s.spacing_mm
    if min(M, pl.travel_left_mm) < h - SLACK:
        return False
    x = np.asarray(s.prev_mm, dtype=float)
    b0 = pl.robot.base_angle_deg(x[None, :])[0]
    lo, hi = s.grid.min(axis=0), s.grid.max(axis=0)
    for a in np.linspace(0.0, np.pi, 181, endpoint=False):  # the direction that keeps the angle, on either side
        for sgn in (1.0, -1.0):
            y = x + sgn * h * np.array([np.cos(a), np.sin(a)])
            if (np.all(y >= lo) and np.all(y <= hi)
                    and rotation_deg(b0, pl.robot.base_angle_deg(y[None, :])[0]) <= 0.01):
                return True
    return False


def count_episode(problem, preset: Preset, seed: int) -> dict:
    p = preset.apply(problem)
    pl = Planner(p, preset.solver, seed=seed, solver_options=preset.options)
    probe = p.phantom.probe(seed=int(np.random.SeedSequence([int(seed), 7919]).generate_state(1)[0]),
                            grid_lookup=(p.workspace, p.grid_softness))
    M, N = p.constraints.max_step_mm, p.constraints.max_base_rotation_deg
    pts: list[np.ndarray] = []
    out = {"same": 0, "near": 0, "fresh": 0, "fixed": 0, "at": [], "left": []}
    for t in range(p.n_probes):
        s = pl.state()
        screen = pl.screen.reprobe_reason is not None
        tl, rl = max(0.0, pl.travel_left_mm), max(0.0, pl.rotation_left_deg)
        fresh_pool = ((s.distance_mm <= min(M, tl) + SLACK) & (s.rotation_deg <= min(N, rl) + SLACK))
        if pts:
            P = np.array(pts)
            far = np.min(np.hypot(s.grid[:, None, 0] - P[None, :, 0], s.grid[:, None, 1] - P[None, :, 1]), axis=1)
            fresh_pool &= far > NEAR_MM
        prop = pl.ask()
        x = np.asarray(prop.point_mm, dtype=float)
        if pts and not screen and t > 0:
            P = np.array(pts)
            dmin = float(np.min(np.hypot(*(P - x).T)))
            if dmin <= NEAR_MM:
                out["near"] += 1
                out["left"].append(f"{t}: {dmin:.2f} mm from a probe, {tl:.2f} mm left")
                out["same"] += int(np.hypot(*(x - pts[-1])) <= 1e-6)
                if fresh_pool.any():
                    out["fresh"] += 1
                    out["at"].append(t)
                if base_fixed_move_left(pl, s, M):
                    out["fixed"] += 1
        pts.append(x)
        pl.tell(prop.point_mm, probe(prop.point_mm))
    out["travel_mm"], out["rotation_deg"] = pl.travel_mm, pl.rotation_deg
    out["f1"] = float(prf1(pl.region_mask(), p.truth_mask)[2])
    out["violations"] = pl.violations()["any"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS))
    ap.add_argument("--families", nargs="+", default=list(FAMILIES))
    ap.add_argument("--robots", nargs="+", default=[default_robot(), "ur5"])
    args = ap.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    totals: dict[str, dict[str, int]] = {}
    for robot in args.robots:
        lim = reference_limits(robot)
        M, N = lim.max_step_mm, lim.max_base_rotation_deg
        step = {"robot": robot, "max_step_mm": M, "max_base_rotation_deg": N}
        for fam in args.families:
            rasec = Preset(name="rasec", solver="rasec", options={"theta": 0.5, "K_d": 0.5, "K_beta": 0.5},
                           problem=step, source="<reprobes>")
            use = []
            for seed in seeds:
                r = count_episode(problem_for(fam, seed), rasec, seed)
                use.append((r["travel_mm"], r["rotation_deg"]))
            B = np.mean(use, axis=0)
            print(f"# {fam} {robot}: budgets {B[0]:.1f} mm / {B[1]:.2f} deg (RASEC, seeds {list(seeds)})", flush=True)
            for solver in args.solvers:
                pr = Preset(name=solver, solver=solver, options={}, source="<reprobes>",
                            problem={**step, "total_travel_mm": float(B[0]), "total_base_rotation_deg": float(B[1])})
                tot = totals.setdefault(f"{solver} {robot}", {"same": 0, "near": 0, "fresh": 0, "fixed": 0,
                                                              "violations": 0, "episodes": 0, "f1": 0.0})
                for seed in seeds:
                    r = count_episode(problem_for(fam, seed), pr, seed)
                    for k in ("same", "near", "fresh", "fixed", "violations"):
                        tot[k] += r[k]
                    tot["episodes"] += 1
                    tot["f1"] += r["f1"]
                    if r["near"] or r["violations"]:
                        print(f"{solver:12s} {robot:7s} {fam:18s} seed {seed}: same {r['same']} near {r['near']} "
                              f"fresh {r['fresh']} fixed {r['fixed']} at {r['at']} ({'; '.join(r['left'])}) spent {r['travel_mm']:.1f} mm / "
                              f"{r['rotation_deg']:.3f} deg, violations {r['violations']}", flush=True)
    print("# totals: solver robot: same / near / with a fresh grid point / with a base-fixed move; violations; "
          "episodes; mean F1")
    for k, v in totals.items():
        print(f"{k:22s} {v['same']:4d} {v['near']:4d} {v['fresh']:4d} {v['fixed']:4d}  violations {v['violations']}"
              f"  episodes {v['episodes']}  mean F1 {v['f1'] / max(v['episodes'], 1):.4f}")


if __name__ == "__main__":
    main()
