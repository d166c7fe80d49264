"""One task of the benchmark sweep: its ``(problem, preset, seed)`` episode, run to a small
summary (JSON-able, picklable) that the sweep puts in its tables."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from .presets import Preset
from .problem import Problem, load_problem

if TYPE_CHECKING:
    from .episode import EpisodeResult
    from .planner_map import Estimate

__all__ = ["MapView", "Task", "cached_problem", "map_view", "run_task", "task_problem"]


@dataclass(frozen=True)
class Task:
    """One episode to run. ``problem`` is a problem file path (loaded once per
    worker) or a :class:`Problem`; ``iterations`` ``None`` = the problem's probes."""

    problem: str | Problem
    preset: Preset
    seed: int
    iterations: int | None = None
    index: int = 0
    curves: bool = True  # False: F1 only after the last probe (same episode, cheaper); ``f1_curve`` None
    keep_map: bool = False  # True: the summary holds the episode's map panel too (``"map_view"``, a MapView)


@dataclass(frozen=True)
class MapView:
    """What a map panel (:func:`rasec_opt.plots.draw_map`) shows of one episode, without its
    planner: small and picklable, so a sweep's worker can hand back the map of an episode it
    ran and the map figure need not run that episode again. Lengths in mm."""

    problem: str
    solver: str
    seed: int
    #: (T, 3) probed x_mm, y_mm, value, in order
    probes: np.ndarray
    #: the last step's metrics (:attr:`rasec_opt.episode.EpisodeResult.final`)
    final: dict[str, float]
    #: probes in the episode (its F1 curve's length)
    n_probes: int
    estimate: Estimate
    #: the workspace grid's x and y axes (mm)
    axes: tuple[np.ndarray, np.ndarray]
    #: the true regions' outlines, each closed (first vertex repeated; mm)
    outlines: tuple[np.ndarray, ...]
    #: an image phantom's true region (ny, nx; 1 inside) where it has no outlines, else None
    truth_image: np.ndarray | None


def map_view(result: EpisodeResult | MapView) -> MapView:
    """The :class:`MapView` of an episode's result (a MapView is returned as it is)."""
    if isinstance(result, MapView):
        return result
    problem = result.planner.problem
    ph = problem.phantom
    outlines = tuple(np.vstack([r.vertices(), r.vertices()[:1]]) for r in ph.regions) if ph is not None else ()
    truth = None
    if ph is not None and not ph.regions:
        truth = problem.truth_mask.reshape(problem.workspace.shape).astype(float)
    return MapView(problem=result.problem, solver=result.solver, seed=result.seed, probes=np.asarray(result.probes),
                   final=result.final, n_probes=len(result.f1), estimate=result.estimate,
                   axes=tuple(problem.workspace.axes), outlines=outlines, truth_image=truth)


@lru_cache(maxsize=32)
def cached_problem(path: str) -> Problem:
    """The problem file at ``path``, loaded once per process (a worker runs many tasks on it)."""
    return load_problem(path)


def task_problem(task: Task) -> Problem:
    """The problem the task's episode runs on (layout drawn, preset applied)."""
    base = cached_problem(task.problem) if isinstance(task.problem, str) else task.problem
    return task.preset.apply(base.with_layout(task.seed))  # a random layout: one per seed



def run_task(task: Task) -> dict[str, Any]:
    """Run one episode and return its small summary (JSON-able, picklable)."""
    from .episode import episode_region, run_episode
    from .limits import reference_limits

    problem = task_problem(task)
    base_name = (cached_problem(task.problem) if isinstance(task.problem, str) else task.problem).name
    t0 = time.perf_counter()
    res = run_episode(problem, task.preset.solver, seed=task.seed, n_probes=task.iterations,
                      solver_options=task.preset.options, record_every_step=task.curves)
    wall = time.perf_counter() - t0
    f = res.final
    v = res.violations
    out = {
        "index": task.index,
        "problem": base_name,
        "solver": task.preset.name,
        "seed": task.seed,
        "shape_class": res.shape_class,
        "iterations": len(res.f1),
        "start_mm": [float(a) for a in res.probes[0, :2]],
        "precision": f["precision"], "recall": f["recall"], "f1": f["f1"], "f1_interior": f["f1_interior"],
        "travel_mm": f["travel_mm"], "rotation_deg": f["rotation_deg"],
        "violations": int(v["steps"]),
        "worst_step_excess_mm": float(v["worst_step_excess_mm"]),
        "worst_rotation_excess_deg": float(v["worst_rotation_excess_deg"]),
        "fallbacks": int(np.sum(res.fallback)),
        "total_travel_mm": _budget(problem.constraints.total_travel_mm),
        "total_base_rotation_deg": _budget(problem.constraints.total_base_rotation_deg),
        "budget_violations": int(v["budget_steps"]),
        "travel_over_budget_mm": float(v["travel_over_budget_mm"]),
        "rotation_over_budget_deg": float(v["rotation_over_budget_deg"]),
        "robot": problem.robot_config.model,
        "max_step_mm": _budget(problem.constraints.max_step_mm),
        "max_base_rotation_deg": _budget(problem.constraints.max_base_rotation_deg),
        "reference_violations": int(reference_limits(problem.robot_config.model).violations(
            res.step_travel_mm, res.step_rotation_deg)["steps"]),
        "f1_curve": [float(a) for a in res.f1] if task.curves else None,
        "travel_curve_mm": [float(a) for a in res.travel_mm],
        "rotation_curve_deg": [float(a) for a in res.rotation_deg],
        "step_ms": [float(a) for a in res.step_ms],
        "step_travel_mm": [float(a) for a in res.step_travel_mm],
        "step_rotation_deg": [float(a) for a in res.step_rotation_deg],
        "episode_s": wall,
        "region": episode_region(res, problem),
    }
    if task.keep_map:
        out["map_view"] = replace(map_view(res), solver=task.preset.name)
    return out


def _budget(b: float) -> float | None:
    return float(b) if math.isfinite(b) else None
