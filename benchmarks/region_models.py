"""Region models on the same readings: F1, evidence, which model the evidence picks, and calibration.

    python benchmarks/region_models.py [--problems random_shapes random_rings] [--layouts 0 21]
        [--solver rasec] [--limits [BUDGETS_JSON]] [--noise SIGMA] [--folds 10] [--temperatures 1 3 10]
        [--out benchmarks/results/region_models]

For every problem and layout (layout = seed) one episode of the problem's probes is run
with ``--solver`` (default ``rasec``: the paper's solver, no limits, so every model sees
the same neutral readings); then every region model of :mod:`rasec_opt.regions` maps
the region from those readings: its F1 against the truth, its cross-validated label
evidence (nats), and the evidence-weighted map (Bayesian model averaging, weights
∝ exp(E / T) for each ``--temperatures`` T). Printed and written (Markdown + JSON):

- mean F1 per shape class for every model, the evidence map and the per-layout oracle
  (the best model in hindsight);
- how often each model has the largest weight (wins) per class;
- reliability bins of P(inside) over every grid point of every layout: the mean P
  against the observed share inside, per model, and the expected calibration error.

``--limits``: the episodes run under M = 10 mm, N = 5° and, with a JSON of the any-shape
table (``benchmarks/results/any_shape.json``), RASEC's own mean travel and rotation on the
problem as budgets: with ``--solver route`` the models then map route's own probes, so a
model's loss is told apart from the probes'. A solver that maps with an evidence map
(``route``: ``solver.map.model``) adds its own members (``route: ...``) and its map
(``route map``) to the models compared. Problems without random layouts (the image
phantoms) run the layouts' numbers as seeds. ``--noise``: the probe noise's std σ (softness
units; the GP told the same σ, as the any-shape table's noise variant, whose RASEC budgets
``--limits`` then reads).

Deterministic. Cost: one episode and (folds + 1) fits per model per layout.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections import defaultdict

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.band_family import RING_FAMILY, BandFamily
from rasec_opt.episode import run_episode
from rasec_opt.problem import load_problem
from rasec_opt.regions import RegionData, f1_mask
from rasec_opt.regions.background_gp import BackgroundGP
from rasec_opt.regions.band_model import BandModel, BoxSettings
from rasec_opt.regions.band_region import BandPrior
from rasec_opt.regions.evidence import EvidenceMap
from rasec_opt.regions.gp_level import GPLevelSet
from rasec_opt.shapes import layout_class

BINS = np.linspace(0.0, 1.0, 11)

#: the evidence-weighted maps compared: every model, and the default map of
#: :func:`rasec_opt.regions.evidence.default_models` (the band family and the learned GP)
MAPS = {"map (all)": ("gp", "bands ±20°", "bands any angle", "background gp", "learned-scale gp"),
        "map (bands + background gp)": ("bands any angle", "background gp")}


def models() -> tuple:
    """The models compared: the GP level set of the planner's GP, the band family at ±20°
    (route's) and at any angle, the background-prior GP, and the same with an SE length scale
    the readings choose (leave-one-out labels) instead of the planner's kernel."""
    def band(fam: BandFamily, name: str) -> BandModel:
        return BandModel(fam, BoxSettings(min_soft=1, merge_mm=6.0, split=True), complete=True, prior_angle=True,
                         near_level=0.25, posterior=True, prior=BandPrior(band_rate=fam.mean_count), name=name)

    return (GPLevelSet(), band(RING_FAMILY, "bands ±20°"), band(BandFamily.symmetric(45.0), "bands any angle"),
            BackgroundGP(), BackgroundGP(scales_mm=(2.0, 3.0, 4.0, 6.0, 8.0, 12.0), planner_kernel=False,
                                         name="learned-scale gp"))


def f1(mask: np.ndarray, truth: np.ndarray) -> float:
    den = mask.sum() + truth.sum()
    return 2.0 * float((mask & truth).sum()) / den if den else 1.0


def budgets(path: str | None, variant: str = "clean") -> dict[str, dict[str, float]]:
    """RASEC's mean travel (mm) and rotation (deg) per problem of the any-shape table at ``path``
    (its planar rows of ``variant``, "clean" or "noise"), as the budget keys of a problem; {}
    without a path."""
    if not path:
        return {}
    with open(path, encoding="utf-8") as f:
        rows = json.load(f)["rows"]
    return {r["problem"]: {"total_travel_mm": r["travel_mm"], "total_base_rotation_deg": r["rotation_deg"]}
            for r in rows if r["solver"] == "rasec" and r["variant"] == variant and r["robot"] == "planar"
            and r.get("shape_class") is None}


def solver_models(planner) -> tuple:
    """The solver's own evidence map's members and the map itself (``route``), else ()."""
    m = getattr(getattr(planner.solver, "map", None), "model", None)
    if not isinstance(m, EvidenceMap):
        return ()
    from dataclasses import replace

    own = tuple(replace(x, name=f"route: {x.name}") for x in m.models)
    return (*own, replace(m, models=own, name="route map"))


def run(args) -> dict:
    ms = models()
    rows = []
    spent = budgets(args.limits, "noise" if args.noise else "clean") if args.limits else {}
    for name in args.problems:
        for seed in range(args.layouts[0], args.layouts[1]):
            p = load_problem(name).with_layout(seed)
            if args.noise:
                p = p.with_overrides(noise_std=args.noise, model_noise_std=args.noise)
            if args.limits is not None:
                if name not in spent:
                    raise SystemExit(f"region_models: --limits {args.limits}: no RASEC row for problem {name!r} "
                                     "(expected an any-shape JSON that ran it)")
                p = p.with_overrides(max_step_mm=10.0, max_base_rotation_deg=5.0, **spent[name])
            res = run_episode(p, args.solver, seed=seed, record_every_step=False)
            d = RegionData.from_state(res.planner.state())
            ms = models() + solver_models(res.planner)
            truth = np.asarray(p.truth_mask, dtype=bool)
            row = {"problem": name, "layout": seed, "class": layout_class(p.phantom.random) or name, "models": {},
                   "episode_f1": float(res.f1[-1])}
            Ps = {}
            for m in ms:
                t0 = time.perf_counter()
                em = EvidenceMap((m,), folds=args.folds)
                if isinstance(m, EvidenceMap):
                    fit = m.fit(d)
                    P, ev = fit.p_inside, float("nan")
                    row["map"] = {"winner": fit.winner, "weights": fit.weights, "dropped": fit.dropped}
                else:
                    P = np.clip(m.probability(d), 0.0, 1.0)
                    ev = em.evidence(m, d)
                Ps[m.name] = P
                row["models"][m.name] = {"f1": f1(f1_mask(P)[0], truth), "evidence": ev,
                                         "ms": 1e3 * (time.perf_counter() - t0)}
            evs = {k: v["evidence"] for k, v in row["models"].items()}
            row["bma"] = {}
            for mname, members in MAPS.items():
                for T in args.temperatures:
                    names = [k for k in members if np.isfinite(evs[k])]
                    E = np.array([evs[k] for k in names]) / T
                    w = np.exp(E - E.max())
                    w /= w.sum()
                    P = sum(wi * Ps[k] for wi, k in zip(w, names))
                    row["bma"][f"{mname} T={T:g}"] = {"f1": f1(f1_mask(P)[0], truth),
                                                      "winner": names[int(np.argmax(w))],
                                                      "weights": dict(zip(names, map(float, w)))}
                    if T == args.temperatures[0]:
                        Ps[mname] = P
            row["bins"] = {k: np.histogram(P, BINS, weights=None)[0].tolist() for k, P in Ps.items()}
            row["bins_p"] = {k: np.histogram(P, BINS, weights=P)[0].tolist() for k, P in Ps.items()}
            row["bins_in"] = {k: np.histogram(P, BINS, weights=truth.astype(float))[0].tolist() for k, P in Ps.items()}
            rows.append(row)
            best = max(row["models"], key=lambda k: row["models"][k]["f1"])
            print(f"{name} {seed} {row['class']}: " + ", ".join(
                f"{k} {v['f1']:.3f} (E {v['evidence']:.1f})" for k, v in row["models"].items())
                + "; " + ", ".join(f"{k} {v['f1']:.3f}" for k, v in row["bma"].items() if k.endswith(f"T={args.temperatures[0]:g}"))
                + f"; best {best}", flush=True)
    return {"rows": rows, "models": [m.name for m in ms]}


def _single(name: str) -> bool:
    return name != "route map"


def report(out: dict, args) -> str:
    rows, names = out["rows"], out["models"]
    T0 = f"{args.temperatures[0]:g}"
    maps = list(rows[0]["bma"]) if rows else []
    classes = sorted({r["class"] for r in rows})
    lines = [f"# Region models on the same readings ({args.solver}, {len(rows)} layouts)", "",
             f"`python benchmarks/region_models.py {' '.join(sys.argv[1:])}`", "",
             f"Machine: {platform.machine()}, Python {platform.python_version()}, {os.cpu_count()} cores.", "",
             "## Mean F1 per shape class (the F1-optimal mask of each model's P)", "",
             "| class | n | " + " | ".join(names) + " | " + " | ".join(maps) + " | oracle |",
             "|---|---|" + "---|" * (len(names) + len(maps) + 1)]
    for c in [*classes, "all"]:
        rs = [r for r in rows if c in ("all", r["class"])]
        cells = [f"{np.mean([r['models'][k]['f1'] for r in rs]):.3f}" for k in names]
        cells += [f"{np.mean([r['bma'][m]['f1'] for r in rs]):.3f}" for m in maps]
        cells.append(f"{np.mean([max(v['f1'] for k, v in r['models'].items() if _single(k)) for r in rs]):.3f}")
        lines.append(f"| {c} | {len(rs)} | " + " | ".join(cells) + " |")
    own = [k for k in names if k.startswith("route: ")]
    if own:
        lines += ["", ("## The solver's own map against its members on the same probes: mean F1, and which member "
                       "the map weighs most / which is best in hindsight (layouts)"), "",
                  "| class | n | episode | route map | best member (oracle) | " + " | ".join(own) + " |",
                  "|---|---|---|---|---|" + "---|" * len(own)]
        for c in [*classes, "all"]:
            rs = [r for r in rows if c in ("all", r["class"])]
            win = {k: sum(r["map"]["winner"] == k for r in rs) for k in own}
            bst = {k: sum(max(own, key=lambda j: r["models"][j]["f1"]) == k for r in rs) for k in own}
            lines.append(f"| {c} | {len(rs)} | {np.mean([r['episode_f1'] for r in rs]):.3f} | "
                         f"{np.mean([r['models']['route map']['f1'] for r in rs]):.3f} | "
                         f"{np.mean([max(r['models'][k]['f1'] for k in own) for r in rs]):.3f} | "
                         + " | ".join(f"{np.mean([r['models'][k]['f1'] for r in rs]):.3f} ({win[k]} / {bst[k]})"
                                      for k in own) + " |")
        dropped = sum(bool(r["map"]["dropped"]) for r in rows)
        lines += ["", f"Layouts where the map dropped a model (evidence not finite): {dropped}."]
    for m in [m for m in maps if m.endswith(f"T={T0}")]:
        members = [k for k in names if k in rows[0]["bma"][m]["weights"]]
        lines += ["", (f"## {m}: which model the evidence picks (largest weight) / which is best in hindsight "
                   "(largest F1 of these)"), "",
                  "| class | " + " | ".join(members) + " |", "|---|" + "---|" * len(members)]
        for c in classes:
            rs = [r for r in rows if r["class"] == c]
            win, bst = defaultdict(int), defaultdict(int)
            for r in rs:
                win[r["bma"][m]["winner"]] += 1
                bst[max(members, key=lambda k: r["models"][k]["f1"])] += 1
            lines.append(f"| {c} | " + " | ".join(f"{win[k]} / {bst[k]}" for k in members) + " |")
    cols = [*names, *[m.rsplit(" T=", 1)[0] for m in maps if m.endswith(f"T={T0}")]]
    lines += ["", f"## Calibration of P(inside): reliability bins over every grid point (maps at T = {T0})", "",
              ("Each cell: mean P / observed share inside (grid points in the bin). ECE: the points-weighted mean "
               "|mean P − share inside| over the bins."), "",
              "| bin | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    acc = {}
    for k in cols:
        acc[k] = tuple(np.sum([r[b][k] for r in rows], 0) for b in ("bins", "bins_p", "bins_in"))
    for b in range(len(BINS) - 1):
        cells = []
        for k in cols:
            n, sp, si = acc[k]
            cells.append(f"{sp[b] / n[b]:.2f} / {si[b] / n[b]:.2f} ({int(n[b])})" if n[b] else "–")
        lines.append(f"| {BINS[b]:.1f}–{BINS[b + 1]:.1f} | " + " | ".join(cells) + " |")
    lines.append("| ECE | " + " | ".join(f"{float(np.abs(acc[k][1] - acc[k][2]).sum() / acc[k][0].sum()):.3f}"
                                         for k in cols) + " |")
    ece_cols = [k for k in cols if k.startswith("route") or k in ("bands any angle", "background gp")]
    lines += ["", "## Expected calibration error per shape class", "", "| class | " + " | ".join(ece_cols) + " |",
              "|---|" + "---|" * len(ece_cols)]
    for c in [*classes, "all"]:
        rs = [r for r in rows if c in ("all", r["class"])]
        cells = []
        for k in ece_cols:
            n, sp, si = (np.sum([r[b][k] for r in rs], 0) for b in ("bins", "bins_p", "bins_in"))
            cells.append(f"{float(np.abs(sp - si).sum() / n.sum()):.3f}")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines += ["", "Mean time per layout (P and the evidence, ms): " + ", ".join(
        f"{k} {np.mean([r['models'][k]['ms'] for r in rows]):.0f}" for k in names), ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", nargs="+", default=["random_shapes", "random_rings"])
    ap.add_argument("--layouts", nargs=2, type=int, default=[0, 21], metavar=("FIRST", "STOP"))
    ap.add_argument("--solver", default="rasec")
    ap.add_argument("--limits", nargs="?", const="", default=None, metavar="BUDGETS_JSON",
                    help="M = 10 mm, N = 5°, and RASEC's budgets from this any-shape JSON")
    ap.add_argument("--noise", type=float, default=0.0, help="probe noise std (softness units), the GP told the same")
    ap.add_argument("--folds", type=int, default=10)
    ap.add_argument("--temperatures", nargs="+", type=float, default=[1.0, 3.0, 10.0])
    ap.add_argument("--out", default=None, help="write OUT.md and OUT.json")
    args = ap.parse_args()
    out = run(args)
    text = report(out, args)
    print(text)
    if args.out:
        with open(args.out + ".md", "w") as f:
            f.write(text)
        with open(args.out + ".json", "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
