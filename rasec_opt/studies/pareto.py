"""The comparison study: penalty form vs hard limits vs lookahead, on paired seeds.

Forms compared (θ = 0.5 throughout):

- ``rasec`` — the penalty form, Eq. 6, with K_d = K_β = K ∈ {0, 0.1, 0.25, 0.5,
  0.75, 1}; it knows no limits (its largest step is reported instead).
- ``grid_exact`` — Eq. 1, pure (K_d = K_β = 0) and hybrid (K_d = K_β = 0.1),
  over the (M, N) sweep (5, 3), (8, 4), (10, 5), (15, 8), (20, 10) mm/deg.
- ``multistep`` — the same, planning H ∈ {2, 3} probes (exact branch and bound).

Seeds 0..trials−1 are paired: the same seed gives the same start point, so
differences between forms are measured seed by seed (paired standard error
``sd(diff)/sqrt(trials)``).

Run it with ``rasec-opt reproduce --section pareto -j 2 --plot out/pareto``.

>>> rows = pareto_rows(trials=2, quick=True)          # doctest: +SKIP
>>> print(pareto_summary(rows))                        # doctest: +SKIP
>>> plot_pareto(rows, "pareto")                        # pareto.png  # doctest: +SKIP
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from ..bench import EpisodeBatch
from ..plots import pareto_front
from ..robots import default_robot
from ..stats import mean_se, mean_std, paired_diff, plus_minus, verdict

__all__ = ["PENALTY_K", "QUICK_SWEEP", "SWEEP", "pareto_plan", "pareto_rows", "pareto_rows_from",
           "pareto_summary"]

SWEEP = ((5.0, 3.0), (8.0, 4.0), (10.0, 5.0), (15.0, 8.0), (20.0, 10.0))
QUICK_SWEEP = ((5.0, 3.0), (10.0, 5.0), (20.0, 10.0))
PENALTY_K = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0)
HYBRID_K = 0.1
RASEC_OWN_K = 0.5   # the paper's setting θ = K_d = K_β = 0.5


def _configs(sweep, horizons) -> list[dict[str, Any]]:
    out = []
    for K in PENALTY_K:
        out.append({"solver": "rasec", "form": "rasec", "K": K, "H": None, "M": math.inf, "N": math.inf,
                    "options": {"theta": 0.5, "K_d": K, "K_beta": K}})
    for M, N in sweep:
        for K, kind in ((0.0, "pure"), (HYBRID_K, "hybrid")):
            out.append({"solver": "grid_exact", "form": f"grid_exact {kind}", "K": K, "H": 1, "M": M, "N": N,
                        "options": {"theta": 0.5, "K_d": K, "K_beta": K}})
            for H in horizons:
                out.append({"solver": "multistep", "form": f"multistep H={H} {kind}", "K": K, "H": H,
                            "M": M, "N": N, "options": {"theta": 0.5, "K_d": K, "K_beta": K, "horizon": H}})
    return out


def _settings(c: dict[str, Any]) -> str:
    if c["solver"] == "rasec":
        return f"K={c['K']:g}"
    s = f"M={c['M']:g} N={c['N']:g} K={c['K']:g}"
    return s + (f" H={c['H']}" if c["solver"] == "multistep" else "")


def _reference(c: dict[str, Any]) -> tuple:
    """Key of the row this row's F1 is paired against."""
    if c["solver"] == "multistep":
        return ("grid_exact", c["K"], c["M"], c["N"])   # the myopic search at the same limits
    return ("rasec", RASEC_OWN_K, math.inf, math.inf)    # RASEC's own setting


def pareto_plan(batch: EpisodeBatch, problems: Iterable[str] = ("paper_two_rings", "paper_three_rings"),
                robot: str | None = None, quick: bool = False, horizons: tuple[int, ...] = (2, 3)) -> list:
    """Add every (problem, form, setting) cell of the study to ``batch``; returns the plan.

    ``robot`` overrides the problems' robot model (``None``: the default robot model).
    """
    robot = default_robot() if robot is None else robot
    sweep = QUICK_SWEEP if quick else SWEEP
    plan = []
    for name in problems:
        for c in _configs(sweep, horizons):
            limits = {} if c["solver"] == "rasec" else {"max_step_mm": c["M"], "max_base_rotation_deg": c["N"]}
            plan.append((name, c, batch.add(name, c["solver"], c["options"], robot=robot, **limits)))
    return plan


def _sd(v) -> float:
    return mean_std(v)[1]


