"""The "any shape" study as Markdown: the table within RASEC's energy, each shape class
against RASEC + 0.05, the freedom check, the noise variant and every target, measured
against its bar, met or not (:mod:`.shapes` plans and runs the cells).

A difference between two rows (free − limited, noisy − clean) pairs their episodes by
seed and uses only the seeds both have.
"""

from __future__ import annotations

import math
from typing import Any

from ..robots import default_robot, robot_model
from ..stats import paired_diff, plus_minus
from .shapes import LABELS, LAYOUTS_PER_TRIAL, NOISE_STD, SHAPE_FAMILIES

__all__ = ["F1_TARGETS", "shapes_targets", "shapes_text"]

#: (problem, robot, F1 bar) of the targets under M, N and RASEC's budgets; robot 0: the default
#: robot, 1: the study's other robot (the first robot model with a ``study_rotation_scale``)
F1_TARGETS = (("random_shapes", 0, 0.90), ("oval", 0, 0.95), ("c_groove", 0, 0.85), ("paper_two_rings", 0, 0.98),
              ("paper_three_rings", 0, 0.97), ("random_rings", 0, 0.93), ("paper_two_rings", 1, 0.96),
              ("random_rings", 1, 0.91))
#: every shape class at least RASEC's F1 plus this
CLASS_MARGIN = 0.05
#: probe noise may cost at most this much F1 on every family
NOISE_COST = 0.02
#: the freedom check holds when the free mean is at least the limited one less this
FREEDOM_SLACK = 0.01
#: the targets' own setting: seeds on fixed problems (random families: LAYOUTS_PER_TRIAL times as many layouts)
TARGET_TRIALS = 10


def _label(fam: str, robot: str) -> str:
    return LABELS.get(fam, fam) + ("" if robot == default_robot() else f", {robot_model(robot).label or robot}")


def _find(rows, fam, robot, solver, cond, variant="clean", cls=None):
    return next((r for r in rows if (r["problem"], r["robot"], r["solver"], r["condition"], r["variant"],
                                     r["shape_class"]) == (fam, robot, solver, cond, variant, cls)), None)


def _cell(r) -> str:
    return "—" if r is None else plus_minus(r["f1"], r["f1_se"])


def _groups(rows):
    return list(dict.fromkeys((r["problem"], r["robot"]) for r in rows if r["shape_class"] is None))


def _paired(a: dict, b: dict) -> tuple[float, float]:
    """Mean of a − b over the seeds both rows have, ± SE."""
    fb = dict(zip(b["seeds"], b["f1_trials"]))
    common = [(f, fb[s]) for s, f in zip(a["seeds"], a["f1_trials"]) if s in fb]
    if not common:
        return math.nan, math.nan
    return paired_diff([x for x, _ in common], [y for _, y in common])


def _mark(ok: bool | None) -> str:
    return "" if ok is None else (" ✓" if ok else " ✗")


def _solvers(rows) -> list[str]:
    return list(dict.fromkeys(r["solver"] for r in rows if r["condition"] in ("limits", "free")))


def _class_table(rows, fam, robot, solvers) -> list[str]:
    cls_rows = [r for r in rows if r["shape_class"] is not None and (r["problem"], r["robot"]) == (fam, robot)]
    lines = [f"Per shape class, {_label(fam, robot)}: each solver against RASEC + {CLASS_MARGIN} (✓: at or above it):",
             "", "| class | layouts | RASEC | bar | " + " | ".join(solvers) + " |",
             "|---|---|---|---|" + "---|" * len(solvers)]
    met = dict.fromkeys(solvers, 0)
    classes = list(dict.fromkeys(r["shape_class"] for r in cls_rows))
    for c in classes:
        ra = _find(rows, fam, robot, "rasec", "rasec", cls=c)
        bar = None if ra is None else ra["f1"] + CLASS_MARGIN
        cells = []
        for s in solvers:
            r = _find(rows, fam, robot, s, "limits", cls=c)
            ok = None if r is None or bar is None else r["f1"] >= bar
            met[s] += bool(ok)
            cells.append(("—" if r is None else f"{r['f1']:.3f}") + _mark(ok))
        ra_f1, bar_s = ("—", "—") if ra is None else (f"{ra['f1']:.3f}", f"{bar:.3f}")
        lines.append(f"| {c} | {ra['trials'] if ra else '—'} | {ra_f1} | {bar_s} | " + " | ".join(cells) + " |")
    lines.append("| classes at the bar | | | | " + " | ".join(f"{met[s]}/{len(classes)}" for s in solvers) + " |")
    return lines + [""]


def _free_seeds(rows) -> str:
    """Where the freedom check ran on fewer seeds than the limits rows: say on which."""
    short = {(r["problem"], r["robot"]): r["trials"] for r in rows if r["condition"] == "free" and r["shape_class"] is None}
    full = {(r["problem"], r["robot"]): r["trials"] for r in rows if r["condition"] == "limits" and r["shape_class"] is None}
    fewer = sorted({f"{short[g]} of {full[g]}" for g in short if g in full and short[g] < full[g]})
    return f", on the first {' / '.join(fewer)} seeds or layouts" if fewer else ""


