"""What is reachable under M = 10 mm, N = 5° per step and the episode budgets (planar, 60 probes).

    python benchmarks/route_reach.py [--trials 10] [--layouts 20] [-j 2] [--robot planar|ur5] [--json PATH]

(``--robot ur5``: N = 0.5° of shoulder pan, budgets 415 mm / 18°, the rotation
read from the IK cache; everything else as below.)

Measurement only, nothing is tuned. Three parts, on two rings and three rings
(seeds 0..trials−1) and random layouts 0..layouts−1 (layout = seed):

(a) ``route`` as the budgets grow toward ∞ (1, 1.5, 2.5, 5 times 400 mm / 190°, and ∞), with the step limits M = 10 mm,
    N = 5° and with no step limits: where does its F1 stop rising?
(b) ``lattice`` (the accurate unconstrained solver) without limits, and with
    the step limits (it keeps the limits it is given, but does not plan for budgets); for both,
    also its F1 at the last probe that its cumulative travel and rotation
    allow within 400 mm / 190° (as if it stopped there and re-probed in place).
(c) What lattice's probes cost when visited under the limits: for every
    unconstrained lattice episode, its exploration design (the staggered
    lattice points it probed) and all 60 of its probes (design and pins), from
    its start. A leg a→b of travel d and base rotation r takes at least
    max(⌈d/M⌉, ⌈r/N⌉) probes (the ones on the way count), d mm and r°.
    Reported: the cheapest tour found (2-opt from nearest-neighbour and random
    starts, minimising those probes, ties by travel) with its probes, travel
    and rotation; and orders-independent lower bounds: travel ≥ the minimum
    spanning tree, rotation ≥ the exact 1-D minimum (sweep the bearings),
    probes ≥ 1 + the minimum spanning tree in the per-leg probe counts (a tour
    is a spanning tree; each leg's count is itself a lower bound). Hindsight is free here
    (the pins' places are known in advance), so a real adaptive run costs more.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.bench_report import machine_line
from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem
from rasec_opt.stats import mean_se

#: per robot: step limits (mm, deg), the budgets (RASEC's consumption: its presets' values), overrides
ROBOTS = {"planar": (10.0, 5.0, (400.0, 190.0), {}),
          "ur5": (10.0, 0.5, (415.0, 18.0), {"robot_model": "ur5"})}
#: route's budgets as multiples of the robot's budgets
SCALES = (1.0, 1.5, 2.5, 5.0, math.inf)
M_MM, N_DEG, BUDGET, ROBOT_OVER = ROBOTS["planar"]
LIM = "M = 10 mm, N = 5°"
FAMILIES = ("paper_two_rings", "paper_three_rings", "random_rings")
LABEL = {"paper_two_rings": "two rings", "paper_three_rings": "three rings", "random_rings": "random layouts"}
PHASES = ("start", "tour", "explore", "extend", "pin", "stay")
INF = {"max_step_mm": math.inf, "max_base_rotation_deg": math.inf,
       "total_travel_mm": math.inf, "total_base_rotation_deg": math.inf}


def _problem(fam: str, seed: int, over: dict):
    p = load_problem(fam)
    if fam == "random_rings":
        p = p.with_layout(seed)
    return p.with_overrides(**{**INF, **over})


def _episode(job):
    fam, seed, solver, over, curves = job
    p = _problem(fam, seed, over)
    r = run_episode(p, solver, seed=seed, record_every_step=curves)
    out = {"f1": r.final["f1"], "travel_mm": r.final["travel_mm"], "rotation_deg": r.final["rotation_deg"],
           "violations": int(r.violations["any"])}
    if solver == "route":  # probes, travel and rotation per phase of the plan
        ph = ["start" if i == 0 else "stay" if d.get("fallback") else str(d.get("phase", "stay"))
              for i, d in enumerate(r.diagnostics)]
        out["phases"] = {k: [sum(1 for q in ph if q == k),
                             float(sum(t for q, t in zip(ph, r.step_travel_mm) if q == k)),
                             float(sum(t for q, t in zip(ph, r.step_rotation_deg) if q == k))]
                         for k in dict.fromkeys(ph)}
    if curves:
        out["f1_curve"] = r.f1.tolist()
        out["travel_curve"] = r.travel_mm.tolist()
        out["rotation_curve"] = r.rotation_deg.tolist()
        out["probes"] = r.probes[:, :2].tolist()
        out["base_deg"] = p.robot.base_angle_deg(r.probes[:, :2]).tolist()
        lat = r.planner.solver._lat
        out["design"] = [] if lat is None else lat.tolist()
    return out


def _stopped_f1(e: dict, travel: float, rotation: float) -> tuple[float, int]:
    """F1 at the last probe whose cumulative travel and rotation fit the budgets, and that probe count."""
    ok = (np.array(e["travel_curve"]) <= travel + 1e-9) & (np.array(e["rotation_curve"]) <= rotation + 1e-9)
    n = int(np.argmin(ok)) if not ok.all() else len(ok)
    return (float(e["f1_curve"][n - 1]) if n else 0.0), n


# ------------------------------------------------------------------ tours
def _leg_costs(P: np.ndarray, B: np.ndarray):
    d = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
    r = np.abs(B[:, None] - B[None, :])
    steps = np.maximum(np.ceil(d / M_MM - 1e-9), np.ceil(r / N_DEG - 1e-9))
    return d, r, steps


def _path_cost(order, C):
    return float(C[order[:-1], order[1:]].sum())


def _two_opt(order: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Open path, order[0] fixed: reverse segments while that lowers the summed cost."""
    order = order.copy()
    n = len(order)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            a, b = order[i - 1], order[i]
            j = np.arange(i + 1, n)
            c = order[j]
            nxt = np.where(j + 1 < n, order[np.minimum(j + 1, n - 1)], -1)
            old = C[a, b] + np.where(nxt >= 0, C[c, np.maximum(nxt, 0)], 0.0)
            new = C[a, c] + np.where(nxt >= 0, C[b, np.maximum(nxt, 0)], 0.0)
            gain = old - new
            k = int(np.argmax(gain))
            if gain[k] > 1e-9:
                jj = j[k]
                order[i:jj + 1] = order[i:jj + 1][::-1]
                improved = True
    return order


