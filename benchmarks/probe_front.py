"""The probe front: F1 of ``route`` and RASEC against the number of probes, within RASEC's energy.

    python benchmarks/probe_front.py [--probes 60 90 120 180] [--layouts 25] [--seeds 5]
        [--rings-layouts N] [--families random_shapes oval c_groove random_rings] [--scales 1.5 2] [--no-lattice]
        [-j 1] [--out benchmarks/results/probe_front] [--no-cache]
    python benchmarks/probe_front.py --plot benchmarks/results/probe_front.json   # its figure, OUT.png

Report-only (nothing is tuned here): random families run layouts 0..layouts−1 (layout =
seed), the image phantoms seeds 0..seeds−1, with their own noise. For every family and
probe count n:

1. RASEC (θ = 0.5, K_d = K_β = 0.5) with n probes, unconstrained (its steps past
   M = 10 mm or N = 5° counted, not stopped);
2. ``route`` with n probes under M = 10 mm, N = 5° and both episode budgets set to RASEC's
   own mean travel and rotation at n probes in the same run (the targets' setting at 60);
3. the energy axis: ``route`` at the first probe count with both budgets × each ``--scales``
   factor of RASEC's;
4. a no-energy reference (``--no-lattice`` skips it): a uniform k × k lattice of cell
   centres, k = round(√n), no limits and no planning, its readings (the problem's own noise,
   the seed's) mapped by ``route``'s own map (the evidence map over its band model and the
   background GP): what n probes can tell at all, wherever they are placed evenly.

Every finished episode is kept in ``OUT.cells/`` (the any-shape study's cell files, keyed by
the code digest of the solver), so a stopped run resumes. Writes ``OUT.json`` (every cell,
per-layout F1 included) and ``OUT.md`` (the tables, the probes ``route`` needs to reach each
target, the machine, wall and CPU time). Same seed, same result. Units: mm and degrees.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.bench import EpisodeBatch
from rasec_opt.bench_report import machine_line
from rasec_opt.config import json_text
from rasec_opt.stats import mean_se
from rasec_opt.studies.cells import CellCache, missing, run_cells
from rasec_opt.studies.code_digest import solver_digest
from rasec_opt.studies.shapes import FREE, RASEC, STEP_LIMITS

#: (problem, random layouts?) the front can run
FAMILIES = {"random_shapes": True, "oval": False, "c_groove": False, "random_rings": True}
#: the F1 targets outside the per-class bar (M = 10 mm, N = 5°, RASEC's budgets, 60 probes)
TARGETS = {"random_shapes": 0.90, "oval": 0.95, "c_groove": 0.85, "random_rings": 0.93}
#: the per-class bar: RASEC's F1 at the targets' probe count plus this
CLASS_MARGIN = 0.05
TARGET_PROBES = 60


def _args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--probes", nargs="+", type=int, default=[60, 90, 120, 180])
    ap.add_argument("--layouts", type=int, default=25, help="random families: layouts 0..N−1")
    ap.add_argument("--rings-layouts", type=int, default=None, help="random_rings: layouts 0..N−1 (default: --layouts)")
    ap.add_argument("--seeds", type=int, default=5, help="image phantoms: seeds 0..N−1")
    ap.add_argument("--families", nargs="+", default=list(FAMILIES))
    ap.add_argument("--scales", nargs="*", type=float, default=[1.5, 2.0],
                    help="route at the first --probes with RASEC's budgets times each factor (none: the flag alone)")
    ap.add_argument("--no-lattice", action="store_true", help="skip the uniform-lattice reference")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--out", default="benchmarks/results/probe_front")
    ap.add_argument("--no-cache", action="store_true", help="neither read nor write OUT.cells/")
    ap.add_argument("--plot", metavar="JSON", default=None,
                    help="draw the figure of a run's JSON (beside it, .png) and stop; nothing is run")
    a = ap.parse_args(argv)
    if not a.probes or any(not 2 <= n <= 1000 for n in a.probes) or len(set(a.probes)) != len(a.probes):
        ap.error(f"--probes: expected distinct integers in 2..1000, got {a.probes}")
    a.probes = sorted(a.probes)
    if a.rings_layouts is None:
        a.rings_layouts = a.layouts
    for name in ("layouts", "rings_layouts", "seeds", "jobs"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')}: expected a positive integer, got {getattr(a, name)}")
    if any(not (math.isfinite(s) and s > 0) for s in a.scales):
        ap.error(f"--scales: expected positive finite factors, got {a.scales}")
    bad = [f for f in a.families if f not in FAMILIES]
    if bad:
        ap.error(f"--families: unknown {', '.join(bad)}; expected some of {', '.join(FAMILIES)}")
    return a


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _trials(a, fam: str) -> int:
    return (a.rings_layouts if fam == "random_rings" else a.layouts) if FAMILIES[fam] else a.seeds


def _stage1(a) -> tuple[EpisodeBatch, dict]:
    b = EpisodeBatch(1)
    M, N = STEP_LIMITS
    keys = {(fam, n): b.add(fam, "rasec", RASEC, trials=_trials(a, fam), curves=False, changes={"n_probes": n},
                            max_step_mm=M, max_base_rotation_deg=N)
            for fam in a.families for n in a.probes}
    return b, keys


def _stage2(a, rasec: dict, res: dict) -> tuple[EpisodeBatch, dict]:
    b = EpisodeBatch(1)
    M, N = STEP_LIMITS
    keys = {}
    for (fam, n), k in rasec.items():
        eps = res[k]
        travel, rot = float(np.mean([e["travel_mm"] for e in eps])), float(np.mean([e["rotation_deg"] for e in eps]))
        for s in [1.0, *(a.scales if n == a.probes[0] else [])]:
            keys[(fam, n, s)] = b.add(fam, "route", None, trials=len(eps), curves=False, changes={"n_probes": n},
                                      max_step_mm=M, max_base_rotation_deg=N, total_travel_mm=s * travel,
                                      total_base_rotation_deg=s * rot)
    return b, keys


def lattice_f1(fam: str, seed: int, n: int) -> dict:
    """F1 of ``route``'s map over a k × k lattice of cell centres (k = round(√n)), no limits, no
    planning: the problem's readings (its noise, the seed's stream, as an episode's) told in order."""
    from rasec_opt.metrics import prf1
    from rasec_opt.planner import Planner
    from rasec_opt.problem import load_problem

    p = load_problem(fam).with_layout(seed)
    k = max(1, round(math.sqrt(n)))
    (x0, x1), (y0, y1) = ((float(ax[0]), float(ax[-1])) for ax in p.workspace.axes)
    xs = x0 + (np.arange(k) + 0.5) * (x1 - x0) / k
    ys = y0 + (np.arange(k) + 0.5) * (y1 - y0) / k
    pts = [(x, y) for j, y in enumerate(ys) for x in (xs if j % 2 == 0 else xs[::-1])]
    p = p.with_overrides(n_probes=len(pts), **FREE)
    planner = Planner(p, "route", seed=seed)
    noise_seed = np.random.SeedSequence([int(seed), 7919]).generate_state(1)[0]
    probe = p.phantom.probe(seed=int(noise_seed), grid_lookup=(p.workspace, p.grid_softness))
    for q in pts:
        q = np.asarray(q, dtype=float)
        planner.tell(q, probe(q))
    f1 = float(prf1(planner.region_mask(), p.truth_mask)[2])
    from rasec_opt.shapes import layout_class
    return {"seed": seed, "f1": f1, "probes": len(pts),
            "shape_class": layout_class(p.phantom.random) if p.phantom.random is not None else None}


