"""The budget front: F1 against the episode's travel budget, ``route`` beside RASEC.

``route`` runs under hard per-step limits (M = 10 mm, N = 5°) and hard episode
budgets: travel B ∈ :data:`TRAVEL_BUDGETS_MM`, base rotation scaled in
proportion (:data:`ROTATION_PER_MM` x B, RASEC's own ratio on the paper's
two rings: about 190° per 400 mm). RASEC runs with K_d = K_β = K ∈
:data:`RASEC_K` (θ = 0.5), unbudgeted: each K is one point, its mean travel
and rotation against its F1.

The comparison at each RASEC point: ``route`` run a second time with that
setting's own mean travel and mean rotation as its hard budgets (measured in
the same run, :func:`budget_followup`), paired by seed (same start, same
layout, same noise); the difference is given ± its standard error. Families:
the paper's two rings, three rings, and random layouts (layout seed = trial
seed, held out from tuning). :data:`BUDGET_TRIALS` seeds unless asked otherwise.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..bench import EpisodeBatch
from ..stats import NO_VERDICT, mean_se, mean_std, paired_diff, plus_minus, verdict

__all__ = ["BUDGET_TRIALS", "FAMILIES", "FAMILY_LABELS", "RASEC_K", "ROTATION_PER_MM", "TRAVEL_BUDGETS_MM",
           "budget_followup", "budget_plan", "budget_rows", "budget_text", "front_comparison"]

TRAVEL_BUDGETS_MM = (150.0, 200.0, 300.0, 400.0, 600.0)
#: rotation budget per mm of travel budget (deg / mm): RASEC's ratio on the two rings
ROTATION_PER_MM = 190.0 / 400.0
RASEC_K = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0)
FAMILIES = ("paper_two_rings", "paper_three_rings", "random_rings")
FAMILY_LABELS = {"paper_two_rings": "two rings", "paper_three_rings": "three rings",
                 "random_rings": "random layouts"}
LIMITS = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0}
#: paired seeds per cell by default (random layouts 0..19)
BUDGET_TRIALS = 20


def _route(b: EpisodeBatch, fam: str, travel_mm: float, rotation_deg: float) -> tuple:
    return b.add(fam, "route", None, curves=False, total_travel_mm=float(travel_mm),
                 total_base_rotation_deg=float(rotation_deg), **LIMITS)


def budget_plan(b: EpisodeBatch, families=FAMILIES, budgets=TRAVEL_BUDGETS_MM, ks=RASEC_K) -> list:
    """Cells: (family, "route", budget mm, key) and (family, "rasec", K, key)."""
    plan = []
    for fam in families:
        for B in budgets:
            plan.append((fam, "route", float(B), _route(b, fam, B, ROTATION_PER_MM * B)))
        for K in ks:
            key = b.add(fam, "rasec", {"theta": 0.5, "K_d": float(K), "K_beta": float(K)}, curves=False, **LIMITS)
            plan.append((fam, "rasec", float(K), key))
    return plan


def budget_followup(plan: list, res: dict, b: EpisodeBatch) -> list:
    """The second stage: ``route`` with each RASEC setting's mean travel and rotation (from ``res``) as
    its hard budgets; the plan gains (family, "route_at", K, key) cells."""
    out = list(plan)
    for fam, solver, K, key in plan:
        if solver == "rasec":
            eps = res[key]
            travel = float(np.mean([e["travel_mm"] for e in eps]))
            rotation = float(np.mean([e["rotation_deg"] for e in eps]))
            out.append((fam, "route_at", K, _route(b, fam, travel, rotation)))
    return out


def budget_rows(plan, res) -> list[dict[str, Any]]:
    """One row per cell (F1, travel, rotation mean ± std, per-trial F1), then the comparisons."""
    rows = []
    for fam, solver, setting, key in plan:
        eps = res[key]
        row: dict[str, Any] = {"problem": fam, "solver": "rasec" if solver == "rasec" else "route"}
        if solver == "rasec":
            row["K"] = setting
        else:
            over = dict(key[3])
            row["travel_budget_mm"] = over["total_travel_mm"]
            row["rotation_budget_deg"] = over["total_base_rotation_deg"]
            row["at_rasec_K"] = setting if solver == "route_at" else None
        for k in ("f1", "travel_mm", "rotation_deg"):
            row[k], row[f"{k}_std"] = mean_std([e[k] for e in eps])
        row["f1_se"] = mean_se([e["f1"] for e in eps])[1]
        row["trials"] = len(eps)
        row["f1_trials"] = [float(e["f1"]) for e in eps]
        row["violations"] = int(sum(e["violations"] for e in eps))
        row["budget_violations"] = int(sum(e.get("budget_violations", 0) for e in eps))
        row["step_ms_median"] = float(np.median(np.concatenate([e["step_ms"] for e in eps])))
        rows.append(row)
    return rows + front_comparison(rows)


def front_comparison(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """At each RASEC point: ``route`` with that point's travel and rotation as budgets, paired by seed."""
    out = []
    for r in rows:
        if r["solver"] != "rasec":
            continue
        q = next((q for q in rows if q["solver"] == "route" and q["problem"] == r["problem"]
                  and q.get("at_rasec_K") == r["K"]), None)
        cmp: dict[str, Any] = {"problem": r["problem"], "solver": "compare", "K": r["K"],
                               "rasec_f1": r["f1"], "rasec_f1_se": r["f1_se"], "rasec_travel_mm": r["travel_mm"],
                               "rasec_rotation_deg": r["rotation_deg"]}
        if q is None:
            cmp.update(route_f1=None, route_f1_se=None, route_travel_mm=None, route_rotation_deg=None,
                       f1_diff=None, f1_se=None, verdict="route not run at this budget")
        else:
            d, se = paired_diff(q["f1_trials"], r["f1_trials"])
            cmp.update(route_f1=q["f1"], route_f1_se=q["f1_se"], route_travel_mm=q["travel_mm"],
                       route_rotation_deg=q["rotation_deg"], route_violations=q["violations"] + q["budget_violations"],
                       f1_diff=d, f1_se=se, verdict=verdict(d, se))
        out.append(cmp)
    return out


