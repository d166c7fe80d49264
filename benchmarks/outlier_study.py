"""Outlier study: F1 of solvers with noisy readings plus outliers, against the same runs clean.

    python benchmarks/outlier_study.py [--layouts 30] [--offset 0] [--trials 5] [-j 2]
        [--solvers lattice rasec] [--rates 0 0.05 0.1] [--kinds mixed] [--robust on off]

Outlier kinds: the simulator's (uniform, zero, stuck, spike, mixed: ``[phantom] outlier_kind``)
and the study's own (:class:`OwnOutliers`: tune, flip, lost, stuckn, wide, spike2, burst, patch).

Every cell is the mean F1 over the episodes (60 probes, noise σ = 0.05 on a
0/1 phantom): ``--layouts`` random layouts (``random_rings``, layout seed =
offset + i, run seed i) plus ``--trials`` seeds of each fixed problem
(paper_two_rings, paper_three_rings). ``--offset 1000`` is the tuning set;
report on offset 0. Δ is the mean of the paired differences to the clean
(rate 0) run of the same episode, ± its standard error. ``--robust off`` disables the planner's
outlier handling (the baseline); ``--robust oracle`` knows which readings are bad and does not
tell them (each still spends its probe: the best any re-probing screen can do).

Columns: "wrong used" are bad readings more than 0.3 C off the truth that the map uses; "others
left out" the other readings it does not use; "fewer probes Δ" what the clean run had lost had
it stopped as many probes earlier as this one spent on re-probes (the oracle: on bad readings).

Under the clean-data cost of each setting it prints the re-probes per episode by reason, the
readings left out at the end by verdict (bad ones marked), and what F1 would be with those put
back on the same probes. ``--level adaptive`` runs the planner with the adaptive level.

``--pairing good`` draws the clean noise only for good readings (common random numbers): the
oracle then equals its clean run cut short, and Δ measures the screen, not how a changed noise
sequence moves a trajectory. ``--robust hide-flips`` / ``hide-between`` run the screen but do not
tell the bad readings that read like the other class / that lie between the classes (each still
spends its probe): where the screen's remaining loss comes from. Prints the machine and the
seconds taken.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

FIXED = ("paper_two_rings", "paper_three_rings")


#: the study's own outlier model (the one the screen was tuned on, layouts >= 1000): "tune" draws
#: one of flip, lost, stuckn, wide, spike2 per outlier; "burst" and "patch" were never tuned on
OWN_KINDS = ("tune", "flip", "lost", "stuckn", "wide", "spike2", "burst", "patch")


class OwnOutliers:
    """The study's own outliers on top of the simulator's clean noisy readings (λ, γ the
    phantom's readings, C = |λ − γ|, σ the noise std), seeded by the run seed:

    - ``flip``: the other class's reading plus noise — a wrong value that looks right;
    - ``lost``: a lost contact, min(λ, γ) + |N(0, (0.1 C)²)|;
    - ``stuckn``: the previous reading again plus a little noise (0.02 C);
    - ``wide``: uniform in [min − C/2, max + C/2];
    - ``spike2``: the clean reading ± U(1.5, 8)·C;
    - ``tune``: one of the five above per outlier (the tuning model);
    - ``burst`` (untuned): with probability rate/3 a lost contact starts and lasts 3 readings
      (the same value ± 0.01 C), so a re-probe inside a burst agrees with the bad reading;
    - ``patch`` (untuned): a bad 7 mm disk at a seeded place where every reading is uniform in
      [min, max] (rate: ignored; the share of bad readings follows from where the solver goes).
    """

    def __init__(self, kind, rate, lam, gam, noise, seed):
        self.kind, self.rate, self.noise = kind, rate, noise
        self.lam, self.gam = lam, gam
        self.lo, self.hi, self.C = min(lam, gam), max(lam, gam), abs(lam - gam)
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 4242]))
        self.last = None
        self.burst, self.bval = 0, None
        self.patch = self.rng.uniform(-18, 18, size=2)

    def _one(self, kind, clean):
        rng, C = self.rng, self.C
        if kind == "flip":
            soft = (clean - 0.5 * (self.lam + self.gam)) * (self.lam - self.gam) >= 0
            return (self.gam if soft else self.lam) + rng.normal(0, self.noise)
        if kind == "lost":
            return self.lo + abs(rng.normal(0, 0.1 * C))
        if kind == "stuckn":
            return (clean if self.last is None else self.last) + rng.normal(0, 0.02 * C)
        if kind == "wide":
            return rng.uniform(self.lo - 0.5 * C, self.hi + 0.5 * C)
        return clean + (1 if rng.random() < 0.5 else -1) * rng.uniform(1.5, 8.0) * C

    def __call__(self, x, clean):
        rng, bad, y = self.rng, False, clean
        if self.kind == "burst":
            if self.burst > 0:
                self.burst -= 1
                bad, y = True, self.bval + rng.normal(0, 0.01 * self.C)
            elif rng.random() < self.rate / 3:
                self.burst, self.bval = 2, self.lo + abs(rng.normal(0, 0.1 * self.C))
                bad, y = True, self.bval
        elif self.kind == "patch":
            if np.hypot(*(np.asarray(x) - self.patch)) <= 7.0:
                bad, y = True, rng.uniform(self.lo, self.hi)
        elif self.rate > 0 and rng.random() < self.rate:
            kinds = OWN_KINDS[1:6]
            bad = True
            y = self._one(kinds[int(rng.integers(5))] if self.kind == "tune" else self.kind, clean)
        self.last = y
        return float(y), bad


#: a tuning family of the study: random layouts with axis-aligned bands whose edges lie on the
#: 1 mm grid lines, so that grid points on an edge read the mid value (as the paper problems' do)
GRID_FAMILY = "random_rings_grid"


def _grid_layout(p, seed):
    from dataclasses import replace

    from rasec_opt.phantoms import Polygon

    layout = replace(p.phantom.random, seed=int(seed), max_angle_deg=0.0)
    snapped = []
    for b in layout.draw(p.workspace.size_mm):
        V = b.vertices()
        x0, y0 = np.round(V.min(axis=0))
        x1, y1 = np.round(V.max(axis=0))
        snapped.append(Polygon(((x0, y0), (x1, y0), (x1, y1), (x0, y1))))
    return replace(p, phantom=replace(p.phantom, regions=tuple(snapped), random=layout),
                   name=f"{GRID_FAMILY}[{seed}]")


#: ``--robust`` modes that run the screen but do not tell one class of bad readings (each still
#: spends its probe): those that read like the other class ("hide-flips": within 3 noise-σ of the
#: other class's value) or those between the classes ("hide-between": more than 3 σ from both)
HIDE = ("hide-flips", "hide-between")


def _hidden(hide, y, x, p, noise):
    lam, gam = p.phantom.softness_inside, p.phantom.softness_outside
    true_s = float(p.phantom.softness(np.asarray(x, dtype=float)[None, :])[0])
    other = gam if abs(true_s - lam) < abs(true_s - gam) else lam
    if hide == "hide-flips":
        return abs(y - other) <= 3 * noise
    return min(abs(y - lam), abs(y - gam)) > 3 * noise and min(lam, gam) < y < max(lam, gam)


def _episode(args):
    import functools

    import rasec_opt.planner as planner_module
    from rasec_opt.metrics import prf1
    from rasec_opt.planner import Planner
    from rasec_opt.problem import load_problem
    from rasec_opt.screen import Screen

    name, layout, seed, solver, rate, kind, robust, noise, pairing = args[:9]
    loo = len(args) > 9 and args[9]
    level = args[10] if len(args) > 10 else None
    p = load_problem("random_rings" if name == GRID_FAMILY else name)
    if name == GRID_FAMILY:
        p = _grid_layout(p, layout)
    elif layout is not None:
        p = p.with_layout(layout)
    own = kind in OWN_KINDS
    p = p.with_overrides(noise_std=noise, outlier_rate=0.0 if own or pairing == "good" else rate, outlier_kind="uniform" if own else kind)
    if level is not None:  # the planner's level: "adaptive" (mid-range of the readings) or a number
        p = p.with_overrides(model={"level": level if level == "adaptive" else float(level)})
    kv = {}
    hide = robust if robust in HIDE else None  # the screen on, and one class of bad readings not told
    if hide:
        robust = "reprobe"
    robust_mode = robust
    if robust not in ("default", "off", "reprobe", "oracle"):  # tuning: reprobe with screen thresholds k=v,k=v
        kv = dict(item.split("=") for item in robust.split(","))
        kv = {k: type(getattr(Screen(), k))(v) for k, v in kv.items()}
        robust_mode = "reprobe"
    planner_module.Screen = functools.partial(Screen, **kv)
    oracle = robust_mode == "oracle"  # outliers off, and a bad reading is not told (its probe is spent)
    if oracle:
        robust_mode = "off"
    sensor = None if robust_mode == "default" else {"outliers": robust_mode}
    planner = Planner(p, solver, seed=seed, sensor=sensor)
    # the same clean readings as run_episode (same noise stream), outliers on top
    noise_seed = np.random.SeedSequence([int(seed), 7919]).generate_state(1)[0]
    probe = p.phantom.probe(seed=int(noise_seed), grid_lookup=(p.workspace, p.grid_softness))
    extra = OwnOutliers(kind, rate, p.phantom.softness_inside, p.phantom.softness_outside, noise, seed) \
        if own else None
    flags, tail, bads = [], [], []
    C = abs(p.phantom.softness_inside - p.phantom.softness_outside)
    nbad = 0
    if pairing == "good":  # the clean stream advances only on good readings (common random numbers)
        from rasec_opt.phantoms import Probe

        gen = None if own else Probe(p.phantom, noise, seed=int(noise_seed), outlier_rate=rate, outlier_kind=kind,
                                     grid_lookup=(p.workspace, p.grid_softness))
        alt = np.random.default_rng(np.random.SeedSequence([int(seed), 5151]))
    for _ in range(p.n_probes):
        prop = planner.ask()
        if pairing == "good":
            x = prop.point_mm
            if own:
                true_s = float(p.phantom.softness(np.asarray(x, dtype=float)[None, :])[0])
                y, b = extra(x, true_s + alt.normal(0.0, noise))
            else:
                y, b = gen(x), gen.outliers[-1]
            if not b:
                y = probe(x)
            if own:
                extra.last = y
            else:
                gen._last = y
        else:
            y = probe(prop.point_mm)
            if extra is not None:
                y, b = extra(prop.point_mm, y)
            else:
                b = probe.outliers[-1]
        nbad += bool(b)
        if oracle and b:
            continue
        if hide and b and _hidden(hide, y, prop.point_mm, p, noise):
            continue
        true_s = float(p.phantom.softness(np.asarray(prop.point_mm, dtype=float)[None, :])[0])
        flags.append(bool(b) and abs(y - true_s) > 0.3 * C)  # a bad reading that is also wrong
        bads.append(bool(b))
        planner.tell(prop.point_mm, y)
        if p.n_probes - planner.n < 12:  # F1 after each of the last 12 probes (what a shorter episode gets)
            tail.append(float(prf1(planner.region_mask(), p.truth_mask)[2]))
    f1 = prf1(planner.region_mask(), p.truth_mask)[2]
    reprobes = sum(1 for s in planner.steps if s.proposal.get("reprobe"))
    why: dict[str, int] = {}  # what made the screen re-probe, and what it leaves out at the end
    for s, b in zip(planner.steps, bads):
        v = str(s.proposal.get("screen", ""))
        if v.startswith("suspect: "):
            w = v[9:] + (" (bad)" if b else "")
            why[w] = why.get(w, 0) + 1
    out = {}
    for st, b in zip(getattr(planner.screen, "status", ["map"] * planner.n), bads):
        if st != "map":
            w = st + (" (bad)" if b else "")
            out[w] = out.get(w, 0) + 1
    flags = np.asarray(flags, dtype=bool)
    used = np.ones(len(flags), dtype=bool)
    used[planner.left_out] = False
    if loo:  # how far each reading in the map is from its leave-one-out prediction, in its std
        from rasec_opt.screen import loo_prediction

        mu, sd = loo_prediction(planner.gp)
        z = np.abs(planner.gp.y - mu) / np.maximum(sd, 1e-300)
        w = flags[used]
        loo = {"z_wrong": z[w].tolist(), "z_good": z[~w].tolist()}
    # wrong readings (bad and more than 0.3 C off the truth) the map uses, other readings it leaves out
    diag = {**(loo or {}), "bad_used": int(np.sum(flags & used)), "good_out": int(np.sum(~flags & ~used)), "tail": tail,
            "wrong_at": np.flatnonzero(flags & used).tolist(), "why": why, "out": out}
    diag["f1_back"] = float(f1)
    if out:  # the same probes with every reading in the map
        planner.screen.status = ["map"] * len(planner.screen.status)
        planner.screen._rebuild_map()
        diag["f1_back"] = float(prf1(planner.region_mask(), p.truth_mask)[2])
    return args, float(f1), reprobes, nbad, diag


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layouts", type=int, default=30)
    ap.add_argument("--offset", type=int, default=0)
    ap.add_argument("--trials", type=int, default=5, help="seeds of each fixed problem")
    ap.add_argument("--fixed", nargs="*", default=list(FIXED), help="the fixed problems (--trials seeds each)")
    ap.add_argument("--family", default="random_rings", choices=["random_rings", GRID_FAMILY],
                    help="the random layouts: as drawn, or axis-aligned with edges on the grid lines (tuning)")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--solvers", nargs="*", default=["lattice", "rasec"])
    ap.add_argument("--rates", nargs="*", type=float, default=[0.0, 0.05, 0.10])
    ap.add_argument("--kinds", nargs="*", default=["mixed"],
                    help="simulator kinds (uniform zero stuck spike mixed) or the study's own (" + " ".join(OWN_KINDS) + ")")
    ap.add_argument("--robust", nargs="*", default=["default"], help="planner outliers option(s)")
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--level", default=None, help='the planner\'s level: "adaptive" or a number (default: the problem\'s)')
    ap.add_argument("--pairing", default="stream", choices=["stream", "good"],
                    help="stream: one noise stream per episode, drawn at every reading (a bad reading uses up a "
                         "draw, so the rest of the episode sees other noise than its clean run); good: the clean "
                         "readings' noise is drawn only for good readings, so the k-th good reading has the same "
                         "noise as the clean run's k-th (common random numbers: smaller SE, same expectation)")
    ap.add_argument("--log", default=None, metavar="PATH",
                    help="append each finished episode as a JSON line (the table can be rebuilt from it)")
    ap.add_argument("--loo", action="store_true",
                    help="also print, per cell, the leave-one-out residuals |y - mu_-i| / sd_-i at the end of the "
                         "episodes of the wrong readings the map uses and of the others")
    ap.add_argument("--table", default=None, metavar="PATH", help="only print the table of a --log file")
    a = ap.parse_args()
    if 0.0 not in a.rates:
        ap.error("--rates: include 0, the clean run every Δ is paired with")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
          f"python {platform.python_version()}, numpy {np.__version__}")
    eps = [(a.family, a.offset + i, i) for i in range(a.layouts)]
    eps += [(n, None, s) for n in a.fixed for s in range(a.trials)]
    jobs = []
    for name, layout, seed in eps:  # episode by episode, so a partial run has complete pairs
        for solver in a.solvers:
            for robust in a.robust:
                for rate in a.rates:
                    for kind in (a.kinds if rate > 0 else [a.kinds[0]]):
                        jobs.append((name, layout, seed, solver, rate, kind, robust, a.noise, a.pairing)
                                    + ((a.loo, a.level) if a.level else ((True,) if a.loo else ())))
    t0 = time.perf_counter()
    if a.log:
        os.makedirs(os.path.dirname(os.path.abspath(a.log)), exist_ok=True)
    if a.table:
        with open(a.table) as fh:
            out = [(tuple(r["job"] + ["stream"] * (len(r["job"]) == 8)), r["f1"], r["reprobes"], r.get("bad", 0),
                    {k: r.get(k, 0) for k in ("bad_used", "good_out", "tail", "why", "out", "f1_back")}) for r in map(json.loads, fh)]
    else:
        out = []
        with ProcessPoolExecutor(a.jobs) as ex:
            for k, f, n, nb, dg in ex.map(_episode, jobs, chunksize=1):
                out.append((k, f, n, nb, dg))
                if a.log:
                    with open(a.log, "a") as fh:
                        fh.write(json.dumps({"job": list(k), "f1": f, "reprobes": n, "bad": nb, **dg}) + "\n")
    res = {tuple(k)[:9]: (f, n, nb, dg) for k, f, n, nb, dg in out}
    done = [j for j in jobs if j[:9] in res]
    if len(done) < len(jobs):
        print(f"(partial: {len(done)} of {len(jobs)} episodes; cells average the episodes done in both)")
    print(f"\n{len(eps)} episodes per cell: {a.layouts} random layouts (offset {a.offset}) + "
          f"{a.trials} seeds x {', '.join(a.fixed)}; noise σ = {a.noise}, each problem's n_probes (60 for the random layouts)\n")
    print("| solver | outliers | rate | kind | F1 | Δ vs clean | ± SE | worst Δ | re-probes | bad readings "
          "| wrong used | others left out | fewer probes Δ | episodes |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for solver in a.solvers:
        for robust in a.robust:
            for rate in a.rates:
                for kind in (a.kinds if rate > 0 else [a.kinds[0]]):
                    pairs = [((n, l, s, solver, 0.0, a.kinds[0], robust, a.noise, a.pairing),
                              (n, l, s, solver, rate, kind, robust, a.noise, a.pairing)) for n, l, s in eps]
                    pairs = [(c, k) for c, k in pairs if c in res and k in res]
                    if not pairs:
                        continue
                    clean = np.array([res[c][0] for c, _ in pairs])
                    f = np.array([res[k][0] for _, k in pairs])
                    rp = np.mean([res[k][1] for _, k in pairs])
                    nb = np.mean([res[k][2] for _, k in pairs])
                    def short(c, k, robust=robust):  # what the clean run would lose with the probes this one spent on bad readings
                        tail, m = res[c][3].get("tail") or [], res[k][1] if robust != "oracle" else res[k][2]
                        return tail[-1 - m] - tail[-1] if tail and m < len(tail) else float("nan")
                    sh = np.nanmean([short(c, k) for c, k in pairs])
                    bu = np.mean([res[k][3]["bad_used"] for _, k in pairs])
                    go = np.mean([res[k][3]["good_out"] for _, k in pairs])
                    d = f - clean
                    se = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")
                    print(f"| {solver} | {robust} | {rate:.2f} | {kind if rate else '-'} | {f.mean():.3f} | "
                          f"{d.mean():+.3f} | {se:.3f} | {d.min():+.3f} | {rp:.1f} | {nb:.1f} | {bu:.1f} | {go:.1f} | {sh:+.3f} | {len(pairs)} |")
    for solver in a.solvers:  # what each setting costs on clean data, against the first
        for robust in a.robust[1:]:
            keys = [((n, l, s, solver, 0.0, a.kinds[0], a.robust[0], a.noise, a.pairing),
                     (n, l, s, solver, 0.0, a.kinds[0], robust, a.noise, a.pairing)) for n, l, s in eps]
            d = np.array([res[k][0] - res[b][0] for b, k in keys if b in res and k in res])
            if len(d) > 1:
                print(f"clean data, {solver}: {robust} - {a.robust[0]} = {d.mean():+.4f} ± {d.std(ddof=1) / np.sqrt(len(d)):.4f} "
                      f"(worst {d.min():+.3f}, {int(np.sum(d != 0))} of {len(d)} episodes changed)")
            ks = [k for _, k in keys if k in res]
            why, out = {}, {}
            for k in ks:
                for w, n in (res[k][3].get("why") or {}).items():
                    why[w] = why.get(w, 0) + n
                for w, n in (res[k][3].get("out") or {}).items():
                    out[w] = out.get(w, 0) + n
            if ks and (why or out):  # where the clean cost comes from: re-probes spent, readings left out
                back = np.mean([res[k][3].get("f1_back", res[k][0]) - res[k][0] for k in ks])
                print("  re-probed per episode: " + ", ".join(f"{w} {n / len(ks):.2f}" for w, n in sorted(why.items()))
                      + "; left out at the end: " + (", ".join(f"{w} {n / len(ks):.2f}" for w, n in sorted(out.items())) or "none")
                      + f"; F1 with them put back: {back:+.4f}")
    if a.loo:
        print("\nleave-one-out residual z = |y - mu_-i| / sd_-i at the end (readings in the map):")
        for k in sorted({j[3:9] for j in jobs if j[4] > 0}, key=str):
            zw = np.concatenate([res[j[:9]][3].get("z_wrong", []) for j in jobs if j[3:9] == k and j[:9] in res] or [[]])
            zg = np.concatenate([res[j[:9]][3].get("z_good", []) for j in jobs if j[3:9] == k and j[:9] in res] or [[]])
            if len(zw) and len(zg):
                print(f"  {k[0]} {k[3]} {k[1]:.2f} {k[2]}: wrong {len(zw)} median {np.median(zw):.2f}, good {len(zg)} "
                      f"median {np.median(zg):.2f}; z > 2: {int(np.sum(zw > 2))} wrong, {int(np.sum(zg > 2))} good")
    print(f"\n{time.perf_counter() - t0:.0f} s with {a.jobs} workers")


if __name__ == "__main__":
    main()