def _cell_row(kind: str, fam: str, n: int, scale: float, eps: list, extra: dict | None = None) -> dict:
    f1 = [float(e["f1"]) for e in eps]
    m, se = mean_se(f1)
    row = {"kind": kind, "problem": fam, "probes": n, "budget_scale": scale, "trials": len(eps), "f1": m, "f1_se": se,
           "f1_trials": f1, "seeds": [int(e["seed"]) for e in eps],
           "shape_classes": [e.get("shape_class") for e in eps]}
    if kind != "lattice":
        row.update(travel_mm=float(np.mean([e["travel_mm"] for e in eps])),
                   rotation_deg=float(np.mean([e["rotation_deg"] for e in eps])),
                   violations=int(sum(e["violations"] for e in eps)),
                   budget_violations=int(sum(e.get("budget_violations", 0) for e in eps)))
    return {**row, **(extra or {})}


def _class_f1(row: dict, cls: str | None) -> float:
    v = [f for f, c in zip(row["f1_trials"], row["shape_classes"]) if cls is None or c == cls]
    return float(np.mean(v)) if v else math.nan


def _needed(ns: list[int], f1s: list[float], bar: float) -> str:
    """The probes where the F1 curve first reaches ``bar``: measured at a point, or linear between
    the two measured counts that straddle it; past the last one, "> n"."""
    for i, (n, f) in enumerate(zip(ns, f1s)):
        if f >= bar:
            if i == 0:
                return f"≤ {n}"
            n0, f0 = ns[i - 1], f1s[i - 1]
            return f"≈ {n0 + (bar - f0) / (f - f0) * (n - n0):.0f}" if f > f0 else f"{n}"
    return f"> {ns[-1]}"


