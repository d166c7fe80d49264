"""The paper's tables beside ours: Table II (kernels), Table III (strategies),
Fig. 4 (energy), and the hard-constraints-vs-penalty section (Eq. 1 posed directly).

Table II, Table III and Fig. 4 are shown under both prior means: the paper's
(Section III: "the prior mean function is set to be zero", m₀ = 0) and ours
(m₀ = the level h, the package default), side by side and labelled, with the
paper's numbers beside both. Table II is shown for two kernel parameter sets:
the paper's, and lengths chosen for every kernel by one procedure on held-out
layouts (:mod:`rasec_opt.studies.kernel_sets`).

Every number is a mean over seeded trials (seed t = 0..T−1, paired across
rows: the same seed starts every solver at the same point); ± is the sample
standard deviation (ddof = 1, :mod:`rasec_opt.stats`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from ..bench import EpisodeBatch
from ..paper import PAPER_ENERGY, PAPER_TABLE2, PAPER_TABLE3
from ..robots import robot_model, robot_names
from ..stats import mean_std, paired_diff, plus_minus, verdict
from .budget import BUDGET_TRIALS, budget_followup, budget_plan, budget_rows, budget_text
from .kernel_sets import PRIOR_MEANS, kernel_params
from .shapes import shapes_followup, shapes_plan, shapes_rows
from .shapes_report import shapes_text

__all__ = [
    "CONSTRAINED_SWEEP",
    "DEFAULT_SECTIONS",
    "PAPER_ENERGY",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "SECTIONS",
    "SECTION_TRIALS",
    "format_report",
    "reproduce_all",
    "section_trials",
    "table2_winners",
]

TABLE3_WHY = ("The paper's Table III row \"EVR\" is the strategy its text calls uncertainty sampling (UNC), "
              "so it is shown beside both readings: `unc` (the text) and `evr` (the row label); \"IE\" is the text's EI.")
TABLE3_SOLVERS = ("random", "unc", "evr", "ei", "lse", "ils-ucb", "ras", "rasec")
#: Table II problems: the paper's single ring, and held-out random layouts (layout seed = trial seed)
TABLE2_PROBLEMS = ("paper_single_ring", "random_rings")
TABLE2_SETS = ("paper", "tuned")
PROBLEM_LABELS = {"paper_single_ring": "single ring", "random_rings": "random layouts"}
#: (M mm, N deg) pairs where both limits bind on the planar model; each robot model
#: scales N by its ``study_rotation_scale`` (the UR5 turns its base about ten times
#: less per mm: 1/10), and robot models without one are left out of the study.
CONSTRAINED_SWEEP = ((5.0, 3.0), (8.0, 4.0), (10.0, 5.0), (15.0, 8.0), (20.0, 10.0))

Progress = Callable[[dict], None] | None


def _summ(eps: list[dict], keys=("precision", "recall", "f1", "travel_mm", "rotation_deg")) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for k in keys:
        row[k], row[f"{k}_std"] = mean_std([e[k] for e in eps])
    row["f1_trials"] = [float(e["f1"]) for e in eps]
    row["violations"] = int(sum(e["violations"] for e in eps))
    row["step_ms_median"] = float(np.median(np.concatenate([e["step_ms"] for e in eps])))
    return row


def _prior_label(prior: float | str) -> str:
    return next(label for label, p in PRIOR_MEANS if p == prior)


# Each section: plan(batch, trials) -> state, then rows(state, results) -> list of rows.
def _table2_plan(b: EpisodeBatch) -> list:
    """RASEC under each kernel (paper Table II), for both parameter sets
    (:mod:`rasec_opt.studies.kernel_sets`) and both prior means, on the single
    ring and on held-out random layouts."""
    plan = []
    for pset in TABLE2_SETS:
        for _, prior in PRIOR_MEANS:
            for problem in TABLE2_PROBLEMS:
                for name in PAPER_TABLE2:
                    params = kernel_params(pset, name, prior)
                    key = b.add(problem, "rasec", kernel=name, kernel_params=_frozen(params), prior_mean=prior)
                    plan.append((pset, prior, problem, name, params, key))
    return plan


def _table2_rows(plan, res) -> list[dict[str, Any]]:
    rows = []
    for pset, prior, problem, name, params, key in plan:
        s = _summ(res[key])
        rows.append({"params": pset, "prior_mean": prior, "problem": problem, "kernel": name,
                     "kernel_params": params, "f1": s["f1"], "f1_std": s["f1_std"], "f1_trials": s["f1_trials"],
                     "paper_f1": PAPER_TABLE2[name]})
    return rows


def table2_winners(rows: list[dict[str, Any]]) -> list[str]:
    """Per (parameter set, prior mean, problem): the kernel with the highest mean F1 and
    every other kernel's paired difference to it (± standard error, seeds paired)."""
    out = []
    for pset in dict.fromkeys(r["params"] for r in rows):
        for prior in dict.fromkeys(r["prior_mean"] for r in rows):
            for problem in dict.fromkeys(r["problem"] for r in rows):
                R = [r for r in rows if (r["params"], r["prior_mean"], r["problem"]) == (pset, prior, problem)]
                if not R:
                    continue
                best = max(R, key=lambda r: r["f1"])
                parts = []
                for r in R:
                    if r is not best:
                        d, se = paired_diff(r["f1_trials"], best["f1_trials"])
                        parts.append(f"{r['kernel']} {plus_minus(d, se, signed=True)} ({verdict(d, se)})")
                out.append(f"{pset} parameters, {_prior_label(prior)}, {PROBLEM_LABELS.get(problem, problem)}: "
                           f"{best['kernel']} "
                           f"wins (F1 {best['f1']:.3f}); others vs it: " + "; ".join(parts))
    return out


