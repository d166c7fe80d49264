"""Where ``route``'s map loses F1: the final error split per true band and classified.

    python benchmarks/route_map_study.py [--start 1000] [--layouts 40] [--probes 60] [--noise 0]
        [--ur5] [-j 2] [--json PATH] [--budget-cache PATH] [--set module.NAME=value ...]

Runs RASEC (θ = K_d = K_β = 0.5) on the layouts first, unbudgeted, and gives
``route`` RASEC's mean travel and rotation as hard budgets (as
``bench_route.py`` does; cached in ``--budget-cache``). For every episode,
the final map's false-soft and false-hard grid points are attributed to the
nearest true band, and each band is classified by what the band model made of
it: ``missed`` (no soft probe in it), ``merged`` (a fitted box covers it and
another band), ``split`` (two or more boxes), ``fallback`` (its soft probes
fell back to the GP's component), or ``box`` (one box). For a ``box`` band
the error is compared with three corrected boxes (the true angle, the true
extent along the band, the true extent across it), which says how much each
part of the box's error costs. ``--set`` overrides a module constant of a
``rasec_opt.solvers`` module in the workers (a study switch).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.episode import run_episode
from rasec_opt.phantoms import Rect, polygon_distance
from rasec_opt.problem import load_problem
from rasec_opt.regions.band_map import box_of, complete_box
from rasec_opt.regions.boxes import in_box, rotate

PLANAR = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0}
UR5 = {"robot_model": "ur5", "max_step_mm": 10.0, "max_base_rotation_deg": 0.5}
RASEC = {"theta": 0.5, "K_d": 0.5, "K_beta": 0.5}
_SETS: list[str] = []


def _apply_sets(sets) -> None:
    for s in sets:
        k, v = s.split("=", 1)
        mod, name = k.rsplit(".", 1)
        m = importlib.import_module(f"rasec_opt.solvers.{mod}")
        setattr(m, name, json.loads(v))


def _aligned(p):
    """The layout's bands turned to 0° with their edges on whole millimetres (edge probes read the level)."""
    regs = []
    for q in p.phantom.regions:
        c, L, W, _ = _rect(q)
        x0, x1 = round(c[0] - L / 2), round(c[0] + L / 2)
        y0, y1 = round(c[1] - W / 2), round(c[1] + W / 2)
        regs.append(Rect(((x0 + x1) / 2, (y0 + y1) / 2), (x1 - x0, y1 - y0)))
    if any(polygon_distance(a, b) < 1.0 for i, a in enumerate(regs) for b in regs[i + 1:]):
        return None
    return replace(p, phantom=replace(p.phantom, regions=tuple(regs)))


def _problem(layout, over):
    p = load_problem("random_rings").with_layout(layout)
    if over.get("aligned"):
        p = _aligned(p)
        if p is None:
            return None
    return p.with_overrides(**{k: v for k, v in over.items() if k != "aligned"})


def _rect(poly):
    """(centre (2,), length, width, angle rad) of a drawn band (a Rect's corner order)."""
    V = poly.vertices()
    e1, e2 = V[1] - V[0], V[2] - V[1]
    L, W = float(np.hypot(*e1)), float(np.hypot(*e2))
    a = math.atan2(e1[1], e1[0])
    return V.mean(0), L, W, a


def _canon(t, box):
    """A fitted box as (centre, length along, width across, angle rad), its long axis near x."""
    u0, u1, v0, v1 = box
    cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    c, s = math.cos(t), math.sin(t)
    centre = np.array([c * cu - s * cv, s * cu + c * cv])
    L, W = u1 - u0, v1 - v0
    if abs(t) > math.pi / 4:
        t = t - math.copysign(math.pi / 2, t)
        L, W = W, L
    return centre, L, W, t


def _rect_mask(G, centre, L, W, a):
    u, v = rotate(G - centre, np.array([a]))
    return (np.abs(u[0]) <= L / 2 + 1e-9) & (np.abs(v[0]) <= W / 2 + 1e-9)