def report(a, rows: list[dict], info: dict) -> list[str]:
    ns = a.probes
    get = {(r["kind"], r["problem"], r["probes"], r["budget_scale"]): r for r in rows}
    lines = ["# The probe front: `route` and RASEC against the number of probes", "",
             (f"Report-only. Random families: layouts 0..{a.layouts - 1} (layout = seed; random_rings 0..{a.rings_layouts - 1}); image phantoms: seeds "
              f"0..{a.seeds - 1}, their own noise. RASEC (θ = 0.5, K_d = K_β = 0.5) runs unconstrained (steps past "
              "M or N counted); `route` under M = 10 mm, N = 5° and both budgets RASEC's own mean travel and "
              "rotation at the same probe count in this run. *lattice*: a k × k lattice of cell centres "
              "(k = round(√n): "
              + ", ".join(f"{n} → {round(math.sqrt(n)) ** 2}" for n in ns)
              + " probes), no limits, mapped by `route`'s own map (evidence over its band model and the "
              "background GP). F1 mean ± standard error."), ""]
    classes = {}
    for fam in a.families:
        r0 = get[("rasec", fam, ns[0], 1.0)]
        classes[fam] = [None] + sorted({c for c in r0["shape_classes"] if c not in (None, "bands")})
    head = "| family / class | n | " + " | ".join(f"RASEC {n}" for n in ns) + " | " + " | ".join(
        f"route {n}" for n in ns) + (" | " + " | ".join(f"lattice {n}" for n in ns) if not a.no_lattice else "") + " |"
    lines += ["## F1 against the number of probes", "", head,
              "|---|---|" + "---|" * (len(ns) * (2 if a.no_lattice else 3))]
    for fam in a.families:
        for c in classes[fam]:
            rr = [get[("rasec", fam, n, 1.0)] for n in ns]
            ro = [get[("route", fam, n, 1.0)] for n in ns]
            cnt = sum(1 for x in rr[0]["shape_classes"] if c is None or x == c)
            fmt = (lambda r: f"{r['f1']:.3f} ± {r['f1_se']:.3f}") if c is None else (lambda r, c=c: f"{_class_f1(r, c):.3f}")
            cells = [fmt(r) for r in rr] + [fmt(r) for r in ro]
            if not a.no_lattice:
                cells += [fmt(get[("lattice", fam, n, 1.0)]) for n in ns]
            lines.append(f"| {fam if c is None else '  ' + c} | {cnt} | " + " | ".join(cells) + " |")
    lines += ["", "RASEC's consumption (the budgets `route` is held to) and its steps past M or N per episode:", "",
              "| family | " + " | ".join(f"{n} probes" for n in ns) + " |", "|---|" + "---|" * len(ns)]
    for fam in a.families:
        cells = []
        for n in ns:
            r = get[("rasec", fam, n, 1.0)]
            cells.append(f"{r['travel_mm']:.0f} mm / {r['rotation_deg']:.0f}° ({r['violations'] / r['trials']:.0f})")
        lines.append(f"| {fam} | " + " | ".join(cells) + " |")
    viol = sum(r["violations"] + r["budget_violations"] for r in rows if r["kind"] == "route")
    lines += ["", f"`route`'s steps past M, N or a budget, every cell: {viol}."]
    if a.scales:
        sc = [1.0, *a.scales]
        lines += ["", f"## The energy axis: `route` at {ns[0]} probes, budgets × RASEC's at {ns[0]}", "",
                  "| family / class | " + " | ".join(f"× {s:g}" for s in sc) + f" | RASEC {ns[0]} |",
                  "|---|" + "---|" * (len(sc) + 1)]
        for fam in a.families:
            for c in classes[fam]:
                ro = [get[("route", fam, ns[0], s)] for s in sc]
                r0 = get[("rasec", fam, ns[0], 1.0)]
                if c is None:
                    cells = [f"{r['f1']:.3f} ± {r['f1_se']:.3f} ({r['travel_mm']:.0f} mm / {r['rotation_deg']:.0f}°)"
                             for r in ro] + [f"{r0['f1']:.3f}"]
                else:
                    cells = [f"{_class_f1(r, c):.3f}" for r in ro] + [f"{_class_f1(r0, c):.3f}"]
                lines.append(f"| {fam if c is None else '  ' + c} | " + " | ".join(cells) + " |")
    lines += ["", "## Probes `route` needs to reach each target (within RASEC's energy at that probe count)", "",
              ("Linear between the two measured probe counts that straddle the bar; \"> n\": not reached at the "
               f"largest count measured. Class bars: RASEC's F1 at {TARGET_PROBES} probes on the class + "
               f"{CLASS_MARGIN}."), "",
              "| target | bar | route " + " | route ".join(str(n) for n in ns) + " | route needs | RASEC needs |"
              + (" lattice needs |" if not a.no_lattice else ""),
              "|---|---|" + "---|" * (len(ns) + 2 + (0 if a.no_lattice else 1))]
    need = {}
    for fam in a.families:
        for c in classes[fam]:
            if c is None and fam not in TARGETS:
                continue
            if c is not None and TARGET_PROBES not in ns:
                continue
            bar = TARGETS[fam] if c is None else _class_f1(get[("rasec", fam, TARGET_PROBES, 1.0)], c) + CLASS_MARGIN
            f = {k: [_class_f1(get[(k, fam, n, 1.0)], c) for n in ns]
                 for k in ("route", "rasec", *(() if a.no_lattice else ("lattice",)))}
            need[f"{fam}/{c or 'all'}"] = {"bar": bar, **{k: _needed(ns, v, bar) for k, v in f.items()}}
            lines.append(f"| {fam if c is None else fam + ' ' + c} | {bar:.3f} | "
                         + " | ".join(f"{x:.3f}" for x in f["route"]) + f" | {_needed(ns, f['route'], bar)} | "
                         + f"{_needed(ns, f['rasec'], bar)} |"
                         + (f" {_needed(ns, f['lattice'], bar)} |" if not a.no_lattice else ""))
    info["needed"] = need
    lines += ["", (f"`{info['command']}`: {info['wall_s']:.0f} s wall, {info['cpu_s']:.0f} s CPU ({info['episodes_run']} "
                   f"episodes run, {info['episodes_reused']} read back from the cache, {info['lattice_maps']} lattice "
                   f"maps); code digests " + ", ".join(f"{k} {v}" for k, v in info["code_digests"].items())
                   + f"; {machine_line()}."), ""]
    return lines


