"""Quality study: F1 beside the energy spent, on the paper's fixed
problems and on seeded random layouts nobody tuned for.

    rows = quality_rows(trials=10, layouts=50)
    print(quality_table(rows))

Fixed problems: ``trials`` seeds (seed -> start point). Random layouts
(``problems/random_rings.toml``): layout seeds 0..layouts-1, one trial each
with start seed = layout seed. Every run is noise-free with the problem's
probe budget (60) and the planner's own estimate {μ ≥ h}.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from ..episode import run_episode
from ..paper import PAPER_TABLE3
from ..problem import Problem, load_problem
from ..stats import mean_std, plus_minus

__all__ = ["DEFAULT_SOLVERS", "PAPER_F1", "quality_rows", "quality_table", "solver_label"]

#: the paper's reported RASEC F1 (Table III), for reference
PAPER_F1 = PAPER_TABLE3["rasec"][3]

#: (label, solver name, options): RASEC and RAS beside the region-model solvers
DEFAULT_SOLVERS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("rasec", "rasec", {}),
    ("ras", "ras", {}),
    ("edge", "edge", {}),
    ("edge K=0.5", "edge", {"K_d": 0.5, "K_beta": 0.5}),
    ("boundary", "boundary", {}),
    ("bands", "bands", {}),
    ("bands K=0.5", "bands", {"K_d": 0.5, "K_beta": 0.5}),
    ("lattice", "lattice", {}),
    ("lattice K=0.5", "lattice", {"K_d": 0.5, "K_beta": 0.5}),
)

FIXED = ("paper_two_rings", "paper_three_rings")


def solver_label(spec: str | tuple) -> tuple[str, str, dict[str, Any]]:
    """Normalise a solver spec: a name, or (label, name, options)."""
    if isinstance(spec, str):
        return spec, spec, {}
    label, name, opts = spec
    return str(label), str(name), dict(opts)


def _row(problem: str, label: str, results: list) -> dict[str, Any]:
    f1_mean, f1_std = mean_std([r.final["f1"] for r in results])
    return {
        "problem": problem,
        "solver": label,
        "runs": len(results),
        "f1_mean": f1_mean,
        "f1_std": f1_std,
        "precision_mean": float(np.mean([r.final["precision"] for r in results])),
        "recall_mean": float(np.mean([r.final["recall"] for r in results])),
        "travel_mm_mean": float(np.mean([r.final["travel_mm"] for r in results])),
        "rotation_deg_mean": float(np.mean([r.final["rotation_deg"] for r in results])),
        "step_ms_mean": float(np.mean([np.nanmean(r.step_ms[1:]) for r in results])),
        "violations": int(sum(r.violations["steps"] for r in results)),
    }


def quality_rows(
    trials: int = 10,
    layouts: int = 50,
    solvers: Iterable[str | tuple] = DEFAULT_SOLVERS,
    problems: Sequence[str] = FIXED,
    random_problem: str = "random_rings",
    layout_offset: int = 0,
    limits: dict[str, float] | None = None,
) -> list[dict[str, Any]]:
    """One row per (problem, solver): F1 mean/std, precision, recall, travel, rotation.

    ``limits`` (e.g. ``{"max_step_mm": 10, "max_base_rotation_deg": 5}``) sets
    hard limits on every problem. Random layouts are reported as one row named
    ``random_rings[offset..offset+layouts-1]``.
    """
    specs = [solver_label(s) for s in solvers]
    probs: list[tuple[str, list[tuple[Problem, int]]]] = []
    for name in problems:
        p = load_problem(name)
        if limits:
            p = p.with_overrides(constraints=limits)
        probs.append((name, [(p, s) for s in range(trials)]))
    if layouts:
        base = load_problem(random_problem)
        if limits:
            base = base.with_overrides(constraints=limits)
        seeds = range(layout_offset, layout_offset + layouts)
        probs.append((f"{random_problem}[{seeds[0]}..{seeds[-1]}]", [(base.with_layout(s), s) for s in seeds]))
    rows = []
    for pname, runs in probs:
        for label, name, opts in specs:
            res = [run_episode(p, name, seed, solver_options=opts, record_every_step=False) for p, seed in runs]
            rows.append(_row(pname, label, res))
    return rows


def quality_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of :func:`quality_rows`, with the paper's F1 for reference."""
    head = ("| problem | solver | F1 mean ± std | precision | recall | travel mm | rotation deg | step ms |\n"
            "|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        lines.append(
            f"| {r['problem']} | {r['solver']} | {plus_minus(r['f1_mean'], r['f1_std'])} | "
            f"{r['precision_mean']:.3f} | {r['recall_mean']:.3f} | {r['travel_mm_mean']:.0f} | "
            f"{r['rotation_deg_mean']:.0f} | {r.get('step_ms_mean', math.nan):.1f} |"
        )
    lines.append(f"\nPaper (RASEC, Table III): F1 {PAPER_F1:.3f}.")
    return "\n".join(lines)
