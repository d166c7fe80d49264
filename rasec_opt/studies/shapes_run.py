"""The "any shape" study run in stages over a cell cache, with its cost estimated first.

Stage 1 runs RASEC on every family (cheap; its mean consumption sets the budgets),
stage 2 every constrained solver under those budgets and, in the same sweep, every
solver of the freedom check with no limits. Every finished episode is kept in a
:class:`~.cells.CellCache`, so a stopped run resumes where it stopped and a finished
one is printed again at no cost. The estimate counts the episodes still to run per
solver and condition and multiplies them by the measured seconds an episode of that
solver and condition took (from the cache; where none is there yet, a *pilot* runs
one episode of each on one fixed problem first, and those episodes stay in the
cache as part of the run).
"""

from __future__ import annotations

import math
import resource
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..bench import EpisodeBatch
from .cells import CellCache, episode_seconds, missing, run_cells
from .code_digest import solver_digest_now
from .shapes import SHAPE_FAMILIES, SHAPE_SOLVERS, shapes_followup, shapes_plan, shapes_rows

__all__ = ["ShapesRun", "estimate_text", "run_shapes", "shapes_estimate", "shapes_pilot"]

Log = Callable[[str], None]


@dataclass(frozen=True)
class ShapesRun:
    """What a run of the study covers. ``trials``: seeds on fixed problems (random families:
    5 × as many layouts); ``free_solvers`` / ``noise_solvers``: the freedom check's and the
    noise variant's solvers (None: every one of ``solvers``); ``free_trials``: the freedom check's
    trials, for all or as (solver, trials) pairs (None: ``trials``); ``jobs``: worker processes."""

    trials: int = 10
    solvers: tuple[str, ...] = SHAPE_SOLVERS
    free_solvers: tuple[str, ...] | None = None
    noise_solvers: tuple[str, ...] | None = None
    families: tuple[tuple[str, str, bool], ...] = field(default=SHAPE_FAMILIES)
    jobs: int = 1
    free_trials: int | tuple[tuple[str, int], ...] | None = None


def _stage1(run: ShapesRun, families=None) -> tuple[EpisodeBatch, list]:
    b = EpisodeBatch(run.trials)
    noise = run.noise_solvers is None or bool(set(run.noise_solvers) & set(run.solvers))
    return b, shapes_plan(b, families or run.families, run.solvers, noise=noise, free_solvers=run.free_solvers,
                          free_trials=dict(run.free_trials) if isinstance(run.free_trials, tuple) else run.free_trials)


def _subset(b: EpisodeBatch, keys) -> EpisodeBatch:
    out = EpisodeBatch(b.trials)
    for k in keys:
        out.cells[k], out.changes[k] = b.cells[k], b.changes[k]
    return out


def _stage2(run: ShapesRun, plan: list, res: dict, extra: EpisodeBatch | None = None) -> tuple[EpisodeBatch, list]:
    later = extra or EpisodeBatch(run.trials)
    return later, shapes_followup(plan, res, later, run.solvers, noise_solvers=run.noise_solvers)


def _complete_rasec(plan, cache: CellCache | None) -> dict[tuple, list[dict]]:
    """The RASEC cells whose every seed is in the cache, with their episodes in seed order."""
    out = {}
    for *_, solver, cond, key in plan:
        if cond == "rasec" and cache is not None:
            have = cache.load(key)
            if all(s in have for s in range(key[4])):
                out[key] = [have[s] for s in range(key[4])]
    return out


