"""Problems × solver presets × seeded trials → tables, in one process, many, or on Dask.

Every task is one ``(problem, preset, seed)`` episode; it returns a small
picklable summary (:func:`run_task`), never the planner. Tasks run serially
(``jobs=1``), in local worker processes (``jobs>1``,
:class:`concurrent.futures.ProcessPoolExecutor`) or on a Dask cluster
(``dask="tcp://host:8786"`` or a ``distributed.Client``); the results are put
back in task order, so the table is the same bit for bit whichever way it ran
(timings aside). BLAS runs single-threaded inside every task, which keeps the
arithmetic identical across the three paths and stops two workers from
oversubscribing two cores.

Seeds 0..trials−1 are paired across presets: trial ``s`` starts every preset
at the same point with the same probe noise (and, for a problem with a
``[phantom.random]`` layout, on the same layout ``problem.with_layout(s)``).
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bench_report import format_markdown, is_output_name, machine_info, print_table
from .bench_task import MapView, Task, run_task, task_problem
from .bench_task import cached_problem as _load
from .bounds import check_problem_run, check_sweep, max_jobs
from .config import json_text
from .inert import shown
from .mplrc import matplotlib_without_working_dir_rc
from .numerics import blas_threads
from .outputs import held_interrupts, replace_together
from .presets import Preset, PresetError, load_presets
from .problem import Problem, ProblemError, load_problem, problem_paths, resolve_problem_path
from .robots import model_grid_cost
from .solvers import solver_class
from .stats import mean_std

__all__ = ["BenchResult", "Task", "aggregate", "format_markdown", "machine_info", "make_tasks", "map_results",
           "print_table", "resolve_problems", "run_bench", "run_task", "task_problem", "write_figures", "write_outputs"]

#: Columns of results.json / results.csv, in order. ``violations`` and
#: ``fallbacks`` are means per episode (steps); ``*_total`` the sums.
#: ``budget_violations``: steps per episode that took the travel or rotation
#: past an episode budget; ``total_travel_mm``, ``total_base_rotation_deg``
#: the budgets (``None``: none). ``max_step_mm``, ``max_base_rotation_deg``: the
#: run's own M and N (``None``: none); ``reference_violations``: steps per episode
#: over the common reference M and N of its robot model
#: (:data:`rasec_opt.limits.REFERENCE_LIMITS`, the same for every row whatever
#: limits its preset ran under); ``robot``: ``planar`` or ``ur5``.
ROW_KEYS = (
    "problem", "solver", "trials", "iterations",
    "precision_mean", "precision_std", "recall_mean", "recall_std",
    "f1_mean", "f1_std", "f1_interior_mean",
    "travel_mm_mean", "travel_mm_std", "rotation_deg_mean", "rotation_deg_std",
    "violations", "violations_std", "violations_total",
    "worst_step_excess_mm", "worst_rotation_excess_deg",
    "step_ms_median", "fallbacks", "fallbacks_total", "episode_s_mean",
    "total_travel_mm", "total_base_rotation_deg", "budget_violations", "budget_violations_total",
    "travel_over_budget_mm", "rotation_over_budget_deg",
    "robot", "max_step_mm", "max_base_rotation_deg", "reference_violations", "reference_violations_total",
)
#: Row keys that are timings (machine-dependent, not compared across runs).
TIMING_KEYS = ("step_ms_median", "episode_s_mean")

Progress = Callable[[dict[str, Any]], None] | None


@dataclass
class BenchResult:
    """The rows (one per problem × preset), the per-episode summaries, the machine."""

    rows: list[dict[str, Any]]
    episodes: list[dict[str, Any]]
    machine: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    iterations: int | None = None
    #: problem name -> the file path (or Problem) it was loaded from, for the figures
    sources: dict[str, str | Problem] = field(default_factory=dict)
    #: the presets that ran, in order, and the map panel of each one's seed-0 episode on the
    #: first problem (what the map figure shows, handed back by the sweep)
    presets: list[Preset] = field(default_factory=list)
    maps: list[MapView] = field(default_factory=list)
    #: local worker processes the sweep ran in (1: this process or a Dask cluster); the figures use as many
    jobs: int = 1


# --------------------------------------------------------------------- tasks
_WORKER_BLAS = None  # the one-thread BLAS limit a worker process keeps for its life


def _single_thread_blas() -> None:
    """Limit BLAS (and OpenMP) to one thread in this worker process, once."""
    global _WORKER_BLAS
    if _WORKER_BLAS is None:
        _WORKER_BLAS = blas_threads(1, user_api=None)


def _worker_task(task: Task) -> dict[str, Any]:
    _single_thread_blas()
    return run_task(task)


def make_tasks(problems: Sequence[str | Problem], presets: Sequence[Preset], trials: int,
               iterations: int | None = None) -> list[Task]:
    """Problem-major, then preset, then seed; ``index`` is the position in this list. Seed 0
    of the first problem keeps its map (``keep_map``) for the map figure."""
    out: list[Task] = []
    for i, p in enumerate(problems):
        for pr in presets:
            for s in range(int(trials)):
                out.append(Task(p, pr, s, iterations, len(out), keep_map=i == 0 and s == 0))
    return out


# --------------------------------------------------------------- execution
def _run_serial(tasks, progress):
    out = []
    with blas_threads(1, user_api=None):
        for t in tasks:
            r = run_task(t)
            out.append(r)
            if progress:
                progress(r)
    return out


def _run_pool(tasks, jobs, progress, mp_context):
    import multiprocessing as mp

    out: list[dict[str, Any] | None] = [None] * len(tasks)
    ex = ProcessPoolExecutor(jobs, mp.get_context(mp_context), matplotlib_without_working_dir_rc)  # (initializer)
    # Ctrl-C is the parent's: workers start with SIGINT blocked (inherited), so one that comes while
    # they import prints no traceback; a Ctrl-C meanwhile is held until the unblock, not lost
    try:
        with held_interrupts():
            futs = {ex.submit(_worker_task, t): i for i, t in enumerate(tasks)}
        for fut in as_completed(futs):
            out[futs[fut]] = r = fut.result()
            if progress:
                progress(r)
    except BaseException:  # Ctrl-C or a failed task: stop the workers now, not after their episodes
        for proc in list((getattr(ex, "_processes", None) or {}).values()):
            proc.terminate()
        ex.shutdown(wait=True, cancel_futures=True)
        raise
    ex.shutdown(wait=True)
    return out


def _run_dask(tasks, dask, progress):
    try:
        from distributed import Client
        from distributed import as_completed as d_completed
    except ImportError as exc:  # pragma: no cover
        raise ImportError("--dask needs dask.distributed: pip install 'rasec-opt[dask]'") from exc
    own = not isinstance(dask, Client)
    try:
        client = Client(dask) if own else dask
    except (ValueError, TypeError, OSError) as exc:  # a malformed or unreachable address: dask's words only
        raise ValueError(f"--dask {shown(dask)}: cannot connect to a Dask scheduler there "
                         f"({' '.join(str(exc).split())}); expected an address such as tcp://host:8786") from None
    try:
        with blas_threads(1, user_api=None):  # in-process workers (LocalCluster(processes=False)) share our BLAS
            futs = client.map(_worker_task, tasks, pure=False)
            index = {f.key: i for i, f in enumerate(futs)}
            out: list[dict[str, Any] | None] = [None] * len(tasks)
            for fut in d_completed(futs):
                r = fut.result()
                out[index[fut.key]] = r
                if progress:
                    progress(r)
    finally:
        if own:
            client.close()
    return out


def resolve_problems(problems: Iterable[str | Path | Problem] | None) -> list[str | Problem]:
    """Problem names/paths → file paths (validated now, in this process); default: all of ``problems/``."""
    if not problems:
        refs: list[str | Problem] = [str(p) for p in problem_paths()]
    else:
        refs = [p if isinstance(p, Problem) else str(resolve_problem_path(p)) for p in problems]
    for r in refs:
        base = _load(r) if isinstance(r, str) else r
        if base.phantom is None:
            raise ProblemError(f"{base.source}: phantom: missing; the benchmark needs a phantom (the truth)")
    return refs


def run_tasks(tasks: Sequence[Task], jobs: int = 1, dask: Any = None, progress: Progress = None,
              mp_context: str = "spawn") -> tuple[list[dict[str, Any]], str]:
    """Run tasks serially, in ``jobs`` processes or on Dask; summaries in task order."""
    if dask is not None:
        return _run_dask(tasks, dask, progress), f"dask {dask if isinstance(dask, str) else type(dask).__name__}"
    jobs = min(int(jobs), max_jobs(len(tasks)))  # -j 10000: no more workers than cores x 4 or episodes
    if jobs > 1:
        return _run_pool(tasks, jobs, progress, mp_context), f"{jobs} processes ({mp_context})"
    return _run_serial(tasks, progress), "1 process"


class EpisodeBatch:
    """Collects (problem, solver, options, overrides) cells, runs all their seeded
    episodes in one sweep (``jobs`` processes), then hands back summaries by key.
    A cell runs seeds 0..``trials``−1 (the batch's, or its own); ``curves=False``
    records F1 only after the last probe (the same episodes, cheaper); ``changes``
    are keys of :meth:`~rasec_opt.problem.Problem.with_overrides` a preset cannot
    set (the phantom's ``noise_std``, the GP's ``model_noise_std``), applied to the
    problem first."""

    def __init__(self, trials: int):
        self.trials = int(trials)
        self.cells: dict[tuple, Preset] = {}
        self.changes: dict[tuple, dict[str, Any]] = {}

    def add(self, problem: str, solver: str, options: dict | None = None, *, trials: int | None = None,
            curves: bool = True, changes: dict[str, Any] | None = None, **overrides: Any) -> tuple:
        key = (problem, solver, tuple(sorted((options or {}).items())), tuple(sorted(overrides.items())),
               int(trials or self.trials), bool(curves))
        if changes:
            key = key + (tuple(sorted(changes.items())),)
        if key not in self.cells:
            self.cells[key] = Preset(name=solver, solver=solver, options=dict(options or {}),
                                     problem=dict(overrides), source="<reproduce>")
            self.changes[key] = dict(changes or {})
        return key

    def run(self, jobs: int = 1, progress: Progress = None) -> dict[tuple, list[dict]]:
        check_sweep(sum(k[4] for k in self.cells), max((_load(str(resolve_problem_path(k[0]))).n_probes
                                                        for k in self.cells), default=1), "--trials")
        tasks: list[Task] = []
        owner: list[tuple] = []
        for key, preset in self.cells.items():
            path: str | Problem = str(resolve_problem_path(key[0]))
            if self.changes.get(key):
                path = load_problem(path).with_overrides(**self.changes[key])
            for seed in range(key[4]):
                tasks.append(Task(path, preset, seed, None, len(tasks), key[5]))
                owner.append(key)
        eps, _ = run_tasks(tasks, jobs=jobs, progress=progress)
        out: dict[tuple, list[dict]] = {k: [] for k in self.cells}
        for key, ep in zip(owner, eps):
            out[key].append(ep)
        return out


def run_bench(
    problems: Iterable[str | Path | Problem] | None = None,
    presets: Sequence[Preset | str] | None = None,
    trials: int = 10,
    iterations: int | None = None,
    jobs: int = 1,
    dask: Any = None,
    progress: Progress = None,
    mp_context: str = "spawn",
) -> BenchResult:
    """Run every (problem, preset, seed) episode and aggregate.

    Parameters
    ----------
    problems : names, paths or Problems; default every file in ``problems/``.
    presets : Presets or preset names; default every non-slow preset in ``solvers/``.
    trials : seeds 0..trials−1, paired across presets.
    iterations : probes per episode (default: each problem's ``n_probes``).
    jobs : local worker processes (1: in this process).
    dask : a scheduler address or a ``distributed.Client``; overrides ``jobs``.
    progress : called with each episode summary as it finishes.
    """
    if trials < 1:
        raise ValueError(f"trials: expected a positive integer, got {trials}")
    if presets is None:
        pre = load_presets()
    else:
        names = [p for p in presets if isinstance(p, str)]
        loaded = iter(load_presets(names)) if names else iter(())
        pre = [next(loaded) if isinstance(p, str) else p for p in presets]
    refs = resolve_problems(problems)
    bases = [_load(r) if isinstance(r, str) else r for r in refs]
    _one_per_name([(b.name, b.source) for b in bases], "problem", ProblemError)
    _one_per_name([(p.name, p.source) for p in pre], "preset", PresetError)
    check_sweep(len(refs) * len(pre) * int(trials), iterations or max(b.n_probes for b in bases), "--trials x --iterations")
    for base in bases:  # a preset that cannot apply to a problem, or a run too large, fails now, not in a worker
        for p in pre:
            q = p.apply(base)
            check_problem_run(q, solver_class(p.solver), p.options, iterations or q.n_probes,
                              model_grid_cost(q.robot_config.model), where=f"{q.source}: preset {p.name}")
    tasks = make_tasks(refs, pre, trials, iterations)
    t0 = time.perf_counter()
    eps, mode = run_tasks(tasks, jobs, dask, progress, mp_context)
    seconds = time.perf_counter() - t0
    maps = [m for m in (e.pop("map_view", None) for e in eps) if m is not None]
    machine = machine_info()
    machine.update({"execution": mode, "seconds": seconds, "episodes": len(tasks)})
    sources = {(_load(r) if isinstance(r, str) else r).name: r for r in refs}
    workers = 1 if dask is not None else max(1, min(int(jobs), max_jobs(len(tasks))))
    return BenchResult(rows=aggregate(eps), episodes=eps, machine=machine, seconds=seconds,
                       iterations=iterations, sources=sources, presets=list(pre), maps=maps, jobs=workers)


def _one_per_name(named: Sequence[tuple[str, str]], what: str, error: type[Exception]) -> None:
    """Rows are keyed by name: two problems (or presets) of one name would be merged into one row,
    their episodes counted as trials of one, and one given twice would count each trial twice."""
    seen: dict[str, str] = {}
    for name, source in named:
        if name in seen:
            again = "is given twice" if source == seen[name] else f"has the name of {seen[name]}"
            raise error(f"{source}: {what} {shown(name)} {again}; expected one {what} per name (its rows would "
                        "merge with the other's, as trials of one)")
        seen[name] = source


# ------------------------------------------------------------- aggregation
def aggregate(episodes: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (problem, solver) in first-seen order: mean ± std over trials."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for e in episodes:
        groups.setdefault((e["problem"], e["solver"]), []).append(e)
    rows = []
    for (prob, solver), eps in groups.items():
        eps = sorted(eps, key=lambda e: e["seed"])
        row: dict[str, Any] = {"problem": prob, "solver": solver, "trials": len(eps),
                               "iterations": int(np.max([e["iterations"] for e in eps]))}
        for k in ("precision", "recall", "f1", "travel_mm", "rotation_deg", "violations"):
            m, s = mean_std([e[k] for e in eps])
            row[f"{k}_mean"], row[f"{k}_std"] = m, s
        row["f1_interior_mean"] = float(np.mean([e["f1_interior"] for e in eps]))
        row["violations"] = row.pop("violations_mean")
        row["violations_total"] = int(sum(e["violations"] for e in eps))
        row["worst_step_excess_mm"] = float(max(e["worst_step_excess_mm"] for e in eps))
        row["worst_rotation_excess_deg"] = float(max(e["worst_rotation_excess_deg"] for e in eps))
        ms = np.concatenate([np.asarray(e["step_ms"], dtype=float) for e in eps])
        ms = ms[np.isfinite(ms)]
        row["step_ms_median"] = float(np.median(ms)) if len(ms) else math.nan
        row["fallbacks_total"] = int(sum(e["fallbacks"] for e in eps))
        row["fallbacks"] = row["fallbacks_total"] / len(eps)
        row["episode_s_mean"] = float(np.mean([e["episode_s"] for e in eps]))
        for k in ("total_travel_mm", "total_base_rotation_deg", "robot", "max_step_mm", "max_base_rotation_deg"):
            row[k] = eps[0].get(k)
        rv = [e.get("reference_violations", 0) for e in eps]
        row["reference_violations_total"] = int(sum(rv))
        row["reference_violations"] = row["reference_violations_total"] / len(eps)
        bv = [e.get("budget_violations", 0) for e in eps]
        row["budget_violations_total"] = int(sum(bv))
        row["budget_violations"] = row["budget_violations_total"] / len(eps)
        for k in ("travel_over_budget_mm", "rotation_over_budget_deg"):
            row[k] = float(max(e.get(k, 0.0) for e in eps))
        rows.append({k: row[k] for k in ROW_KEYS})
    return rows


def write_outputs(result: BenchResult, out_dir: str | Path, figures: bool = True,
                  map_problem: str | Problem | None = None, map_seed: int = 0,
                  presets: Sequence[Preset] | None = None) -> list[Path]:
    """results.json (a list of rows), results.csv, results.md, machine.json,
    episodes.json and the figures (PNG + SVG) into ``out_dir``, replaced together:
    an interrupted or failed write leaves the previous run's set (:mod:`rasec_opt.outputs`)."""
    def write(out: Path) -> list[Path]:
        csv_text = io.StringIO(newline="")
        w = csv.DictWriter(csv_text, fieldnames=list(ROW_KEYS))
        w.writeheader()
        w.writerows(result.rows)
        texts = {"results.json": json_text(result.rows, indent=1), "results.csv": csv_text.getvalue(),
                 "results.md": format_markdown(result.rows, result.machine),
                 "machine.json": json_text(result.machine, indent=1), "episodes.json": json_text(result.episodes)}
        for name, text in texts.items():
            (out / name).write_text(text, newline="")
        written = [out / name for name in texts]
        if figures:
            written += write_figures(result, out, map_problem=map_problem, map_seed=map_seed, presets=presets)
        return written
    return replace_together(out_dir, write, owns=is_output_name)


def write_figures(result: BenchResult, out: Path, map_problem=None, map_seed: int = 0,
                  presets: Sequence[Preset] | None = None) -> list[Path]:
    """The bench figures (:func:`rasec_opt.plots.bench_figures`), drawn in as many processes
    as the sweep ran in. The map figure shows seed ``map_seed`` of one problem (default: the
    first) for every preset: the sweep's own episodes when it ran them (the first problem,
    seed 0, the same presets), else those episodes run again here (same seed, same result)."""
    from . import plots

    maps: list | None = None
    probs = list(dict.fromkeys(e["problem"] for e in result.episodes))
    if presets and probs:
        if map_problem is None and map_seed == 0 and list(presets) == result.presets and result.maps:
            maps = result.maps
        else:
            ref = map_problem
            if ref is None:
                ref = result.sources.get(probs[0]) or next(
                    (str(p) for p in problem_paths() if _load(str(p)).name == probs[0]), probs[0])
            maps = map_results(ref, presets, seed=map_seed, iterations=result.iterations)
    return plots.bench_figures(result.episodes, result.rows, Path(out), maps=maps, jobs=result.jobs)


def map_results(problem: str | Path | Problem, presets: Sequence[Preset], seed: int = 0,
                iterations: int | None = None) -> list:
    """One full :class:`~rasec_opt.episode.EpisodeResult` per preset (same problem and
    seed as in the sweep), for the map figure."""
    from .episode import run_episode

    ref = problem if isinstance(problem, Problem) else str(resolve_problem_path(problem))
    out = []
    with blas_threads(1, user_api=None):
        for pr in presets:
            p = task_problem(Task(ref, pr, seed, iterations))
            r = run_episode(p, pr.solver, seed=seed, n_probes=iterations, solver_options=pr.options)
            r.solver = pr.name
            out.append(r)
    return out