def shapes_targets(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every target, per solver: ``{"target", "solver", "measured" (text), "met" (bool or None: not run)}``."""
    solvers = _solvers(rows)
    out = []
    robots = list(dict.fromkeys(r for _, r, _ in SHAPE_FAMILIES))
    for fam, role, bar in F1_TARGETS:
        if role >= len(robots):
            continue
        robot = robots[role]
        label = f"{_label(fam, robot)} ≥ {bar:.2f}"
        for s in ["rasec", *solvers]:
            r = _find(rows, fam, robot, s, "rasec" if s == "rasec" else "limits")
            out.append({"target": label, "solver": s, "measured": "—" if r is None else f"{r['f1']:.3f}",
                        "met": None if r is None else r["f1"] >= bar})
    groups = _groups(rows)
    for s in solvers:
        fams = [g for g in groups if any(r["shape_class"] for r in rows if (r["problem"], r["robot"]) == g)]
        n = met = 0
        for fam, robot in fams:
            for c in dict.fromkeys(r["shape_class"] for r in rows if (r["problem"], r["robot"]) == (fam, robot)
                                   and r["shape_class"] is not None):
                ra, r = _find(rows, fam, robot, "rasec", "rasec", cls=c), _find(rows, fam, robot, s, "limits", cls=c)
                if ra is not None and r is not None:
                    n += 1
                    met += r["f1"] >= ra["f1"] + CLASS_MARGIN
        out.append({"target": f"every shape class ≥ RASEC + {CLASS_MARGIN}", "solver": s,
                    "measured": f"{met}/{n} classes" if n else "—", "met": (met == n) if n else None})
    for s in solvers:
        worst, where, n = (math.inf, math.nan), "", 0
        for fam, robot in groups:
            a, c = _find(rows, fam, robot, s, "limits", "noise"), _find(rows, fam, robot, s, "limits")
            if a is None or c is None:
                continue
            d = _paired(a, c)
            n += 1
            if d[0] < worst[0]:
                worst, where = d, _label(fam, robot)
        out.append({"target": f"σ = {NOISE_STD} costs ≤ {NOISE_COST}", "solver": s,
                    "measured": f"{plus_minus(*worst, signed=True)} (worst: {where}; {n} families)" if n else "—",
                    "met": (worst[0] >= -NOISE_COST) if n else None})
    for s in solvers:
        R = [r for r in rows if r["solver"] == s and r["condition"] != "rasec" and r["shape_class"] is None]
        bad = sum(r["violations"] + r["budget_violations"] for r in R)
        out.append({"target": "zero step or budget violations", "solver": s,
                    "measured": f"{bad} steps" if R else "—", "met": (bad == 0) if R else None})
    for s in solvers:
        n = held = 0
        for fam, robot in groups:
            a, f = _find(rows, fam, robot, s, "limits"), _find(rows, fam, robot, s, "free")
            if a is not None and f is not None:
                n += 1
                held += _paired(f, a)[0] >= -FREEDOM_SLACK
        out.append({"target": "freedom check on every family", "solver": s,
                    "measured": f"{held}/{n} families" if n else "not run", "met": (held == n) if n else None})
    return out


def _targets_table(rows, trials) -> list[str]:
    solvers = _solvers(rows)
    cols = ["rasec", *solvers]
    T = shapes_targets(rows)
    small = trials < TARGET_TRIALS
    lines = [("Against the targets (M = 10 mm, N = 5° (UR5: 0.5°), both budgets RASEC's own mean consumption, "
              "60 probes; ✓ met, ✗ not; RASEC runs unconstrained, shown for reference)"
              + (f" — **a small run**: the targets ask for {TARGET_TRIALS} seeds and layouts "
                 f"0..{LAYOUTS_PER_TRIAL * TARGET_TRIALS - 1}, this is {trials} and 0..{LAYOUTS_PER_TRIAL * trials - 1}"
                 if small else "") + ":"), "",
             "| target | " + " | ".join("RASEC" if c == "rasec" else c for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for label in dict.fromkeys(t["target"] for t in T):
        by = {t["solver"]: t for t in T if t["target"] == label}
        cells = [("" if c not in by else by[c]["measured"] + (_mark(by[c]["met"]) if c != "rasec" else ""))
                 for c in cols]
        lines.append(f"| {label} | " + " | ".join(c or "" for c in cells) + " |")
    return lines + ["", ("Step time (`route` ≤ 20 ms median at 51², ≤ 50 ms at 101²) is measured in "
                         "`benchmarks/bench_route_speed.py`, not here."), ""]


def shapes_text(rows: list[dict[str, Any]], trials) -> list[str]:
    """Markdown: the "any shape" table, its shape classes, the freedom check, the noise variant and the targets."""
    solvers = list(dict.fromkeys(r["solver"] for r in rows if r["condition"] == "limits"))
    head = "| family | RASEC (violations / episode) | " + " | ".join(solvers) + " |"
    sep = "|---|---|" + "---|" * len(solvers)
    lines = ["### Any shape — F1 within RASEC's energy, M = 10 mm, N = 5° (UR5: 0.5°), 60 probes", "",
             ("RASEC (θ = 0.5, K_d = K_β = 0.5) runs unconstrained, its steps past M or N counted; every other "
              "column is a constrained solver under M, N and both episode budgets set to RASEC's own mean travel "
              "and rotation on the same problem in the same run (paired by seed). F1 mean ± standard error; "
              f"random families: layouts 0..{LAYOUTS_PER_TRIAL * trials - 1} (layout = seed), fixed problems: "
              f"seeds 0..{trials - 1}."), "", head, sep]
    groups = _groups(rows)
    for fam, robot in groups:
        ra = _find(rows, fam, robot, "rasec", "rasec")
        v = "—" if ra is None else f"{ra['violations'] / max(ra['trials'], 1):.0f}"
        lim = next((r for r in rows if (r["problem"], r["robot"], r["condition"], r["variant"]) == (fam, robot, "limits",
                                                                                              "clean")
                    and r["total_travel_mm"] is not None), None)  # the budgets the solvers ran under
        mm, deg = ((lim["total_travel_mm"], lim["total_base_rotation_deg"]) if lim is not None else
                   (None, None) if ra is None else (ra["travel_mm"], ra["rotation_deg"]))
        budget = "" if mm is None else f" ({mm:.0f} mm / {deg:.0f}°)"
        lines.append(f"| {_label(fam, robot)}{budget} | {_cell(ra)} ({v}) | "
                     + " | ".join(_cell(_find(rows, fam, robot, s, "limits")) for s in solvers) + " |")
    bad = sum(r["violations"] + r["budget_violations"] for r in rows if r["condition"] != "rasec")
    stays = sum(r["reprobes_in_place"] for r in rows if r["condition"] == "limits" and r["shape_class"] is None)
    lines += ["", (f"Constrained solvers' steps past M, N or a budget, every cell: {bad}. In-place re-probes "
               f"under the budgets (start and last probe aside), every cell: {stays}."), ""]
    for fam, robot in dict.fromkeys((r["problem"], r["robot"]) for r in rows if r["shape_class"] is not None):
        lines += _class_table(rows, fam, robot, solvers)
    free_solvers = _solvers(rows)
    lines += [("Freedom check: each solver with no limits and no budgets against itself under them "
               "(free F1 (free − limited, paired by seed ± SE); holds when the free mean is at least the limited one "
               f"− {FREEDOM_SLACK} on the same seeds)" + _free_seeds(rows) + ":"), "",
              "| family | " + " | ".join(free_solvers) + " |", "|---|" + "---|" * len(free_solvers)]
    fails = []
    for fam, robot in groups:
        cells = []
        for s in free_solvers:
            a, f = _find(rows, fam, robot, s, "limits"), _find(rows, fam, robot, s, "free")
            if a is None or f is None:
                cells.append("—")
                continue
            d, se = _paired(f, a)
            ok = d >= -FREEDOM_SLACK
            if not ok:
                fails.append(f"{s} on {_label(fam, robot)}")
            cells.append(f"{f['f1']:.3f} ({plus_minus(d, se, signed=True)}){'' if ok else ' **fails**'}")
        lines.append(f"| {_label(fam, robot)} | " + " | ".join(cells) + " |")
    unchecked = [s for s in free_solvers if not any(r["solver"] == s and r["condition"] == "free" for r in rows)]
    lines += ["", "Freedom check fails: " + ("; ".join(fails) if fails else "none") + "."
              + (f" Not checked (not run without limits): {', '.join(unchecked)}." if unchecked else ""), ""]
    noisy = [s for s in solvers if any(r["variant"] == "noise" and r["solver"] == s for r in rows)]
    if noisy:
        lines += [(f"Probe noise σ = {NOISE_STD} (the GP told the same σ; budgets: RASEC's consumption with that "
                   "noise): F1 with noise (noisy − clean, paired by seed ± SE)."), "",
                  "| family | " + " | ".join(noisy) + " |", "|---|" + "---|" * len(noisy)]
        for fam, robot in groups:
            cells = []
            for s in noisy:
                r, c = _find(rows, fam, robot, s, "limits", "noise"), _find(rows, fam, robot, s, "limits")
                if r is None or c is None:
                    cells.append("—")
                    continue
                d, se = _paired(r, c)
                cells.append(f"{r['f1']:.3f} ({plus_minus(d, se, signed=True)})")
            lines.append(f"| {_label(fam, robot)} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines + _targets_table(rows, trials)