def _table3_plan(b: EpisodeBatch, solvers: Iterable[str] = TABLE3_SOLVERS) -> list:
    """Every strategy on the two-ring sample (paper Table III), under both prior means."""
    return [(solver, prior, b.add("paper_two_rings", solver, prior_mean=prior))
            for _, prior in PRIOR_MEANS for solver in solvers]


def _table3_rows(plan, res) -> list[dict[str, Any]]:
    rows = []
    for solver, prior, key in plan:
        s = _summ(res[key])
        paper = PAPER_TABLE3.get(solver)
        rows.append({
            "solver": solver, "prior_mean": prior,
            "precision": s["precision"], "recall": s["recall"], "f1": s["f1"], "f1_std": s["f1_std"],
            "paper_row": paper[0] if paper else None,
            "paper_precision": paper[1] if paper else None,
            "paper_recall": paper[2] if paper else None,
            "paper_f1": paper[3] if paper else None,
        })
    return rows


def _energy_plan(b: EpisodeBatch) -> list:
    """RAS vs RASEC on the two-ring sample (paper Fig. 4), under both prior means."""
    return [(solver, prior, b.add("paper_two_rings", solver, prior_mean=prior))
            for _, prior in PRIOR_MEANS for solver in ("ras", "rasec")]


def _energy_rows(plan, res) -> list[dict[str, Any]]:
    rows = []
    for solver, prior, key in plan:
        s = _summ(res[key])
        rows.append({"solver": solver, "prior_mean": prior, "f1": s["f1"], "travel_mm": s["travel_mm"],
                     "rotation_deg": s["rotation_deg"], "f1_std": s["f1_std"], "travel_mm_std": s["travel_mm_std"],
                     "rotation_deg_std": s["rotation_deg_std"]})
    for ras, rasec in zip(rows[0::2], rows[1::2]):
        for key in ("travel_mm", "rotation_deg"):
            rasec[f"{key.split('_')[0]}_reduction_pct"] = 100.0 * (1.0 - rasec[key] / ras[key])
    return rows


def _steps(eps, key) -> np.ndarray:
    return np.concatenate([np.asarray(e[key]) for e in eps])


def _active_fraction(eps, M: float, N: float) -> tuple[float, float]:
    """Share of moves (after the first probe) that used >= 90 % of M (of N)."""
    d = np.concatenate([np.asarray(e["step_travel_mm"][1:]) for e in eps])
    a = np.concatenate([np.asarray(e["step_rotation_deg"][1:]) for e in eps])
    return float(np.mean(d >= 0.9 * M)), float(np.mean(a >= 0.9 * N))