def cheapest_tour(P: np.ndarray, B: np.ndarray, restarts: int = 8, seed: int = 0) -> dict:
    """The cheapest open tour found from P[0] over every point (probes, then travel), and lower bounds."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    d, r, steps = _leg_costs(P, B)
    C = steps + 1e-4 * d  # probes first, travel breaks ties
    n = len(P)
    rng = np.random.default_rng(seed)
    starts = []
    nn = [0]
    left = set(range(1, n))
    while left:
        k = min(left, key=lambda q: (C[nn[-1], q], q))
        nn.append(k)
        left.discard(k)
    starts.append(np.array(nn))
    for _ in range(restarts):
        starts.append(np.concatenate([[0], 1 + rng.permutation(n - 1)]))
    best = min((_two_opt(o, C) for o in starts), key=lambda o: _path_cost(o, C))
    off = 1e-12 * (1 - np.eye(n))  # distinct points: no zero-cost edge is lost
    mst = float(minimum_spanning_tree(d + off).sum()) if n > 1 else 0.0
    mst_steps = float(np.rint(minimum_spanning_tree(steps + off).sum())) if n > 1 else 0.0
    lo, hi = float(B.min()), float(B.max())
    rot_min = (hi - lo) + min(B[0] - lo, hi - B[0])
    return {"points": n, "probes": 1 + _path_cost(best, steps), "travel_mm": _path_cost(best, d),
            "rotation_deg": _path_cost(best, r), "travel_lb_mm": mst, "rotation_lb_deg": rot_min,
            "probes_lb": max(1 + mst_steps, 1 + math.ceil(mst / M_MM - 1e-9), 1 + math.ceil(rot_min / N_DEG - 1e-9))}


def tour_costs(e: dict) -> dict:
    """Tours over the lattice episode's probed design points and over all its distinct probes."""
    X = np.array(e["probes"])
    B = np.array(e["base_deg"])
    _, first = np.unique(np.round(X, 6), axis=0, return_index=True)
    keep = np.sort(first)
    keep = keep[keep != 0]
    allp = np.concatenate([[0], keep])
    D = np.array(e["design"]).reshape(-1, 2)
    if len(D):
        dd = np.hypot(X[:, None, 0] - D[None, :, 0], X[:, None, 1] - D[None, :, 1])
        on = np.flatnonzero(dd.min(axis=1) < 1e-6)
        des = np.concatenate([[0], [i for i in keep if i in set(on)]])
    else:
        des = np.array([0])
    return {"design": cheapest_tour(X[des], B[des]), "all": cheapest_tour(X[allp], B[allp])}