def _episode(job):
    layout, over, probes, solver_opts, sets = job
    _apply_sets(sets)
    p = _problem(layout, over)
    if p is None:
        return None
    r = run_episode(p, "route", seed=layout, n_probes=probes, solver_options=solver_opts,
                    record_every_step=False)
    pl = r.planner
    st = pl.state()
    _, fits = pl.solver._pin._estimate(st)
    G = p.grid
    est = pl.region_mask()
    truth = p.truth_mask
    regs = p.phantom.regions
    band = np.stack([q.classify(G) >= 0 for q in regs])
    # nearest true band of every grid point (for the false-soft points)
    dist = np.stack([np.min(np.hypot(*(G[:, None, :] - q.vertices()[None]).transpose(2, 0, 1)), 1)
                     for q in regs])
    near = np.where(band.any(0), np.argmax(band, 0), np.argmin(dist, 0))
    X, y = pl.gp.X, pl.gp.y
    soft = y >= st.level
    boxes = [(f[0], f[1]) for f in fits if f is not None]
    bm = [in_box(G, t, b) for t, b in boxes]
    out = {"layout": layout, "f1": float(r.final["f1"]), "k": len(regs), "bands": [], "over": over,
           "violations": int(r.violations["any"])}
    for j, q in enumerate(regs):
        mine = near == j
        fs = int((est & ~truth & mine).sum())
        fh = int((~est & truth & mine).sum())
        S = X[soft & (q.classify(X) >= 0)]
        cov = [i for i, m in enumerate(bm) if (m & band[j]).sum() >= 0.1 * band[j].sum()]
        _, L0, W0, a0 = _rect(q)
        rec = {"area": int(band[j].sum()), "false_soft": fs, "false_hard": fh, "n_soft": len(S),
               "L": L0, "W": W0, "angle_deg": math.degrees(a0)}
        if len(S) == 0:
            cls = "missed"
        elif len(cov) == 0:
            cls = "fallback"
        elif len(cov) >= 2:
            cls = "split"
        elif any((bm[cov[0]] & band[i]).sum() >= 0.1 * band[i].sum() for i in range(len(regs)) if i != j):
            cls = "merged"
        else:
            cls = "box"
        rec["class"] = cls
        if cls == "box":
            t, b = boxes[cov[0]]
            c1, L1, W1, a1 = _canon(t, b)
            tb = band[j]
            err = lambda m, tb=tb, mine=mine: int((m & ~tb & mine).sum() + (~m & tb).sum())
            rec["box_err"] = err(_rect_mask(G, c1, L1, W1, a1))
            rec["err_true_angle"] = err(_rect_mask(G, c1, L1, W1, a0))
            # true extent along / across: the true rect's projections in the box's own frame
            d = np.array([math.cos(a1), math.sin(a1)]), np.array([-math.sin(a1), math.cos(a1)])
            Vt = q.vertices()
            pu, pv = (Vt - c1) @ d[0], (Vt - c1) @ d[1]
            cu_t = 0.5 * (pu.min() + pu.max())
            cv_t = 0.5 * (pv.min() + pv.max())
            # true along: centre shifted along, length matched to the true band's length
            rec["err_true_along"] = err(_rect_mask(G, c1 + cu_t * d[0], L0, W1, a1))
            rec["err_true_across"] = err(_rect_mask(G, c1 + cv_t * d[1], L1, W0, a1))
            # the completed box refitted at the true angle (what a perfect angle estimate would give)
            Sm, Cm = X[soft & in_box(X, t, b)], X[~(soft & in_box(X, t, b))]
            fam = pl.solver.model.family
            nb = complete_box(a0, box_of(Sm, a0), Sm, Cm, G, fam.min_band_mm, fam.max_band_mm)
            rec["err_refit_true_angle"] = err(in_box(G, a0, nb))
            rec["dL"], rec["dW"] = L1 - L0, W1 - W0
            rec["dangle_deg"] = math.degrees(a1 - a0)
            rec["shift_along"], rec["shift_across"] = float(cu_t), float(cv_t)
        out["bands"].append(rec)
    out["n_fallback_fits"] = sum(f is None for f in fits)
    out["X"] = X.tolist()
    out["y"] = y.tolist()
    out["fits"] = [(float(t), [float(a) for a in b]) for t, b in boxes]
    return out