def _limit_violations(eps, M: float, N: float) -> tuple[int, float, float]:
    """Steps of recorded episodes over M or N (count), and the worst excesses."""
    d, a = _steps(eps, "step_travel_mm"), _steps(eps, "step_rotation_deg")
    over = (d > M + 1e-6) | (a > N + 1e-6)
    return int(over.sum()), float(max(0.0, (d - M).max())), float(max(0.0, (a - N).max()))


HARD_FORMS = (("grid_exact", {}, "pure"), ("grid_exact", {"K_d": 0.1, "K_beta": 0.1}, "hybrid"))
SOFT_FORMS = (("rasec", {}, "penalty"), ("ras", {}, "none"))


def _constrained_plan(b: EpisodeBatch, robots: Iterable[str] | None = None, sweep=CONSTRAINED_SWEEP,
                      problem: str = "paper_two_rings") -> list:
    """Hard constraints vs penalty: grid_exact (pure, hybrid K_d = K_β = 0.1) over (M, N)
    beside rasec and ras, whose violations of the same limits are counted.

    rasec and ras do not see the limits, so their episodes are run once per
    robot and checked against every (M, N) of the sweep.
    """
    plan = []
    if robots is None:
        robots = [n for n in robot_names() if robot_model(n).study_rotation_scale is not None]
    for robot in robots:
        scale = robot_model(robot).study_rotation_scale or 1.0
        free = {solver: b.add(problem, solver, opts, robot=robot) for solver, opts, _ in SOFT_FORMS}
        for M, N0 in sweep:
            N = N0 * scale
            for solver, opts, form in HARD_FORMS:
                key = b.add(problem, solver, opts, robot=robot, max_step_mm=M, max_base_rotation_deg=N)
                plan.append((robot, M, N, solver, form, key))
            for solver, _, form in SOFT_FORMS:
                plan.append((robot, M, N, solver, form, free[solver]))
    return plan


def _constrained_rows(plan, res) -> list[dict[str, Any]]:
    rows = []
    for robot, M, N, solver, form, key in plan:
        eps = res[key]
        s = _summ(eps)
        count, worst_d, worst_r = _limit_violations(eps, M, N)
        act_d, act_r = _active_fraction(eps, M, N)
        rows.append({
            "solver": solver, "form": form, "robot": robot, "max_step_mm": M, "max_base_rotation_deg": N,
            "f1": s["f1"], "f1_std": s["f1_std"], "travel_mm": s["travel_mm"],
            "rotation_deg": s["rotation_deg"], "violations": count,
            "worst_step_excess_mm": worst_d, "worst_rotation_excess_deg": worst_r,
            "step_limit_active": act_d, "rotation_limit_active": act_r,
            "step_ms_median": s["step_ms_median"],
        })
    return rows


def _frozen(d: dict) -> tuple:
    return tuple(sorted(d.items()))


def _pareto_plan(b: EpisodeBatch) -> list:
    """Penalty vs hard limits vs lookahead on two and three rings (:mod:`rasec_opt.studies.pareto`)."""
    from .pareto import pareto_plan

    return pareto_plan(b)


def _pareto_rows(plan, res) -> list[dict[str, Any]]:
    from .pareto import pareto_rows_from

    rows = pareto_rows_from(plan, res)
    for r in rows:  # JSON: no inf
        for k in ("M", "N"):
            if isinstance(r[k], float) and math.isinf(r[k]):
                r[k] = None
    return rows


SECTIONS = {
    "table2": (_table2_plan, _table2_rows),
    "table3": (_table3_plan, _table3_rows),
    "energy": (_energy_plan, _energy_rows),
    "constrained": (_constrained_plan, _constrained_rows),
    "pareto": (_pareto_plan, _pareto_rows),
    "budget": (budget_plan, budget_rows, budget_followup),
    "shapes": (shapes_plan, shapes_rows, shapes_followup),
}
#: sections run by default (pareto is 720 episodes, ~10 minutes of CPU: ask for it)
DEFAULT_SECTIONS = ("table2", "table3", "energy", "constrained")
#: seeded trials per section when none are asked for
DEFAULT_TRIALS = 10
SECTION_TRIALS = {"budget": BUDGET_TRIALS}


def section_trials(name: str, trials: int | None = None) -> int:
    """The trials a section runs: ``trials`` when given, else its own default (10; budget: 20)."""
    return int(trials) if trials is not None else SECTION_TRIALS.get(name, DEFAULT_TRIALS)


