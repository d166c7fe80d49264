"""The budget front: F1 against the episode's travel budget, ``route`` beside RASEC.

``route`` runs under hard per-step limits (M = 10 mm, N = 5°) and hard episode
budgets: travel B ∈ :data:`TRAVEL_BUDGETS_MM`, base rotation scaled in
proportion (:data:`ROTATION_PER_MM` x B, RASEC's own ratio on the paper's
two rings: about 190° per 400 mm). RASEC runs with K_d = K_β = K ∈
:data:`RASEC_K` (θ = 0.5), unbudgeted: each K is one point, its mean travel
and rotation against its F1.

The comparison at each RASEC point: ``route`` at the largest budget of the
sweep that spends no more than that RASEC setting did, in travel and in
rotation; the difference is paired by seed (same start, same layout) and
given ± its standard error. Families: the paper's two rings, three rings,
and random layouts (layout seed = trial seed, held out from tuning).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..bench import EpisodeBatch
from ..stats import mean_std, paired_diff, verdict

__all__ = ["FAMILIES", "RASEC_K", "ROTATION_PER_MM", "TRAVEL_BUDGETS_MM", "budget_plan", "budget_rows",
           "budget_text", "front_comparison"]

TRAVEL_BUDGETS_MM = (150.0, 200.0, 300.0, 400.0, 600.0)
#: rotation budget per mm of travel budget (deg / mm): RASEC's ratio on the two rings
ROTATION_PER_MM = 190.0 / 400.0
RASEC_K = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0)
FAMILIES = ("paper_two_rings", "paper_three_rings", "random_rings")
LIMITS = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0}


def budget_plan(b: EpisodeBatch, families=FAMILIES, budgets=TRAVEL_BUDGETS_MM, ks=RASEC_K) -> list:
    """Cells: (family, "route", budget mm, key) and (family, "rasec", K, key)."""
    plan = []
    for fam in families:
        for B in budgets:
            key = b.add(fam, "route", None, total_travel_mm=float(B),
                        total_base_rotation_deg=float(ROTATION_PER_MM * B), **LIMITS)
            plan.append((fam, "route", float(B), key))
        for K in ks:
            key = b.add(fam, "rasec", {"theta": 0.5, "K_d": float(K), "K_beta": float(K)}, **LIMITS)
            plan.append((fam, "rasec", float(K), key))
    return plan


def budget_rows(plan, res) -> list[dict[str, Any]]:
    """One row per cell (F1, travel, rotation mean ± std, per-trial F1), then the comparisons."""
    rows = []
    for fam, solver, setting, key in plan:
        eps = res[key]
        row: dict[str, Any] = {"problem": fam, "solver": solver}
        if solver == "route":
            row["travel_budget_mm"] = setting
            row["rotation_budget_deg"] = ROTATION_PER_MM * setting
        else:
            row["K"] = setting
        for k in ("f1", "travel_mm", "rotation_deg"):
            row[k], row[f"{k}_std"] = mean_std([e[k] for e in eps])
        row["f1_trials"] = [float(e["f1"]) for e in eps]
        row["violations"] = int(sum(e["violations"] for e in eps))
        row["budget_violations"] = int(sum(e.get("budget_violations", 0) for e in eps))
        row["step_ms_median"] = float(np.median(np.concatenate([e["step_ms"] for e in eps])))
        rows.append(row)
    return rows + front_comparison(rows)


def front_comparison(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """At each RASEC point: route at the largest budget spending no more (travel and rotation), paired."""
    out = []
    for r in rows:
        if r["solver"] != "rasec":
            continue
        fronts = [q for q in rows if q["solver"] == "route" and q["problem"] == r["problem"]
                  and q["travel_budget_mm"] <= r["travel_mm"] + 1e-9
                  and q["rotation_budget_deg"] <= r["rotation_deg"] + 1e-9]
        cmp: dict[str, Any] = {"problem": r["problem"], "solver": "compare", "K": r["K"],
                               "rasec_f1": r["f1"], "rasec_travel_mm": r["travel_mm"],
                               "rasec_rotation_deg": r["rotation_deg"]}
        if not fronts:
            cmp.update(route_budget_mm=None, route_f1=None, f1_diff=None, f1_se=None, verdict="no route budget that small")
        else:
            q = max(fronts, key=lambda x: x["travel_budget_mm"])
            d, se = paired_diff(q["f1_trials"], r["f1_trials"])
            cmp.update(route_budget_mm=q["travel_budget_mm"], route_f1=q["f1"], f1_diff=d, f1_se=se,
                       verdict=verdict(d, se))
        out.append(cmp)
    return out


def budget_text(rows: list[dict[str, Any]], trials) -> list[str]:
    """Markdown: the route front, the RASEC points, and the paired comparisons."""
    lines = [f"### Budget front — F1 against the travel budget, M = 10 mm, N = 5° ({trials} paired trials)", "",
             "| problem | solver | setting | F1 | travel (mm) | rotation (deg) | violations | step ms (median) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["solver"] == "compare":
            continue
        setting = (f"budget {r['travel_budget_mm']:.0f} mm / {r['rotation_budget_deg']:.0f}°" if r["solver"] == "route"
                   else f"K = {r['K']:g}")
        lines.append(f"| {r['problem']} | {r['solver']} | {setting} | {r['f1']:.3f} ± {r['f1_std']:.3f} | "
                     f"{r['travel_mm']:.0f} | {r['rotation_deg']:.0f} | "
                     f"{r['violations'] + r['budget_violations']} | {r['step_ms_median']:.1f} |")
    lines += ["", "At each RASEC setting: route at the largest budget that spends no more travel and rotation "
              "(ΔF1 = route − RASEC, paired by seed, ± standard error; 'higher' = beyond two standard errors).", "",
              "| problem | RASEC K | RASEC F1 (travel / rotation) | route budget | route F1 | ΔF1 ± SE | verdict |",
              "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["solver"] != "compare":
            continue
        rb = "—" if r["route_budget_mm"] is None else f"{r['route_budget_mm']:.0f} mm"
        rf = "—" if r["route_f1"] is None else f"{r['route_f1']:.3f}"
        dd = "—" if r["f1_diff"] is None else f"{r['f1_diff']:+.3f} ± {r['f1_se']:.3f}"
        lines.append(f"| {r['problem']} | {r['K']:g} | {r['rasec_f1']:.3f} ({r['rasec_travel_mm']:.0f} mm / "
                     f"{r['rasec_rotation_deg']:.0f}°) | {rb} | {rf} | {dd} | {r['verdict']} |")
    return lines + [""]
