"""The "any shape" table: every constrained solver beside RASEC, within RASEC's own energy.

Families: the shapes outside the band family (``random_shapes``, rows per shape
class too), the image phantoms (``oval``, ``c_groove``, with their own noise)
and the band family (two rings, three rings, ``random_rings``; the UR5's two
rings and random layouts). For each family and robot the study runs in two
stages, like the budget front (:mod:`.budget`):

1. RASEC (θ = 0.5, K_d = K_β = 0.5), counted against M = 10 mm and N = 5°
   (UR5: 0.5°) but not stopped by them; each constrained solver with no
   limits and no budgets at all (the freedom check);
2. every constrained solver under M, N and both budgets set to RASEC's own mean
   travel and rotation on the same problem in the same run, paired by seed
   (same start, same layout, same noise).

The noise variant repeats RASEC and ``route`` with probe noise σ = 0.1 (the
GP told the same σ). Random families run layouts 0..5·trials−1 (layout =
seed, held out from tuning: tuning uses layouts ≥ 1000), fixed problems seeds
0..trials−1. Units: mm and degrees.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..bench import EpisodeBatch
from ..robots import default_robot, robot_model, robot_names
from ..stats import mean_se, paired_diff, plus_minus

__all__ = ["SHAPE_FAMILIES", "SHAPE_SOLVERS", "shapes_followup", "shapes_plan", "shapes_rows", "shapes_text"]

#: (problem, random layouts?) on the default robot, in table order; the ones marked are run on every
#: other study robot (a robot model with a ``study_rotation_scale``) too
SHAPE_PROBLEMS = (("random_shapes", True), ("oval", False), ("c_groove", False), ("paper_two_rings", False),
                  ("paper_three_rings", False), ("random_rings", True))
ON_EVERY_ROBOT = ("paper_two_rings", "random_rings")
#: the step limits (M mm, N deg) on the default robot; a robot model scales N by its study_rotation_scale
STEP_LIMITS = (10.0, 5.0)


def _families() -> tuple[tuple[str, str, bool], ...]:
    base = default_robot()
    others = [n for n in robot_names() if n != base and robot_model(n).study_rotation_scale is not None]
    return (tuple((p, base, r) for p, r in SHAPE_PROBLEMS)
            + tuple((p, o, r) for o in others for p, r in SHAPE_PROBLEMS if p in ON_EVERY_ROBOT))


#: (problem, robot, random layouts?) of every family, in table order
SHAPE_FAMILIES = _families()
SHAPE_SOLVERS = ("route", "lattice", "grid_exact", "multistep", "casadi_joint")
#: the solvers of the noise variant
NOISE_SOLVERS = ("route",)
NOISE_STD = 0.1
RASEC = {"theta": 0.5, "K_d": 0.5, "K_beta": 0.5}
FREE = {"max_step_mm": math.inf, "max_base_rotation_deg": math.inf, "total_travel_mm": math.inf,
        "total_base_rotation_deg": math.inf}
#: random layouts per family = this times the section's trials (50 at the default 10)
LAYOUTS_PER_TRIAL = 5
LABELS = {"paper_two_rings": "two rings", "paper_three_rings": "three rings"}


def _robot(robot: str) -> dict[str, Any]:
    return {} if robot == default_robot() else {"robot": robot}  # a preset's [problem] key


def _step(robot: str) -> tuple[float, float]:
    return STEP_LIMITS[0], STEP_LIMITS[1] * (robot_model(robot).study_rotation_scale or 1.0)


def _variant(variant: str) -> dict[str, Any]:
    return {"noise_std": NOISE_STD, "model_noise_std": NOISE_STD} if variant == "noise" else {}


def shapes_plan(b: EpisodeBatch, families=SHAPE_FAMILIES, solvers=SHAPE_SOLVERS, noise: bool = True,
                free_solvers=None) -> list:
    """Stage 1 cells: (family, robot, variant, solver, condition, key); condition "rasec" or "free".

    ``free_solvers``: the solvers of the freedom check (default: every one of ``solvers``)."""
    plan = []
    for fam, robot, rand in families:
        n = b.trials * (LAYOUTS_PER_TRIAL if rand else 1)
        M, N = _step(robot)
        for variant in ("clean", "noise") if noise else ("clean",):
            key = b.add(fam, "rasec", RASEC, trials=n, curves=False, changes=_variant(variant), max_step_mm=M,
                        max_base_rotation_deg=N, **_robot(robot))
            plan.append((fam, robot, variant, "rasec", "rasec", key))
        for solver in solvers if free_solvers is None else free_solvers:
            key = b.add(fam, solver, None, trials=n, curves=False, **FREE, **_robot(robot))
            plan.append((fam, robot, "clean", solver, "free", key))
    return plan


def shapes_followup(plan: list, res: dict, b: EpisodeBatch, solvers=SHAPE_SOLVERS) -> list:
    """Stage 2: each constrained solver under M, N and RASEC's mean travel and rotation as budgets."""
    out = list(plan)
    for fam, robot, variant, solver, cond, key in plan:
        if cond != "rasec":
            continue
        eps = res[key]
        M, N = _step(robot)
        budgets = {"total_travel_mm": float(np.mean([e["travel_mm"] for e in eps])),
                   "total_base_rotation_deg": float(np.mean([e["rotation_deg"] for e in eps]))}
        for s in (solvers if variant == "clean" else [x for x in solvers if x in NOISE_SOLVERS]):
            k = b.add(fam, s, None, trials=len(eps), curves=False, changes=_variant(variant), max_step_mm=M,
                      max_base_rotation_deg=N, **budgets, **_robot(robot))
            out.append((fam, robot, variant, s, "limits", k))
    return out