def _fam(p: str) -> str:
    return FAMILY_LABELS.get(p, p)


def budget_text(rows: list[dict[str, Any]], trials) -> list[str]:
    """Markdown: the route front, the RASEC points, and the paired comparisons."""
    lines = [f"### Budget front — F1 against the travel budget, M = 10 mm, N = 5° ({trials} paired trials)", "",
             ("`route` under hard budgets (travel B, rotation 0.475 B) and RASEC unbudgeted; F1 mean ± std; "
              "travel and rotation are what the episodes spent (means); violations: steps past M, N or a budget, "
              "summed over the trials (RASEC is not constrained: it is counted, not stopped)."), "",
             "| problem | solver | setting | F1 | travel (mm) | rotation (deg) | violations |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["solver"] == "compare" or r.get("at_rasec_K") is not None:
            continue
        setting = (f"budget {r['travel_budget_mm']:.0f} mm / {r['rotation_budget_deg']:.0f}°" if r["solver"] == "route"
                   else f"K = {r['K']:g}")
        lines.append(f"| {_fam(r['problem'])} | {r['solver']} | {setting} | {plus_minus(r['f1'], r['f1_std'])} | "
                     f"{r['travel_mm']:.0f} | {r['rotation_deg']:.0f} | {r['violations'] + r['budget_violations']} |")
    cmp = [r for r in rows if r["solver"] == "compare"]
    lines += ["", ("At each RASEC setting: `route` with that setting's mean travel and rotation as hard budgets "
                   "(ΔF1 = route − RASEC, paired by seed, ± standard error; 'higher' = beyond two standard errors)."), "",
              ("| problem | RASEC K | RASEC F1 ± SE | RASEC travel / rotation = route's budgets | route F1 ± SE | "
               "route spent | route violations | ΔF1 ± SE | route higher beyond 2 SE? |"),
              "|---|---|---|---|---|---|---|---|---|"]
    for r in cmp:
        head = (f"| {_fam(r['problem'])} | {r['K']:g} | {plus_minus(r['rasec_f1'], r['rasec_f1_se'])} | "
                f"{r['rasec_travel_mm']:.0f} mm / {r['rasec_rotation_deg']:.0f}° | ")
        if r["route_f1"] is None:
            lines.append(head + f"— | — | — | — | {r['verdict']} |")
            continue
        yes = ("yes" if r["verdict"] == "higher" else "— (n = 1)" if r["verdict"] == NO_VERDICT
               else f"no ({r['verdict']})")
        lines.append(head + f"{plus_minus(r['route_f1'], r['route_f1_se'])} | {r['route_travel_mm']:.0f} mm / "
                     f"{r['route_rotation_deg']:.0f}° | {r['route_violations']} | "
                     f"{plus_minus(r['f1_diff'], r['f1_se'], signed=True)} | {yes} |")
    if cmp:
        lines += ["", "Route higher beyond two standard errors: " + "; ".join(
            f"{_fam(p)} {sum(r['verdict'] == 'higher' for r in cmp if r['problem'] == p)} of "
            f"{sum(r['problem'] == p for r in cmp)} (lower: "
            f"{sum(r['verdict'] == 'lower' for r in cmp if r['problem'] == p)})"
            for p in dict.fromkeys(r["problem"] for r in cmp)) + "."]
    return lines + [""]
