"""The paper's tables beside ours: Table II (kernels), Table III (strategies),
Fig. 4 (energy), and the hard-constraints-vs-penalty section (Eq. 1 posed directly).

Every number is a mean over seeded trials (seed t = 0..T−1, paired across
rows: the same seed starts every solver at the same point).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from .episode import run_episode
from .problem import Problem, load_problem

__all__ = [
    "CONSTRAINED_SWEEP",
    "PAPER_ENERGY",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "constrained",
    "energy",
    "format_report",
    "reproduce_all",
    "table2",
    "table3",
]

PAPER_TABLE2 = {"SE": 0.943, "TP": 0.923, "OU": 0.910, "SE-OU": 0.951}
#: Table III; the paper's rows "EVR" and "IE" are the strategies its text calls UNC and EI.
PAPER_TABLE3 = {
    "random": ("Random Sampling-Baseline", 0.766, 0.397, 0.523),
    "unc": ("EVR (text: UNC)", 0.791, 0.813, 0.802),
    "ei": ("IE (text: EI)", 0.780, 0.786, 0.783),
    "lse": ("LSE", 0.867, 0.918, 0.892),
    "ils-ucb": ("ILS-UCB", 0.911, 0.432, 0.586),
    "rasec": ("RASEC-Ours", 0.932, 0.973, 0.952),
}
PAPER_ENERGY = {"travel_reduction_pct": 50.0, "rotation_reduction_pct": 71.4}
TABLE3_SOLVERS = ("random", "unc", "evr", "ei", "lse", "ils-ucb", "ras", "rasec")
#: (M mm, N deg) pairs where both limits bind on the planar model; the UR5 turns
#: its base about ten times less per mm, so its N is scaled by 1/10.
CONSTRAINED_SWEEP = ((5.0, 3.0), (8.0, 4.0), (10.0, 5.0), (15.0, 8.0), (20.0, 10.0))
UR5_ROTATION_SCALE = 0.1

Progress = Callable[[str], None] | None


def _trials(problem: Problem, solver: str, trials: int, options: dict | None = None, progress: Progress = None):
    out = []
    for seed in range(trials):
        out.append(run_episode(problem, solver, seed, solver_options=options))
        if progress:
            progress(f"{problem.name} {solver} seed {seed}")
    return out


def _summ(results, keys=("precision", "recall", "f1", "travel_mm", "rotation_deg")) -> dict[str, float]:
    row: dict[str, float] = {}
    for k in keys:
        v = np.array([r.final[k] for r in results])
        row[k] = float(v.mean())
        row[f"{k}_std"] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    row["violations"] = int(sum(r.violations["steps"] for r in results))
    row["step_ms_median"] = float(np.median(np.concatenate([r.step_ms for r in results])))
    return row


def table2(trials: int = 10, progress: Progress = None) -> list[dict[str, Any]]:
    """RASEC on the single ring under each kernel (paper Table II).

    SE and OU use l = 4 mm (paper Fig. 2); TP the fixed R (workspace
    diagonal); SE-OU the paper's σ_f, l₁, l₂ with our α, β.
    """
    base = load_problem("paper_single_ring")
    specs = {"SE": {"l_mm": 4.0}, "OU": {"l_mm": 4.0}, "TP": {}, "SE-OU": {}}
    rows = []
    for name, params in specs.items():
        p = base.with_overrides(kernel_name=name, kernel_params=params)
        s = _summ(_trials(p, "rasec", trials, progress=progress))
        rows.append({"kernel": name, "f1": s["f1"], "f1_std": s["f1_std"], "paper_f1": PAPER_TABLE2[name]})
    return rows


def table3(trials: int = 10, progress: Progress = None, solvers: Iterable[str] = TABLE3_SOLVERS) -> list[dict[str, Any]]:
    """Every strategy on the two-ring sample (paper Table III)."""
    p = load_problem("paper_two_rings")
    rows = []
    for solver in solvers:
        s = _summ(_trials(p, solver, trials, progress=progress))
        paper = PAPER_TABLE3.get(solver)
        rows.append({
            "solver": solver,
            "precision": s["precision"], "recall": s["recall"], "f1": s["f1"], "f1_std": s["f1_std"],
            "paper_row": paper[0] if paper else None,
            "paper_precision": paper[1] if paper else None,
            "paper_recall": paper[2] if paper else None,
            "paper_f1": paper[3] if paper else None,
        })
    return rows


def energy(trials: int = 10, progress: Progress = None) -> list[dict[str, Any]]:
    """RAS vs RASEC on the two-ring sample (paper Fig. 4): F1, travel, rotation."""
    p = load_problem("paper_two_rings")
    rows = []
    for solver in ("ras", "rasec"):
        s = _summ(_trials(p, solver, trials, progress=progress))
        rows.append({"solver": solver, "f1": s["f1"], "travel_mm": s["travel_mm"], "rotation_deg": s["rotation_deg"],
                     "f1_std": s["f1_std"], "travel_mm_std": s["travel_mm_std"], "rotation_deg_std": s["rotation_deg_std"]})
    ras, rasec = rows
    for key in ("travel_mm", "rotation_deg"):
        rasec[f"{key.split('_')[0]}_reduction_pct"] = 100.0 * (1.0 - rasec[key] / ras[key])
    return rows


def _active_fraction(results, M: float, N: float) -> tuple[float, float]:
    """Share of steps where the move used >= 90 % of M (of N)."""
    d = np.concatenate([r.step_travel_mm[1:] for r in results])
    a = np.concatenate([r.step_rotation_deg[1:] for r in results])
    return float(np.mean(d >= 0.9 * M)), float(np.mean(a >= 0.9 * N))


def _limit_violations(results, M: float, N: float) -> tuple[int, float, float]:
    """Steps of recorded episodes over M or N (count), and the worst excesses."""
    d = np.concatenate([r.step_travel_mm for r in results])
    a = np.concatenate([r.step_rotation_deg for r in results])
    over = (d > M + 1e-6) | (a > N + 1e-6)
    return int(over.sum()), float(max(0.0, (d - M).max())), float(max(0.0, (a - N).max()))


def constrained(trials: int = 10, progress: Progress = None, robots: Iterable[str] = ("planar", "ur5"),
                sweep=CONSTRAINED_SWEEP, problem: str = "paper_two_rings") -> list[dict[str, Any]]:
    """Hard constraints vs penalty: grid_exact (pure, hybrid K_d = K_β = 0.1) over (M, N)
    beside rasec and ras, whose violations of the same limits are counted.

    rasec and ras do not see the limits, so their episodes are run once per
    robot and checked against every (M, N) of the sweep.
    """
    base = load_problem(problem)
    hard = (("grid_exact", {}, "pure"), ("grid_exact", {"K_d": 0.1, "K_beta": 0.1}, "hybrid"))
    soft = (("rasec", {}, "penalty"), ("ras", {}, "none"))
    rows = []
    for robot in robots:
        scale = UR5_ROTATION_SCALE if robot == "ur5" else 1.0
        free = base.with_overrides(robot_model=robot)
        unconstrained = {solver: _trials(free, solver, trials, opts, progress) for solver, opts, _ in soft}
        for M, N0 in sweep:
            N = N0 * scale
            p = base.with_overrides(robot_model=robot, max_step_mm=M, max_base_rotation_deg=N)
            runs = [(solver, form, _trials(p, solver, trials, opts, progress)) for solver, opts, form in hard]
            runs += [(solver, form, unconstrained[solver]) for solver, _, form in soft]
            for solver, form, res in runs:
                s = _summ(res)
                count, worst_d, worst_r = _limit_violations(res, M, N)
                act_d, act_r = _active_fraction(res, M, N)
                rows.append({
                    "solver": solver, "form": form, "robot": robot, "max_step_mm": M, "max_base_rotation_deg": N,
                    "f1": s["f1"], "f1_std": s["f1_std"], "travel_mm": s["travel_mm"],
                    "rotation_deg": s["rotation_deg"], "violations": count,
                    "worst_step_excess_mm": worst_d, "worst_rotation_excess_deg": worst_r,
                    "step_limit_active": act_d, "rotation_limit_active": act_r,
                    "step_ms_median": s["step_ms_median"],
                })
    return rows


def reproduce_all(trials: int = 10, progress: Progress = None, sections: Iterable[str] | None = None) -> dict[str, Any]:
    """Every section; the JSON written by ``rasec-opt reproduce --json``."""
    fns = {"table2": table2, "table3": table3, "energy": energy, "constrained": constrained}
    out: dict[str, Any] = {"trials": trials}
    for name in sections or fns:
        out[name] = fns[name](trials=trials, progress=progress)
    return out


def _fmt(v, nd=3) -> str:
    return "—" if v is None else f"{v:.{nd}f}"


def format_report(rep: dict[str, Any]) -> str:
    """Markdown tables, ours beside the paper's."""
    T = rep.get("trials")
    lines: list[str] = []
    if "table2" in rep:
        lines += [f"### Table II — RASEC under each kernel, single ring, 60 probes ({T} trials)", "",
                  "| kernel | F1 (ours, mean ± std) | F1 (paper) |", "|---|---|---|"]
        for r in rep["table2"]:
            lines.append(f"| {r['kernel']} | {r['f1']:.3f} ± {r['f1_std']:.3f} | {r['paper_f1']:.3f} |")
        lines.append("")
    if "table3" in rep:
        lines += [f"### Table III — strategies, two rings, 60 probes ({T} trials)", "",
                  "| solver | precision | recall | F1 (mean ± std) | paper row | paper P | paper R | paper F1 |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rep["table3"]:
            lines.append(
                f"| {r['solver']} | {r['precision']:.3f} | {r['recall']:.3f} | {r['f1']:.3f} ± {r['f1_std']:.3f} | "
                f"{r['paper_row'] or '—'} | {_fmt(r['paper_precision'])} | {_fmt(r['paper_recall'])} | {_fmt(r['paper_f1'])} |")
        lines.append("")
    if "energy" in rep:
        ras, rasec = rep["energy"]
        lines += [f"### Fig. 4 — energy terms, two rings ({T} trials)", "",
                  "| solver | F1 | travel (mm) | rotation (deg) |", "|---|---|---|---|"]
        for r in rep["energy"]:
            lines.append(f"| {r['solver']} | {r['f1']:.3f} | {r['travel_mm']:.0f} ± {r['travel_mm_std']:.0f} | "
                         f"{r['rotation_deg']:.0f} ± {r['rotation_deg_std']:.0f} |")
        lines += ["", f"Reduction by the energy terms: travel {rasec['travel_reduction_pct']:.1f} % "
                  f"(paper {PAPER_ENERGY['travel_reduction_pct']:.0f} %), rotation {rasec['rotation_reduction_pct']:.1f} % "
                  f"(paper {PAPER_ENERGY['rotation_reduction_pct']:.1f} %).", ""]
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
    return "\n".join(lines)