def _row(fam, robot, variant, solver, cond, eps, shape_class=None) -> dict[str, Any]:
    f1 = [float(e["f1"]) for e in eps]
    m, se = mean_se(f1)
    return {"problem": fam, "robot": robot, "variant": variant, "solver": solver, "condition": cond,
            "shape_class": shape_class, "trials": len(eps), "f1": m, "f1_se": se, "f1_trials": f1,
            "seeds": [int(e["seed"]) for e in eps],
            "travel_mm": float(np.mean([e["travel_mm"] for e in eps])),
            "rotation_deg": float(np.mean([e["rotation_deg"] for e in eps])),
            "violations": int(sum(e["violations"] for e in eps)),
            "budget_violations": int(sum(e.get("budget_violations", 0) for e in eps)),
            "reprobes_in_place": int(sum(sum(1 for d in e["step_travel_mm"][1:-1] if d == 0.0) for e in eps)),
            "step_ms_median": float(np.median(np.concatenate([e["step_ms"] for e in eps]))) if eps else math.nan,
            "total_travel_mm": eps[0].get("total_travel_mm") if eps else None,
            "total_base_rotation_deg": eps[0].get("total_base_rotation_deg") if eps else None}


def shapes_rows(plan: list, res: dict) -> list[dict[str, Any]]:
    """One row per cell, and per shape class for the random families that record one (``random_shapes``)."""
    rows = []
    for fam, robot, variant, solver, cond, key in plan:
        eps = res[key]
        rows.append(_row(fam, robot, variant, solver, cond, eps))
        classes = [e.get("shape_class") for e in eps]
        if any(c not in (None, "bands") for c in classes):
            for c in dict.fromkeys(classes):
                rows.append(_row(fam, robot, variant, solver, cond, [e for e in eps if e.get("shape_class") == c], c))
    return rows


def _label(fam: str, robot: str) -> str:
    return LABELS.get(fam, fam) + ("" if robot == default_robot() else f" ({robot_model(robot).label or robot})")


def _find(rows, fam, robot, solver, cond, variant="clean", cls=None):
    return next((r for r in rows if (r["problem"], r["robot"], r["solver"], r["condition"], r["variant"],
                                     r["shape_class"]) == (fam, robot, solver, cond, variant, cls)), None)


def _cell(r) -> str:
    return "—" if r is None else plus_minus(r["f1"], r["f1_se"])