def shapes_estimate(run: ShapesRun, cache: CellCache | None) -> list[dict[str, Any]]:
    """Per (solver, condition, robot; the noise variant counted with the clean ``limits``): episodes
    still to run, measured seconds per episode (on that robot, else on any) and on how many episodes,
    CPU seconds (NaN where nothing is measured yet). Stage-2 cells of a family whose RASEC cell is not
    complete are counted whole (their budgets, and so their cells, are not known yet)."""
    b, plan = _stage1(run)
    todo = missing(b, cache)
    count: Counter = Counter()
    spent: dict[tuple, list[dict]] = {}

    def add(solver, cond, robot, key, n):
        count[(solver, cond, robot)] += n
        spent.setdefault((solver, cond, robot), []).extend((cache.load(key) if cache else {}).values())

    for _, robot, _, solver, cond, key in plan:
        add(solver, cond, robot, key, len(todo[key]))
    done = _complete_rasec(plan, cache)
    noisy = run.solvers if run.noise_solvers is None else [s for s in run.solvers if s in run.noise_solvers]
    for item in plan:
        _, robot, variant, _, cond, key = item
        if cond != "rasec":
            continue
        if key in done:
            later, plan2 = _stage2(run, [item], done)
            left = missing(later, cache)
            for _, _, _, s, c, k in plan2[1:]:
                add(s, c, robot, k, len(left[k]))
        else:
            for s in run.solvers if variant == "clean" else noisy:
                count[(s, "limits", robot)] += key[4]
    rows = []
    for (solver, cond, robot), n in count.items():
        own = spent.get((solver, cond, robot), [])
        eps = own or [e for (s, c, _), v in spent.items() if (s, c) == (solver, cond) for e in v]
        sec = episode_seconds(eps)
        rows.append({"solver": solver, "condition": cond, "robot": robot, "episodes": n, "s_per_episode": sec,
                     "measured_on": len(eps), "on_this_robot": bool(own), "cpu_s": n * sec})
    return rows


