"""Resource bounds: what a run may allocate or compute, estimated before any of it is paid.

A problem file, a preset, a flag or a readings file can ask for a run that
would take gigabytes or hours: a fine grid under a solver that keeps a table
per grid point, a long horizon, millions of trials. Every such size is
checked when it is loaded, against an estimate of what the run would need
(bytes, seconds on the reference machine), not only against a count, and
refused in one line that says what to change.

Each solver and robot model declares what it needs per grid point
(:class:`GridCost`: bytes held, and microseconds of work per step; the robot's
is paid once, for its tables). The estimates were measured on the reference
machine (2 cores, x86-64; ``benchmarks/bench_bounds.py`` re-measures them),
are rounded up, and are for refusing runs that are far too large, not for
predicting a run's time. The caps themselves are :data:`MAX_RUN_BYTES` and
:data:`MAX_STEP_SECONDS`; docs/guarantees.md lists every cap and what it guards.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

__all__ = ["MAX_CONFIG_BYTES", "MAX_EPISODES", "MAX_PHANTOM_TESTS", "MAX_PROBE_RECORDS", "MAX_REGIONS", "MAX_RUN_BYTES", "MAX_STEP_SECONDS", "BoundError", "GridCost",
           "RunCost", "check_phantom", "check_problem_run", "check_run", "check_sweep", "gp_cost", "max_jobs"]

#: most memory a run is estimated to need (one process: the GP, the solver's and the robot's tables)
MAX_RUN_BYTES = 3 * 2**30
#: most time one step (the first, with the robot's tables) is estimated to take on the reference machine
MAX_STEP_SECONDS = 60.0
#: largest problem file or preset read (TOML parsing takes ~2 us a byte; 1000 regions are ~70 kB)
MAX_CONFIG_BYTES = 2_000_000
#: most regions drawn in one phantom (each is tested against every grid point)
MAX_REGIONS = 1000
#: most (grid point, region vertex) tests of a phantom's truth on the grid: ~0.65 us each over a
#: run (3 calls of the grid; 1000 rectangles on 2601 points: 6.7 s, measured), so ~30 s at the cap
MAX_PHANTOM_TESTS = 50_000_000
#: most episodes of one ``bench`` or study sweep (its task list and summaries are held in memory)
MAX_EPISODES = 200_000
#: most probes of all episodes of one sweep together (each probe's record is kept: ~0.3 kB)
MAX_PROBE_RECORDS = 5_000_000


class BoundError(ValueError):
    """A run (or a file) that would need more than a stated cap; the message says what to change."""


@dataclass(frozen=True)
class GridCost:
    """What a solver or robot needs per grid point: ``bytes_per_point`` held for the episode,
    ``us_per_point`` microseconds of work per step (a robot's: once, building its tables),
    measured on the reference machine and rounded up."""

    bytes_per_point: float
    us_per_point: float

    def __add__(self, other: GridCost) -> GridCost:
        return GridCost(self.bytes_per_point + other.bytes_per_point, self.us_per_point + other.us_per_point)


@dataclass(frozen=True)
class RunCost:
    """An estimate of one run: ``bytes`` held at its largest, ``step_s`` seconds of its first step."""

    bytes: float
    step_s: float
    parts: str  # what the estimate is made of, for the error line


def gp_cost(n_points: int, n_probes: int) -> GridCost:
    """The grid GP's own per-point cost at ``n_probes`` probes: its rows V (n x N float64,
    grown by doubling, old and new held while it grows) and a few grid arrays; an update reads V once."""
    capacity = max(64, 1 << max(0, int(n_probes) - 1).bit_length())
    return GridCost(bytes_per_point=8.0 * (1.5 * capacity + 16), us_per_point=0.002 * n_probes + 1.0)


def check_run(n_points: int, n_probes: int, solver: tuple[str, GridCost], robot: tuple[str, GridCost],
              where: str) -> RunCost:
    """The estimate of a run of ``n_probes`` probes on ``n_points`` grid points; :class:`BoundError`
    (``where`` first) when it is over :data:`MAX_RUN_BYTES` or :data:`MAX_STEP_SECONDS`."""
    (s_name, s_cost), (r_name, r_cost) = solver, robot
    gp = gp_cost(n_points, n_probes)
    total = gp + s_cost + r_cost
    cost = RunCost(bytes=n_points * total.bytes_per_point, step_s=n_points * total.us_per_point * 1e-6,
                   parts=(f"{n_points} grid points x ({gp.bytes_per_point:.0f} B for the map at {n_probes} probes "
                          f"+ {s_cost.bytes_per_point:.0f} B for {s_name} + {r_cost.bytes_per_point:.0f} B for "
                          f"the {r_name} robot)"))
    advice = "a coarser spacing_mm, a smaller patch, fewer probes or another solver"
    if not cost.bytes <= MAX_RUN_BYTES:
        raise BoundError(f"{where}: the run would need about {cost.bytes / 2**30:.1f} GiB ({cost.parts}); "
                         f"expected at most {MAX_RUN_BYTES / 2**30:g} GiB: {advice}")
    if not cost.step_s <= MAX_STEP_SECONDS:
        raise BoundError(f"{where}: a step would take about {cost.step_s:.0f} s ({n_points} grid points x "
                         f"{total.us_per_point:.0f} us for the map, {s_name} and the {r_name} robot); expected at "
                         f"most {MAX_STEP_SECONDS:g} s: {advice}")
    return cost


def check_problem_run(problem: Any, solver_cls: Any, options: dict[str, Any], n_probes: int,
                      robot_cost: GridCost, where: str | None = None,
                      error: type[Exception] = BoundError) -> RunCost:
    """:func:`check_run` for a :class:`~rasec_opt.problem.Problem`, a solver class with its options
    (``solver_cls.grid_cost_for``) and the robot model's cost
    (:func:`rasec_opt.robots.model_grid_cost`), before the robot's tables or the GP are built;
    over a cap, ``error`` (e.g. the planner's own error class) is raised with the message."""
    ws = problem.workspace
    s_cost = solver_cls.grid_cost_for(ws, problem.constraints, options)
    try:
        return check_run(len(ws.grid), max(1, int(n_probes)), (solver_cls.name, s_cost),
                         (problem.robot_config.model, robot_cost), where or problem.source)
    except BoundError as exc:
        if error is BoundError:
            raise
        raise error(str(exc)) from None


def check_phantom(n_points: int, regions: Any, where: str, error: type[Exception] = BoundError) -> None:
    """A drawn phantom's regions: at most :data:`MAX_REGIONS`, and at most :data:`MAX_PHANTOM_TESTS`
    (grid point, vertex) tests to paint its truth on the grid; ``error`` raised otherwise."""
    if len(regions) > MAX_REGIONS:
        raise error(f"{where}.regions: {len(regions)} regions; expected at most {MAX_REGIONS}")
    vertices = sum(len(r.vertices()) for r in regions)
    if n_points * vertices > MAX_PHANTOM_TESTS:
        raise error(f"{where}.regions: {len(regions)} regions of {vertices} vertices in all on {n_points} grid "
                         f"points: {n_points * vertices:.3g} point tests; expected at most {MAX_PHANTOM_TESTS:g} "
                         "(fewer or simpler regions, or a coarser spacing_mm)")


def max_jobs(episodes: int) -> int:
    """The most worker processes worth starting: 4 per core, and no more than the episodes."""
    return max(1, min(int(episodes), 4 * (os.cpu_count() or 1)))


def check_sweep(episodes: int, probes_each: int, where: str) -> None:
    """A sweep of ``episodes`` episodes of at most ``probes_each`` probes: within
    :data:`MAX_EPISODES` and :data:`MAX_PROBE_RECORDS`, checked before its task list is built."""
    if episodes > MAX_EPISODES:
        raise BoundError(f"{where}: {episodes:g} episodes; expected at most {MAX_EPISODES:g} in one run "
                         "(fewer trials, presets or problems)")
    if episodes * probes_each > MAX_PROBE_RECORDS:
        raise BoundError(f"{where}: {episodes:g} episodes x {probes_each} probes = {episodes * probes_each:g} probe "
                         f"records; expected at most {MAX_PROBE_RECORDS:g} (about "
                         f"{math.ceil(MAX_PROBE_RECORDS * 300 / 2**30)} GiB of summaries): fewer trials or iterations")