def pareto_rows_from(plan: list, results: dict) -> list[dict[str, Any]]:
    """Rows of the study from the batch's episode summaries (see :func:`pareto_rows`)."""
    rows: list[dict[str, Any]] = []
    for name in dict.fromkeys(p[0] for p in plan):
        by_key: dict[tuple, dict[str, Any]] = {}
        mine = []
        for _, c, key in (p for p in plan if p[0] == name):
            eps = results[key]
            trials = len(eps)
            f1 = [e["f1"] for e in eps]
            trav = [e["travel_mm"] for e in eps]
            rot = [e["rotation_deg"] for e in eps]
            M, N = c["M"], c["N"]
            viol = [int(np.sum((np.asarray(e["step_travel_mm"]) > M + 1e-6)
                               | (np.asarray(e["step_rotation_deg"]) > N + 1e-6))) for e in eps]
            row = {
                "problem": eps[0]["problem"], "solver": c["solver"], "form": c["form"], "settings": _settings(c),
                "K": c["K"], "H": c["H"], "M": M, "N": N, "trials": trials,
                "f1": float(np.mean(f1)), "f1_std": _sd(f1),
                "travel_mm": float(np.mean(trav)), "travel_std": _sd(trav),
                "rotation_deg": float(np.mean(rot)), "rotation_std": _sd(rot),
                "violations": float(np.mean(viol)) if c["solver"] != "rasec" else None,
                "max_step_mm": float(np.mean([max(e["step_travel_mm"]) for e in eps])),
                "max_step_deg": float(np.mean([max(e["step_rotation_deg"]) for e in eps])),
                "step_ms": float(np.mean([np.nanmean(e["step_ms"][1:]) for e in eps])),
                "f1_trials": [float(v) for v in f1],
            }
            key2 = (c["solver"], c["K"], M, N) if c["solver"] != "multistep" else ("multistep", c["K"], M, N, c["H"])
            by_key[key2] = row
            mine.append((row, _reference(c)))
        for row, refkey in mine:
            ref = by_key.get(refkey)
            if ref is None or ref is row:
                row.update(reference=None, f1_diff=math.nan, f1_se=math.nan)
            else:
                d, se = _paired(row["f1_trials"], ref["f1_trials"])
                row.update(reference=f"{ref['solver']} {ref['settings']}", f1_diff=d, f1_se=se)
            rows.append(row)
    return rows


def pareto_rows(
    problems: Iterable[str] = ("paper_two_rings", "paper_three_rings"),
    trials: int = 10,
    robot: str | None = None,
    progress: Callable[[dict], None] | None = None,
    quick: bool = False,
    horizons: tuple[int, ...] = (2, 3),
    jobs: int = 1,
) -> list[dict[str, Any]]:
    """Run every form on every problem over paired seeds; one row per (problem, form, setting).

    Forms: ``rasec`` with K_d = K_β in PENALTY_K (no limits); ``grid_exact``
    pure (K = 0) and hybrid (K = 0.1) over the (M, N) sweep; ``multistep`` at
    H in ``horizons``, pure and hybrid, over the same sweep.

    Parameters
    ----------
    problems : names or paths of problem files
    trials : seeds 0..trials−1 (paired across forms: same seed, same start point)
    robot : a registered robot model (overrides the problems' robot model; default: the default robot model)
    progress : called with each episode summary as it finishes
    quick : three sweep points (5, 3), (10, 5), (20, 10) instead of five, and at
        most 5 trials. The full study is 720 episodes; the H = 3 rows at
        (15, 8) and (20, 10) dominate its time (docs/solvers.md).
    jobs : local worker processes (results identical to ``jobs=1``)

    Returns
    -------
    list of dict with keys ``problem, solver, form, settings, K, H, M, N, trials,
    f1, f1_std, f1_se, f1_diff, reference, travel_mm, travel_std, rotation_deg,
    rotation_std, violations, max_step_mm, max_step_deg, step_ms, f1_trials``
    (means over trials; ``f1_diff ± f1_se``: paired mean difference against
    ``reference`` — grid_exact at the same limits for multistep rows, RASEC's
    own setting K = 0.5 otherwise; ``violations``: mean steps over M or N per
    episode).
    """
    if quick:
        trials = min(int(trials), 5)
    batch = EpisodeBatch(trials)
    plan = pareto_plan(batch, problems, robot, quick, horizons)
    return pareto_rows_from(plan, batch.run(jobs=jobs, progress=progress))


_paired = paired_diff


def _fmt(d: float, se: float) -> str:
    return plus_minus(d, se, signed=True)


_verdict = verdict