def estimate_text(rows: list[dict[str, Any]], jobs: int) -> list[str]:
    """The estimate as Markdown, with the total CPU and the wall time at ``jobs`` workers."""
    lines = ["| solver | condition | robot | episodes to run | s / episode (measured on) | CPU s |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        where = "" if r["on_this_robot"] or not r["measured_on"] else ", another robot"
        lines.append(f"| {r['solver']} | {r['condition']} | {r['robot']} | {r['episodes']} | {r['s_per_episode']:.2f} "
                     f"({r['measured_on']}{where}) | {r['cpu_s']:.0f} |")
    unknown = [f"{r['solver']} {r['condition']}" for r in rows if r["episodes"] and math.isnan(r["s_per_episode"])]
    n = sum(r["episodes"] for r in rows)
    known = sum(r["cpu_s"] for r in rows if not math.isnan(r["cpu_s"]))
    lines += ["", f"Estimate: {n} episodes, {known:.0f} s of CPU, about {known / max(jobs, 1) / 60:.0f} min wall at "
              f"-j {jobs} (seconds per episode as measured so far, on this machine at its load)"
              + (f"; not measured yet: {', '.join(unknown)}" if unknown else "") + "."]
    return lines


def shapes_pilot(run: ShapesRun, cache: CellCache, log: Log = print) -> None:
    """On each robot with a (solver, condition) not measured on it yet: one episode of each on one
    fixed problem (two rings when the run has them), RASEC's whole cell first for the budgets; all
    kept in the cache as part of the run."""
    est = shapes_estimate(run, cache)
    for robot in dict.fromkeys(f[1] for f in run.families):
        if not any(r["episodes"] and not r["on_this_robot"] for r in est if r["robot"] == robot):
            continue
        mine = [f for f in run.families if f[1] == robot]
        fixed = [f for f in mine if not f[2]] or mine
        fam = next((f for f in fixed if f[0] == "paper_two_rings"), fixed[0])
        log(f"pilot: one episode of each solver and condition on {fam[0]} ({robot}) to measure their cost")
        b, plan = _stage1(run, (fam,))
        rasec = [k for *_, c, k in plan if c == "rasec"]
        res = run_cells(_subset(b, [rasec[0]]), cache, run.jobs)
        later, _ = _stage2(run, [p for p in plan if p[-1] == rasec[0]], res,
                           _subset(b, [k for *_, c, k in plan if c == "free"]))
        run_cells(later, cache, run.jobs, seeds=dict.fromkeys(later.cells, 1))


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


class _Progress:
    """Counts the episodes a sweep finishes and logs every twentieth of them."""

    def __init__(self, total: int, log: Log, t0: float):
        self.n, self.total, self.log, self.t0 = 0, total, log, t0

    def __call__(self, _ep: dict) -> None:
        self.n += 1
        if self.n % max(1, self.total // 20) == 0 or self.n == self.total:
            self.log(f"  {self.n}/{self.total} episodes, {time.time() - self.t0:.0f} s")


def _common_seeds(plan: list, res: dict) -> tuple[list, dict]:
    """A partial run's cells with episodes, each family's cut to the seeds every one of them has
    (RASEC's too), so that every comparison is paired on the same seeds."""
    plan = [p for p in plan if res.get(p[-1])]
    out = {}
    for fam in dict.fromkeys(p[:2] for p in plan):
        keys = [p[-1] for p in plan if p[:2] == fam]
        common = set.intersection(*({e["seed"] for e in res[k]} for k in keys))
        out.update({k: [e for e in res[k] if e["seed"] in common] for k in keys})
    return [p for p in plan if out[p[-1]]], out


def _changed(run: ShapesRun, cache: CellCache | None) -> list[str]:
    """The solvers whose code differs now from the code the cache keys this run's episodes by."""
    if cache is None or isinstance(cache.digest, str):
        return []
    return [s for s in ("rasec", *run.solvers) if cache.digest(s) != solver_digest_now(s)]


def run_shapes(run: ShapesRun, cache: CellCache | None, log: Log = print,
               stop_after_s: float | None = None, partial: bool = False) -> tuple[list[dict[str, Any]] | None, dict]:
    """Run (or read back) every cell; the study's rows and ``{"wall_s", "cpu_s", "episodes_run",
    "episodes_reused", "episodes_left"}`` of this call (CPU: this process and its finished workers), with
    ``episode_s_sum``, the seconds every episode of the study took, this call's or earlier.

    ``stop_after_s``: stop after this many seconds (the running episodes are lost, every finished
    one is in the cache); the rows are then None and ``episodes_left`` says how many are still to
    run (stage-2 cells not known yet counted as none). The rows are None too when the code of a
    solver changed during the run (``code_changed`` names them). ``partial``: with episodes left,
    the rows of what is finished once RASEC's cells, which set the budgets, are complete: each
    family's cells cut to the seeds all of them have (RASEC's too; cells with none left out)."""
    t0, c0 = time.time(), _cpu()
    deadline = None if stop_after_s is None else t0 + stop_after_s
    b, plan = _stage1(run)
    rasec = [k for *_, c, k in plan if c == "rasec"]
    first = _subset(b, rasec)
    n1 = sum(len(v) for v in missing(first, cache).values())
    log(f"stage 1: RASEC on {len(rasec)} cells, {n1} episodes to run")
    p1 = p2 = _Progress(n1, log, t0)
    res = run_cells(first, cache, run.jobs, progress=p1, deadline=deadline)
    left = sum(k[4] - len(v) for k, v in res.items())
    plan2: list = []
    if not left:
        later, plan2 = _stage2(run, plan, res, _subset(b, [k for *_, c, k in plan if c == "free"]))
        n2 = sum(len(v) for v in missing(later, cache).values())
        log(f"stage 2: {len(later.cells)} cells (limits at RASEC's budgets, and free), {n2} episodes to run")
        p2 = _Progress(n2, log, t0)
        res.update(run_cells(later, cache, run.jobs, progress=p2, deadline=deadline))
        left = sum(k[4] - len(v) for k, v in res.items())
    changed = _changed(run, cache)
    total = sum(len(v) for v in res.values())
    ran = p1.n + (p2.n if p2 is not p1 else 0)
    info = {"wall_s": time.time() - t0, "cpu_s": _cpu() - c0, "episodes_run": ran, "episodes_reused": total - ran,
            "episodes_left": left, "code_changed": changed,
            "episode_s_sum": sum(float(e.get("episode_s") or 0.0) for v in res.values() for e in v)}
    if changed:
        log(f"the code of {', '.join(changed)} changed during the run: no table is made from episodes of two "
            "versions (they are kept under the digest of the code at the start); run again, from a checkout that "
            "does not change meanwhile")
        return None, info
    if left:
        log(f"stopped after {info['wall_s']:.0f} s: {left} episodes left (the same command resumes)")
        if not (partial and plan2):
            return None, info
        return shapes_rows(*_common_seeds(plan2, res)), info
    return shapes_rows(plan2, res), info
