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

The noise variant repeats RASEC and the constrained solvers (by default every
one) with probe noise σ = 0.1 (the GP told the same σ), at RASEC's consumption
with that noise. Random families run layouts 0..5·trials−1 (layout =
seed, held out from tuning: tuning uses layouts ≥ 1000), fixed problems seeds
0..trials−1. Units: mm and degrees.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..bench import EpisodeBatch
from ..robots import default_robot, robot_model, robot_names
from ..stats import mean_se

__all__ = ["SHAPE_FAMILIES", "SHAPE_SOLVERS", "shapes_followup", "shapes_plan", "shapes_rows"]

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
NOISE_STD = 0.1
RASEC = {"theta": 0.5, "K_d": 0.5, "K_beta": 0.5}
FREE = {"max_step_mm": math.inf, "max_base_rotation_deg": math.inf, "total_travel_mm": math.inf,
        "total_base_rotation_deg": math.inf}
#: random layouts per family = this times the section's trials (50 at the default 10)
LAYOUTS_PER_TRIAL = 5
LABELS = {"paper_two_rings": "two rings", "paper_three_rings": "three rings"}


def _robot(robot: str) -> dict[str, Any]:
    return {} if robot == default_robot() else {"robot": robot}  # a preset's [problem] key


def step_limits(robot: str) -> tuple[float, float]:
    """The study's step limits on ``robot``: (M mm, N deg), N scaled by its study_rotation_scale."""
    return STEP_LIMITS[0], STEP_LIMITS[1] * (robot_model(robot).study_rotation_scale or 1.0)


def _variant(variant: str) -> dict[str, Any]:
    return {"noise_std": NOISE_STD, "model_noise_std": NOISE_STD} if variant == "noise" else {}


def _free_trials(free_trials, solver: str, trials: int) -> int:
    if isinstance(free_trials, Mapping):
        free_trials = free_trials.get(solver)
    return min(trials, int(free_trials or trials))


def shapes_plan(b: EpisodeBatch, families=SHAPE_FAMILIES, solvers=SHAPE_SOLVERS, noise: bool = True,
                free_solvers=None, free_trials: int | Mapping[str, int] | None = None) -> list:
    """Stage 1 cells: (family, robot, variant, solver, condition, key); condition "rasec" or "free".

    ``free_solvers``: the solvers of the freedom check (default: every one of ``solvers``);
    ``free_trials``: its trials, the first of the run's seeds, for every solver or per solver name
    (default: the batch's; fewer make a costly free run affordable, the check then pairs the free
    and limited rows on those seeds)."""
    plan = []
    for fam, robot, rand in families:
        n = b.trials * (LAYOUTS_PER_TRIAL if rand else 1)
        M, N = step_limits(robot)
        for variant in ("clean", "noise") if noise else ("clean",):
            key = b.add(fam, "rasec", RASEC, trials=n, curves=False, changes=_variant(variant), max_step_mm=M,
                        max_base_rotation_deg=N, **_robot(robot))
            plan.append((fam, robot, variant, "rasec", "rasec", key))
        for solver in solvers if free_solvers is None else free_solvers:
            n_free = _free_trials(free_trials, solver, b.trials) * (LAYOUTS_PER_TRIAL if rand else 1)
            key = b.add(fam, solver, None, trials=n_free, curves=False, **FREE, **_robot(robot))
            plan.append((fam, robot, "clean", solver, "free", key))
    return plan


def shapes_followup(plan: list, res: dict, b: EpisodeBatch, solvers=SHAPE_SOLVERS, noise_solvers=None) -> list:
    """Stage 2: each constrained solver under M, N and RASEC's mean travel and rotation as budgets.

    ``noise_solvers``: the solvers of the noise variant (default: every one of ``solvers``)."""
    noisy = list(solvers) if noise_solvers is None else [x for x in solvers if x in noise_solvers]
    out = list(plan)
    for fam, robot, variant, solver, cond, key in plan:
        if cond != "rasec":
            continue
        eps = res[key]
        M, N = step_limits(robot)
        budgets = {"total_travel_mm": float(np.mean([e["travel_mm"] for e in eps])),
                   "total_base_rotation_deg": float(np.mean([e["rotation_deg"] for e in eps]))}
        for s in (solvers if variant == "clean" else noisy):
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