def reproduce_all(trials: int | None = None, progress: Progress = None, sections: Iterable[str] | None = None,
                  jobs: int = 1) -> dict[str, Any]:
    """Every section (or the named ones), all episodes in one sweep over ``jobs`` processes
    (a section with a second stage, such as budget, in a second sweep); the JSON written by
    ``rasec-opt reproduce --json``. ``trials``: seeds per cell, default each section's own."""
    names = list(sections or DEFAULT_SECTIONS)
    per = {name: section_trials(name, trials) for name in names}
    batch = EpisodeBatch(DEFAULT_TRIALS)
    plans = {}
    for name in names:
        batch.trials = per[name]
        plans[name] = SECTIONS[name][0](batch)
    res = batch.run(jobs=jobs, progress=progress)
    later = EpisodeBatch(DEFAULT_TRIALS)
    for name in names:
        if len(SECTIONS[name]) > 2:
            later.trials = per[name]
            plans[name] = SECTIONS[name][2](plans[name], res, later)
    if later.cells:
        res.update(later.run(jobs=jobs, progress=progress))
    # "trials": what every section ran, or (mixed) what all but the budget section ran
    common = per[names[0]] if len(set(per.values())) == 1 else DEFAULT_TRIALS
    out: dict[str, Any] = {"trials": common, "section_trials": per}
    for name in names:
        out[name] = SECTIONS[name][1](plans[name], res)
    return out


def _fmt(v, nd=3) -> str:
    return "—" if v is None else f"{v:.{nd}f}"


def _pm(r: dict[str, Any], key: str = "f1", nd: int = 3) -> str:
    return plus_minus(r[key], r[key + "_std"], nd)


def _table2_text(rows: list[dict[str, Any]], T) -> list[str]:
    cols = [(prob, prior) for prob in dict.fromkeys(r["problem"] for r in rows)
            for _, prior in PRIOR_MEANS]
    lines = []
    for pset in dict.fromkeys(r["params"] for r in rows):
        R = [r for r in rows if r["params"] == pset]
        what = ("the paper's parameters (σ_f = 1; SE, OU l = 4 mm; SE-OU l₁ = 4, l₂ = 3.5 mm, α = β = 1; "
                "TP with the training-set R)" if pset == "paper" else
                "every kernel's lengths chosen by one procedure on random layouts 1000-1029, per prior mean "
                "(benchmarks/kernel_tuning.py)")
        lines += [f"### Table II — RASEC under each kernel, 60 probes, {what} ({T} trials)", "",
                  "| kernel | " + " | ".join(f"{PROBLEM_LABELS.get(p, p)}, {_prior_label(m)}" for p, m in cols) + " | F1 (paper) |",
                  "|---|" + "---|" * (len(cols) + 1)]
        for k in dict.fromkeys(r["kernel"] for r in R):
            cells = []
            for prob, prior in cols:
                r = next(x for x in R if (x["kernel"], x["problem"], x["prior_mean"]) == (k, prob, prior))
                cells.append(_pm(r) + ("" if pset == "paper" else " (" + ", ".join(
                    f"{a}={b}" for a, b in r["kernel_params"].items()) + ")"))
            lines.append(f"| {k} | " + " | ".join(cells) + f" | {PAPER_TABLE2[k]:.3f} |")
        lines += ["", (f"F1 mean ± std (ddof = 1) over seeds 0..{T - 1 if T else '?'}; random_rings: layout seed = "
                       "trial seed (held out: tuning used 1000+). Winners (paired differences ± standard error; "
                       "'higher'/'lower' = beyond two standard errors):"), ""]
        lines += [f"- {w}" for w in table2_winners(R)]
        lines.append("")
    return lines