def pareto_summary(rows: list[dict[str, Any]]) -> str:
    """What the numbers say, in sentences: who dominates where, with paired standard errors.

    A difference is called "higher"/"lower" when it exceeds two paired standard
    errors, otherwise "no clear difference".
    """
    out: list[str] = []
    for prob in dict.fromkeys(r["problem"] for r in rows):
        R = [r for r in rows if r["problem"] == prob]
        T = R[0]["trials"]
        out.append(f"== {prob} ({T} paired seeds, mean final F1; differences ± paired SE) ==")
        own = next((r for r in R if r["solver"] == "rasec" and r["K"] == RASEC_OWN_K), None)
        # 1. lookahead vs the myopic constrained search at the same limits
        ms_rows = [r for r in R if r["solver"] == "multistep"]
        for H in sorted({r["H"] for r in ms_rows}):
            for K, kind in ((0.0, "pure"), (HYBRID_K, "hybrid")):
                sel = [r for r in ms_rows if r["H"] == H and r["K"] == K]
                if not sel:
                    continue
                parts = [f"(M,N)=({r['M']:g},{r['N']:g}) {_fmt(r['f1_diff'], r['f1_se'])}" for r in sel]
                diffs = np.concatenate([np.subtract(r["f1_trials"], _find(R, "grid_exact", K, r["M"], r["N"])["f1_trials"]) for r in sel])
                d, se = mean_se(diffs)
                tr = np.mean([r["travel_mm"] - _find(R, "grid_exact", K, r["M"], r["N"])["travel_mm"] for r in sel])
                out.append(
                    f"multistep H={H} {kind} vs grid_exact {kind}: F1 {_fmt(d, se)} over all limits "
                    f"({_verdict(d, se)}; travel {tr:+.0f} mm); per limit: " + "; ".join(parts)
                )
        # 2. hybrid vs pure at the same limits (myopic search)
        diffs, parts = [], []
        for r in R:
            if r["solver"] == "grid_exact" and r["K"] == HYBRID_K:
                pure = _find(R, "grid_exact", 0.0, r["M"], r["N"])
                dd = np.subtract(r["f1_trials"], pure["f1_trials"])
                diffs.append(dd)
                parts.append(f"({r['M']:g},{r['N']:g}) {_fmt(*_paired(r['f1_trials'], pure['f1_trials']))}, "
                             f"travel {r['travel_mm'] - pure['travel_mm']:+.0f} mm")
        if diffs:
            dd = np.concatenate(diffs)
            d, se = mean_se(dd)
            out.append(f"grid_exact hybrid (K={HYBRID_K:g}) vs pure: F1 {_fmt(d, se)} ({_verdict(d, se)}); "
                       + "; ".join(parts))
        # 3. constrained forms vs RASEC's own setting
        if own is not None:
            cons = [r for r in R if r["solver"] != "rasec"]
            best = max(cons, key=lambda r: r["f1"]) if cons else None
            wins = [r for r in cons if _verdict(*_paired(r["f1_trials"], own["f1_trials"])) == "higher"]
            out.append(
                f"RASEC own setting (K={RASEC_OWN_K:g}): F1 {own['f1']:.3f}, travel {own['travel_mm']:.0f} mm, "
                f"rotation {own['rotation_deg']:.0f} deg, largest step {own['max_step_mm']:.1f} mm / "
                f"{own['max_step_deg']:.1f} deg."
            )
            if best is not None:
                d, se = _paired(best["f1_trials"], own["f1_trials"])
                out.append(
                    f"best constrained row: {best['form']} {best['settings']} F1 {best['f1']:.3f} "
                    f"({_fmt(d, se)} vs RASEC own, {_verdict(d, se)}), travel {best['travel_mm']:.0f} mm, "
                    f"rotation {best['rotation_deg']:.0f} deg; constrained rows with significantly higher F1 "
                    f"than RASEC's own setting: {len(wins)} of {len(cons)}"
                    + (": " + ", ".join(f"{w['form']} {w['settings']}" for w in wins[:6])
                       + (", …" if len(wins) > 6 else "") if wins else ".")
                )
        # 4. penalty points dominated (F1 at least as high, no more travel and rotation)
        for r in (r for r in R if r["solver"] == "rasec"):
            dom = [c for c in R if c["solver"] != "rasec" and c["f1"] >= r["f1"]
                   and c["travel_mm"] <= r["travel_mm"] and c["rotation_deg"] <= r["rotation_deg"]]
            if dom:
                c = max(dom, key=lambda c: c["f1"])
                out.append(f"rasec K={r['K']:g} (F1 {r['f1']:.3f}, {r['travel_mm']:.0f} mm, {r['rotation_deg']:.0f} deg) "
                           f"is dominated by {len(dom)} constrained rows; best: {c['form']} {c['settings']} "
                           f"F1 {_fmt(*_paired(c['f1_trials'], r['f1_trials']))}, {c['travel_mm']:.0f} mm, "
                           f"{c['rotation_deg']:.0f} deg")
            else:
                out.append(f"rasec K={r['K']:g} (F1 {r['f1']:.3f}, {r['travel_mm']:.0f} mm, "
                           f"{r['rotation_deg']:.0f} deg) is dominated by no constrained row")
        # 5. the (F1, travel) Pareto front
        front = pareto_front(R, "travel_mm")
        out.append("Pareto front (max F1, min travel): " + ", ".join(
            f"{r['form']} {r['settings']} ({r['f1']:.3f}, {r['travel_mm']:.0f} mm)" for r in front))
        front = pareto_front(R, "rotation_deg")
        out.append("Pareto front (max F1, min rotation): " + ", ".join(
            f"{r['form']} {r['settings']} ({r['f1']:.3f}, {r['rotation_deg']:.0f} deg)" for r in front))
        v = [r for r in R if r["violations"]]
        out.append("constraint violations in constrained rows: " + ("none" if not v else ", ".join(
            f"{r['form']} {r['settings']}: {r['violations']:.2f}/episode" for r in v)))
        out.append("")
    return "\n".join(out)


def _find(R, solver, K, M, N):
    return next(r for r in R if r["solver"] == solver and r["K"] == K and r["M"] == M and r["N"] == N)