def _groups(rows):
    return list(dict.fromkeys((r["problem"], r["robot"]) for r in rows if r["shape_class"] is None))


def shapes_text(rows: list[dict[str, Any]], trials) -> list[str]:
    """Markdown: the "any shape" table, its shape classes, the freedom check and the noise variant."""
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
        budget = "" if ra is None else f" ({ra['travel_mm']:.0f} mm / {ra['rotation_deg']:.0f}°)"
        lines.append(f"| {_label(fam, robot)}{budget} | {_cell(ra)} ({v}) | "
                     + " | ".join(_cell(_find(rows, fam, robot, s, "limits")) for s in solvers) + " |")
    bad = sum(r["violations"] + r["budget_violations"] for r in rows if r["condition"] != "rasec")
    stays = sum(r["reprobes_in_place"] for r in rows if r["condition"] == "limits" and r["shape_class"] is None)
    lines += ["", (f"Constrained solvers' steps past M, N or a budget, every cell: {bad}. In-place re-probes "
               f"under the budgets (start and last probe aside), every cell: {stays}."), ""]
    cls_rows = [r for r in rows if r["shape_class"] is not None]
    if cls_rows:
        for fam, robot in dict.fromkeys((r["problem"], r["robot"]) for r in cls_rows):
            lines += [f"Per shape class, {_label(fam, robot)}:", "", "| class | layouts | RASEC | "
                      + " | ".join(solvers) + " |", "|---|---|---|" + "---|" * len(solvers)]
            for c in dict.fromkeys(r["shape_class"] for r in cls_rows if r["problem"] == fam):
                ra = _find(rows, fam, robot, "rasec", "rasec", cls=c)
                lines.append(f"| {c} | {ra['trials'] if ra else '—'} | {_cell(ra)} | "
                             + " | ".join(_cell(_find(rows, fam, robot, s, "limits", cls=c)) for s in solvers) + " |")
            lines.append("")
    lines += [("Freedom check: each solver with no limits and no budgets against itself under them "
               "(free − limited, paired by seed ± SE; holds when the free mean is at least the limited one − 0.01):"), "",
              "| family | " + " | ".join(solvers) + " |", "|---|" + "---|" * len(solvers)]
    fails = []
    for fam, robot in groups:
        cells = []
        for s in solvers:
            a, f = _find(rows, fam, robot, s, "limits"), _find(rows, fam, robot, s, "free")
            if a is None or f is None:
                cells.append("—")
                continue
            d, se = paired_diff(f["f1_trials"], a["f1_trials"])
            ok = f["f1"] >= a["f1"] - 0.01
            if not ok:
                fails.append(f"{s} on {_label(fam, robot)}")
            cells.append(f"{f['f1']:.3f} ({plus_minus(d, se, signed=True)}){'' if ok else ' **fails**'}")
        lines.append(f"| {_label(fam, robot)} | " + " | ".join(cells) + " |")
    unchecked = [s for s in solvers if not any(r["solver"] == s and r["condition"] == "free" for r in rows)]
    lines += ["", "Freedom check fails: " + ("; ".join(fails) if fails else "none") + "."
              + (f" Not checked (not run without limits): {', '.join(unchecked)}." if unchecked else ""), ""]
    noisy = [r for r in rows if r["variant"] == "noise" and r["shape_class"] is None]
    if noisy:
        lines += [(f"Probe noise σ = {NOISE_STD} (the GP told the same σ; budgets: RASEC's consumption with that "
                   "noise): F1 and its change from the clean run, paired by seed."), "",
                  "| family | solver | clean | σ = 0.1 | Δ ± SE |", "|---|---|---|---|---|"]
        for r in noisy:
            c = _find(rows, r["problem"], r["robot"], r["solver"], r["condition"])
            if c is None:
                continue
            d, se = paired_diff(r["f1_trials"], c["f1_trials"])
            lines.append(f"| {_label(r['problem'], r['robot'])} | {r['solver']} | {c['f1']:.3f} | {r['f1']:.3f} | "
                         f"{plus_minus(d, se, signed=True)} |")
        lines.append("")
    return lines