# ------------------------------------------------------------------ report
def _ms(v):
    m, se = mean_se(v)
    return f"{m:.3f} ± {se:.3f}" if math.isfinite(se) else f"{m:.3f}"


def _b(x):
    return "∞" if math.isinf(x) else f"{x:g}"


def route_phases(table: dict, out: dict) -> None:
    """(d): route's spending per phase of its plan."""
    print(f"\n(d) route's probes / travel (mm) / rotation (deg) per phase of its plan, {LIM} "
          "(means per episode; tour + explore = finding the bands, extend + pin = their edges)\n")
    print("| problem | budgets (mm / deg) | " + " | ".join(PHASES) + " |")
    print("|---|---|" + "---|" * len(PHASES))
    for f in FAMILIES:
        for bud in (BUDGET, (math.inf, math.inf)):
            E = table[("route", LIM, bud, f)]
            cells_ = []
            for k in PHASES:
                v = np.mean([e["phases"].get(k, [0, 0.0, 0.0]) for e in E], axis=0)
                cells_.append(f"{v[0]:.1f} / {v[1]:.0f} / {v[2]:.0f}")
            print(f"| {LABEL[f]} | {_b(bud[0])} / {_b(bud[1])} | " + " | ".join(cells_) + " |")
            out.setdefault("phases", []).append({"problem": f, "budget": [_json(bud[0]), _json(bud[1])],
                                                 "episodes": [e["phases"] for e in E]})