def plot(path: str) -> Path:
    """The front of a run's JSON at ``path``, one panel per family and one per shape class of
    random_shapes: F1 against probes for RASEC, ``route`` and the lattice, the target's bar dashed."""
    import json

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        run = json.loads(Path(path).read_text())
        rows, ns, fams = run["rows"], run["probes"], run["families"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f"probe_front.py: --plot: {path}: expected a JSON this script wrote ({exc})", file=sys.stderr)
        raise SystemExit(2) from None
    get = {(r["kind"], r["problem"], r["probes"], r["budget_scale"]): r for r in rows}
    panels = [(f, None) for f in fams]
    if "random_shapes" in fams:
        cls = sorted({c for c in get[("rasec", "random_shapes", ns[0], 1.0)]["shape_classes"] if c})
        panels += [("random_shapes", c) for c in cls]
    cols = 4
    fig, axs = plt.subplots(-(-len(panels) // cols), cols, figsize=(11, 2.6 * -(-len(panels) // cols)),
                            sharex=True, squeeze=False)
    style = {"rasec": ("RASEC (unconstrained)", "tab:gray", "o"), "route": ("route (M, N, RASEC's energy)", "tab:blue", "s"),
             "lattice": ("lattice, no limits", "tab:green", "^")}
    for ax, (fam, c) in zip(axs.flat, panels):
        for kind, (label, color, mark) in style.items():
            if (kind, fam, ns[0], 1.0) in get:
                ax.plot(ns, [_class_f1(get[(kind, fam, n, 1.0)], c) for n in ns], marker=mark, color=color,
                        label=label, lw=1.2, ms=4)
        bar = (TARGETS.get(fam) if c is None else
               _class_f1(get[("rasec", fam, TARGET_PROBES, 1.0)], c) + CLASS_MARGIN if TARGET_PROBES in ns else None)
        if bar is not None:
            ax.axhline(bar, color="tab:red", ls="--", lw=1, label="target (class: RASEC at 60 + 0.05)")
        ax.set_title(fam if c is None else f"random_shapes: {c}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.set_xticks(ns)
        ax.tick_params(labelsize=8)
    for ax in axs.flat[len(panels):]:
        ax.axis("off")
    for ax in axs[-1]:
        ax.set_xlabel("probes", fontsize=8)
    axs[0][0].set_ylabel("F1", fontsize=8)
    spare = list(axs.flat[len(panels):])
    h, lab = axs[0][0].get_legend_handles_labels()
    (spare[0] if spare else axs[0][0]).legend(h, lab, fontsize=8 if spare else 7, loc="center" if spare else "lower right")
    fig.tight_layout()
    out = Path(path).with_suffix(".png")
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def main(argv=None) -> None:
    a = _args(argv)
    if a.plot:
        print(plot(a.plot))
        return
    t0, c0 = time.time(), _cpu()
    out = Path(a.out)
    digest = {s: solver_digest(s) for s in ("rasec", "route")}
    cache = None if a.no_cache else CellCache(out.parent / (out.name + ".cells"))
    b1, k1 = _stage1(a)
    todo = sum(len(v) for v in missing(b1, cache).values())
    print(f"stage 1: RASEC, {todo} of {sum(k[4] for k in b1.cells)} episodes to run", flush=True)
    res = run_cells(b1, cache, a.jobs)
    b2, k2 = _stage2(a, k1, res)
    todo2 = sum(len(v) for v in missing(b2, cache).values())
    print(f"stage 2: route, {todo2} of {sum(k[4] for k in b2.cells)} episodes to run", flush=True)
    done = [0]

    def progress(_ep):
        done[0] += 1
        if done[0] % 20 == 0 or done[0] == todo2:
            print(f"  {done[0]}/{todo2} route episodes, {time.time() - t0:.0f} s", flush=True)

    res.update(run_cells(b2, cache, a.jobs, progress=progress))
    rows = [_cell_row("rasec", fam, n, 1.0, res[k]) for (fam, n), k in k1.items()]
    rows += [_cell_row("route", fam, n, s, res[k]) for (fam, n, s), k in k2.items()]
    maps = 0
    if not a.no_lattice:
        print("lattice reference", flush=True)
        for fam in a.families:
            for n in a.probes:
                eps = [lattice_f1(fam, seed, n) for seed in range(_trials(a, fam))]
                maps += len(eps)
                rows.append(_cell_row("lattice", fam, n, 1.0, eps, {"lattice_probes": eps[0]["probes"]}))
    total = sum(k[4] for k in (*b1.cells, *b2.cells))
    cmd = "python benchmarks/probe_front.py " + " ".join(sys.argv[1:] if argv is None else argv)
    info = {"command": cmd, "wall_s": time.time() - t0, "cpu_s": _cpu() - c0, "episodes_run": todo + todo2,
            "episodes_reused": total - todo - todo2, "lattice_maps": maps, "code_digests": digest,
            "machine": machine_line()}
    text = report(a, rows, info)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json_text({**vars(a), **info, "rows": rows}, indent=1))
    out.with_suffix(".md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