def _rasec(job):
    layout, over, probes = job
    p = _problem(layout, over)
    if p is None:
        return None
    r = run_episode(p, "rasec", seed=layout, n_probes=probes, solver_options=RASEC,
                    record_every_step=False)
    return r.final["travel_mm"], r.final["rotation_deg"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--start", type=int, default=1000)
    ap.add_argument("--layouts", type=int, default=40)
    ap.add_argument("--probes", type=int, default=60)
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--ur5", action="store_true")
    ap.add_argument("--aligned", action="store_true", help="bands at 0° with edges on whole mm (grid-aligned)")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--json", default=None)
    ap.add_argument("--budget-cache", default=None)
    ap.add_argument("--set", action="append", default=[], help="module.NAME=json value (study switch)")
    ap.add_argument("--opt", action="append", default=[], help="route option NAME=json value")
    a = ap.parse_args()
    L = list(range(a.start, a.start + a.layouts))
    over = dict(UR5 if a.ur5 else PLANAR)
    if a.noise:
        over["noise_std"] = a.noise
    if a.aligned:
        over["aligned"] = True
    pool = ProcessPoolExecutor(a.jobs) if a.jobs > 1 else None
    mp = pool.map if pool else map
    t0 = time.perf_counter()
    key = f"{a.start}:{a.layouts}:{a.probes}:{int(a.ur5)}" + (":aligned" if a.aligned else "")
    cache = {}
    if a.budget_cache and os.path.exists(a.budget_cache):
        with open(a.budget_cache) as fh:
            cache = json.load(fh)
    if key not in cache:
        ras = list(mp(_rasec, [(lay, over, a.probes) for lay in L]))
        ras = [r for r in ras if r is not None]
        cache[key] = [float(np.mean([r[0] for r in ras])), float(np.mean([r[1] for r in ras]))]
        if a.budget_cache:
            with open(a.budget_cache, "w") as fh:
                json.dump(cache, fh)
    bt, br = cache[key]
    bud = {**over, "total_travel_mm": bt, "total_base_rotation_deg": br}
    opts = {k: json.loads(v) for k, v in (s.split("=", 1) for s in a.opt)}
    eps = [e for e in mp(_episode, [(lay, bud, a.probes, opts, a.set) for lay in L]) if e is not None]
    if pool:
        pool.shutdown()
    f1 = np.array([e["f1"] for e in eps])
    print(f"layouts {L[0]}..{L[-1]} ({len(eps)} run){' aligned' if a.aligned else ''}, {a.probes} probes, "
          f"noise {a.noise}, {'ur5' if a.ur5 else 'planar'}, "
          f"budgets {bt:.0f} mm / {br:.1f} deg, sets {a.set} opts {opts}")
    print(f"F1 {f1.mean():.4f} ± {f1.std(ddof=1) / math.sqrt(len(f1)):.4f} (se); violations "
          f"{sum(e['violations'] for e in eps)}")
    for k in (1, 2, 3):
        sel = [e["f1"] for e in eps if e["k"] == k]
        if sel:
            print(f"  {k}-band layouts: n={len(sel)} F1 {np.mean(sel):.4f}")
    B = [b for e in eps for b in e["bands"]]
    tot = sum(b["false_soft"] + b["false_hard"] for b in B)
    print(f"error grid points: {tot} (false soft {sum(b['false_soft'] for b in B)}, false hard "
          f"{sum(b['false_hard'] for b in B)})")
    for cls in ("missed", "fallback", "merged", "split", "box"):
        sel = [b for b in B if b["class"] == cls]
        if not sel:
            continue
        e = sum(b["false_soft"] + b["false_hard"] for b in sel)
        print(f"  {cls:8s}: {len(sel):3d} bands, error {e:5d} ({100 * e / max(tot, 1):.0f} %), false soft "
              f"{sum(b['false_soft'] for b in sel)}, false hard {sum(b['false_hard'] for b in sel)}")
    bx = [b for b in B if b["class"] == "box"]
    if bx:
        e0 = sum(b["box_err"] for b in bx)
        print(f"  box bands: rect error {e0}; with the true angle {sum(b['err_true_angle'] for b in bx)}, "
              f"true along {sum(b['err_true_along'] for b in bx)}, true across "
              f"{sum(b['err_true_across'] for b in bx)}; refitted at the true angle "
              f"{sum(b['err_refit_true_angle'] for b in bx)}")
        for nm in ("dL", "dW", "dangle_deg", "shift_along", "shift_across"):
            v = np.array([b[nm] for b in bx])
            print(f"    {nm:12s}: mean {v.mean():+.2f}, mean |.| {np.abs(v).mean():.2f}, "
                  f"p90 |.| {np.percentile(np.abs(v), 90):.2f}")
        for k in (1, 2, 3):
            sel = [b for e in eps if e["k"] == k for b in e["bands"] if b["class"] == "box"]
            if sel:
                print(f"    {k}-band layouts: err/band {np.mean([b['box_err'] for b in sel]):.1f}, angle-fixed "
                      f"{np.mean([b['err_true_angle'] for b in sel]):.1f}, along-fixed "
                      f"{np.mean([b['err_true_along'] for b in sel]):.1f}, across-fixed "
                      f"{np.mean([b['err_true_across'] for b in sel]):.1f}; |dL| "
                      f"{np.mean([abs(b['dL']) for b in sel]):.2f} |dW| {np.mean([abs(b['dW']) for b in sel]):.2f}"
                      f" n_soft {np.mean([b['n_soft'] for b in sel]):.1f}")
    worst = sorted(eps, key=lambda e: e["f1"])[:6]
    print("worst:", ", ".join(f"{e['layout']} ({e['f1']:.3f}, k={e['k']}, "
                              f"{'/'.join(b['class'] for b in e['bands'])})" for e in worst))
    print(f"{time.perf_counter() - t0:.0f} s")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(eps, fh)


if __name__ == "__main__":
    main()