def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10, help="seeds on two rings and three rings")
    ap.add_argument("--layouts", type=int, default=20, help="random layouts 0..n-1")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--json", default=None)
    ap.add_argument("--tours-only", action="store_true", help="only (c): lattice's episodes and the tours")
    ap.add_argument("--route-only", action="store_true", help="only (a) and (d): route's episodes")
    ap.add_argument("--robot", choices=list(ROBOTS), default="planar",
                    help="planar: M = 10 mm, N = 5°, budgets 400 mm / 190°; ur5: N = 0.5° (shoulder pan), 415 mm / 18°")
    args = ap.parse_args()
    if args.trials < 1 or args.layouts < 1 or args.jobs < 1:
        print("route_reach: --trials, --layouts and --jobs must be >= 1", file=sys.stderr)
        raise SystemExit(2)
    seeds = {f: range(args.layouts if f == "random_rings" else args.trials) for f in FAMILIES}
    global M_MM, N_DEG, BUDGET, ROBOT_OVER, LIM
    M_MM, N_DEG, BUDGET, ROBOT_OVER = ROBOTS[args.robot]
    LIM = f"M = {M_MM:g} mm, N = {N_DEG:g}°"
    limits = {"max_step_mm": M_MM, "max_base_rotation_deg": N_DEG, **ROBOT_OVER}
    cells = []
    for lim_name, lim in ((LIM, limits), ("no step limits", dict(ROBOT_OVER))):
        for k in SCALES:
            bt, br = k * BUDGET[0], k * BUDGET[1]
            cells.append(("route", lim_name, (bt, br), {**lim, "total_travel_mm": bt, "total_base_rotation_deg": br},
                          False))
    cells.append(("lattice", "no step limits", (math.inf, math.inf), dict(ROBOT_OVER), True))
    cells.append(("lattice", LIM, (math.inf, math.inf), limits, True))
    if args.tours_only:
        cells = cells[-2:-1]
    elif args.route_only:
        cells = cells[:-2]
    jobs = [(f, s, c[0], c[3], c[4]) for c in cells for f in FAMILIES for s in seeds[f]]
    print(f"machine: {machine_line()}")
    print(f"robot: {args.robot}, {LIM}, budgets {BUDGET[0]:g} mm / {BUDGET[1]:g}°")
    t0 = time.perf_counter()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as ex:
            res = list(ex.map(_episode, jobs, chunksize=2))
    else:
        res = [_episode(j) for j in jobs]
    secs = time.perf_counter() - t0
    it = iter(res)
    table = {}
    for c in cells:
        for f in FAMILIES:
            table[(c[0], c[1], c[2], f)] = [next(it) for _ in seeds[f]]
    out = {"trials": args.trials, "layouts": args.layouts, "machine": machine_line(), "seconds": secs, "rows": []}

    print(f"\n(a, b) F1 (mean ± SE over seeds), travel / rotation spent (means), steps past a limit or budget; "
          f"{args.trials} seeds on the rings, random layouts 0..{args.layouts - 1}; {len(jobs)} episodes in "
          f"{secs:.0f} s with -j {args.jobs}\n")
    print("| solver | step limits | budgets (mm / deg) | " + " | ".join(LABEL[f] for f in FAMILIES) + " | violations |")
    print("|---|---|---|" + "---|" * len(FAMILIES) + "---|")
    for c in cells:
        cellv = 0
        parts = []
        for f in FAMILIES:
            E = table[(c[0], c[1], c[2], f)]
            cellv += sum(e["violations"] for e in E)
            parts.append(f"{_ms([e['f1'] for e in E])} ({np.mean([e['travel_mm'] for e in E]):.0f} / "
                         f"{np.mean([e['rotation_deg'] for e in E]):.0f})")
            out["rows"].append({"solver": c[0], "limits": c[1], "travel_budget_mm": _json(c[2][0]),
                                "rotation_budget_deg": _json(c[2][1]), "problem": f,
                                "f1": [e["f1"] for e in E], "travel_mm": [e["travel_mm"] for e in E],
                                "rotation_deg": [e["rotation_deg"] for e in E],
                                "violations": int(sum(e["violations"] for e in E))})
        print(f"| {c[0]} | {c[1]} | {_b(c[2][0])} / {_b(c[2][1])} | " + " | ".join(parts) + f" | {cellv} |")
        if c[0] == "lattice":
            parts = []
            for f in FAMILIES:
                st = [_stopped_f1(e, *BUDGET) for e in table[(c[0], c[1], c[2], f)]]
                parts.append(f"{_ms([a for a, _ in st])} ({np.mean([n for _, n in st]):.0f} probes)")
            print(f"| lattice, stopped at the budget | {c[1]} | {_b(BUDGET[0])} / {_b(BUDGET[1])} | "
                  + " | ".join(parts) + " | — |")

    if not args.tours_only:
        route_phases(table, out)
    if args.route_only:
        _finish(args, out)
        return
    print(f"\n(c) lattice's probes (unconstrained episodes) visited under {LIM}, from its start: "
          "cheapest tour found [orders-independent lower bound]; means over the episodes\n")
    print("| problem | point set | points | probes needed | travel (mm) | rotation (deg) | "
          f"episodes over 60 probes: found [proven] | over {BUDGET[0]:g} mm / {BUDGET[1]:g}° (tour found) |")
    print("|---|---|---|---|---|---|---|---|")
    out["tours"] = []
    for f in FAMILIES:
        E = table[("lattice", "no step limits", (math.inf, math.inf), f)]
        T = [tour_costs(e) for e in E]
        for what, name in (("design", "exploration design"), ("all", "all probes (design + pins)")):
            R = [t[what] for t in T]
            mean = {k: float(np.mean([r[k] for r in R])) for k in R[0]}
            over = (np.mean([r["probes"] > 60 for r in R]), np.mean([r["travel_mm"] > BUDGET[0] for r in R]),
                    np.mean([r["rotation_deg"] > BUDGET[1] for r in R]), np.mean([r["probes_lb"] > 60 for r in R]))
            print(f"| {LABEL[f]} | {name} | {mean['points']:.1f} | {mean['probes']:.1f} [{mean['probes_lb']:.1f}] | "
                  f"{mean['travel_mm']:.0f} [{mean['travel_lb_mm']:.0f}] | "
                  f"{mean['rotation_deg']:.0f} [{mean['rotation_lb_deg']:.0f}] | "
                  f"{100 * over[0]:.0f} % [{100 * over[3]:.0f} %] | {100 * over[1]:.0f} % / {100 * over[2]:.0f} % |")
            out["tours"].append({"problem": f, "set": what, "episodes": R})
    _finish(args, out)


def _finish(args, out: dict) -> None:
    print(f"\nmachine after: {machine_line()}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"wrote {args.json}")


def _json(x: float):
    return None if math.isinf(x) else x


if __name__ == "__main__":
    main()