def _table3_text(rows: list[dict[str, Any]], T) -> list[str]:
    lines = [f"### Table III — strategies, two rings, 60 probes ({T} trials)", "",
             "| solver | paper row | paper P / R / F1 | " + " | ".join(
                 f"{label}: P / R / F1 (mean ± std)" for label, _ in PRIOR_MEANS) + " |",
             "|---|---|---|" + "---|" * len(PRIOR_MEANS)]
    for solver in dict.fromkeys(r["solver"] for r in rows):
        R = {r["prior_mean"]: r for r in rows if r["solver"] == solver}
        r0 = next(iter(R.values()))
        paper = ("—" if r0["paper_row"] is None else
                 f"{r0['paper_precision']:.3f} / {r0['paper_recall']:.3f} / {r0['paper_f1']:.3f}")
        cells = [f"{R[p]['precision']:.3f} / {R[p]['recall']:.3f} / {_pm(R[p])}" for _, p in PRIOR_MEANS if p in R]
        lines.append(f"| {solver} | {r0['paper_row'] or '—'} | {paper} | " + " | ".join(cells) + " |")
    return lines + ["", TABLE3_WHY, ""]


def _energy_text(rows: list[dict[str, Any]], T) -> list[str]:
    lines = [f"### Fig. 4 — energy terms, two rings ({T} trials)", "",
             "| prior mean | solver | F1 | travel (mm) | rotation (deg) |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {_prior_label(r['prior_mean'])} | {r['solver']} | {_pm(r)} | {_pm(r, 'travel_mm', 0)} | "
                     f"{_pm(r, 'rotation_deg', 0)} |")
    lines.append("")
    for r in rows:
        if "travel_reduction_pct" in r:
            lines.append(f"Reduction by the energy terms, {_prior_label(r['prior_mean'])}: travel "
                         f"{r['travel_reduction_pct']:.1f} % (paper {PAPER_ENERGY['travel_reduction_pct']:.0f} %), "
                         f"rotation {r['rotation_reduction_pct']:.1f} % "
                         f"(paper {PAPER_ENERGY['rotation_reduction_pct']:.1f} %).")
    return lines + [""]


def format_report(rep: dict[str, Any]) -> str:
    """Markdown tables, ours beside the paper's."""
    T = rep.get("trials")
    lines: list[str] = []
    if "table2" in rep:
        lines += _table2_text(rep["table2"], T)
    if "table3" in rep:
        lines += _table3_text(rep["table3"], T)
    if "energy" in rep:
        lines += _energy_text(rep["energy"], T)
    if "constrained" in rep:
        lines += [f"### Hard constraints vs penalty, two rings ({T} trials)", "",
                  "| robot | M (mm) | N (deg) | solver | form | F1 | travel (mm) | rotation (deg) | violations | worst excess (mm / deg) | M active | N active |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in rep["constrained"]:
            lines.append(
                f"| {r['robot']} | {r['max_step_mm']:g} | {r['max_base_rotation_deg']:g} | {r['solver']} | {r['form']} | "
                f"{r['f1']:.3f} | {r['travel_mm']:.0f} | {r['rotation_deg']:.1f} | {r['violations']} | "
                f"{r['worst_step_excess_mm']:.1f} / {r['worst_rotation_excess_deg']:.2f} | "
                f"{100 * r['step_limit_active']:.0f} % | {100 * r['rotation_limit_active']:.0f} % |")
        lines.append("")
    if "pareto" in rep:
        from .pareto import pareto_summary

        lines += [f"### Penalty vs hard limits vs lookahead ({T} paired trials)", "",
                  "| problem | form | settings | F1 | ΔF1 ± SE (vs reference) | travel (mm) | rotation (deg) | violations |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rep["pareto"]:
            d = ("—" if r.get("reference") is None
                 else f"{plus_minus(r['f1_diff'], r['f1_se'], signed=True)} ({r['reference']})")
            v = "—" if r["violations"] is None else f"{r['violations']:.1f}"
            lines.append(f"| {r['problem']} | {r['form']} | {r['settings']} | {r['f1']:.3f} | {d} | "
                         f"{r['travel_mm']:.0f} | {r['rotation_deg']:.0f} | {v} |")
        lines += ["", pareto_summary([{**r, "M": math.inf if r["M"] is None else r["M"],
                                       "N": math.inf if r["N"] is None else r["N"]} for r in rep["pareto"]]), ""]
    if "budget" in rep:
        lines += budget_text(rep["budget"], rep.get("section_trials", {}).get("budget", T))
    if "shapes" in rep:
        lines += shapes_text(rep["shapes"], rep.get("section_trials", {}).get("shapes", T))
    return "\n".join(lines)
