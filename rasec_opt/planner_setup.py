"""A planner's construction: its arguments validated into settings, then assembled.

``Planner(problem, solver, seed, preset=, sensor=, limits=, session=,
solver_options=, **options)`` groups what travels together: the readings
model in a :class:`~rasec_opt.sensor.Sensor`, the budgets in ``limits``
(a :class:`~rasec_opt.limits.Limits` or a dict of its keys), and how the
session starts, runs and is kept in :class:`SessionOptions`.
:func:`settings_of` turns them into :class:`Settings`, every value checked
(one-line :class:`PlannerError` naming the argument); the planner is then
assembled from them alone.

The keywords of earlier versions (``state_path``, ``overwrite``,
``start_mm``, ``first_probe_at_start``, ``state_fsync``, ``blas_threads``,
``soft_when``, ``outliers``, ``total_travel_mm``, ``total_base_rotation_deg``)
still work for this version, with a :class:`FutureWarning` that names the new
spelling.
"""

from __future__ import annotations

import math
import numbers
import os
import warnings
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .bounds import check_problem_run
from .inert import shown
from .limits import LIMIT_KEYS, Limits
from .planner_map import check_point
from .presets import Preset, load_preset
from .problem import SOFT_WHEN, Problem, ProblemError, load_problem, problem_from_dict
from .robots import model_grid_cost
from .screen import OUTLIER_MODES, Screen
from .sensor import Sensor
from .session import MAX_SEED, PlannerError
from .solvers import Solver, make_solver

__all__ = ["LEGACY_KEYWORDS", "PlannerArgs", "SessionOptions", "Settings", "build_solver", "coerce_problem",
           "settings_of"]


@dataclass(frozen=True)
class SessionOptions:
    """How a planner session starts, runs and is kept.

    ``state_path``: keep the state in this JSON file (written at construction and before every
    ``tell`` takes effect, atomically; locked while the planner lives); ``overwrite``: allow it to
    name an existing session and replace it; ``start_mm``: where the probe is before the first
    step ((x, y) mm or ``"random"``; None: the problem's); ``first_probe_at_start``: the first
    ``ask`` proposes the start itself; ``state_fsync``: fsync every write (survives a crash of the
    machine, at a few ms per tell); ``blas_threads``: BLAS threads inside ask/tell (None: leave
    BLAS alone; same results either way).
    """

    state_path: str | Path | None = None
    overwrite: bool = False
    start_mm: Any = None
    first_probe_at_start: bool = True
    state_fsync: bool = True
    blas_threads: int | None = 1


_SESSION_KEYS = ("state_path", "overwrite", "start_mm", "first_probe_at_start", "state_fsync", "blas_threads")
_SENSOR_KEYS = ("soft_when", "outliers")
_BUDGET_KEYS = ("total_travel_mm", "total_base_rotation_deg")
#: keywords of earlier versions -> the argument that holds them now
LEGACY_KEYWORDS = {**{k: "session" for k in _SESSION_KEYS}, **{k: "sensor" for k in _SENSOR_KEYS},
                   **{k: "limits" for k in _BUDGET_KEYS}}


@dataclass
class PlannerArgs:
    """The planner's arguments as given (see :class:`~rasec_opt.planner.Planner`)."""

    problem: Any
    solver: Any = None
    seed: Any = 0
    preset: Any = None
    sensor: Any = None
    limits: Any = None
    session: Any = None
    solver_options: Any = None
    options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Settings:
    """Validated settings a planner is assembled from (see :func:`settings_of`)."""

    problem: Problem
    preset: str | None
    solver: Solver
    solver_name: str
    seed: int
    sensor: Sensor
    session: SessionOptions
    start: np.ndarray
    rng: np.random.Generator


def coerce_problem(problem: Problem | str | Path | dict) -> Problem:
    """A problem given as a Problem, a name or path of a problem file, or a workspace dict."""
    if isinstance(problem, Problem):
        return problem
    if isinstance(problem, dict):
        return problem_from_dict(problem, source="<workspace>")
    if isinstance(problem, (str, Path)):
        return load_problem(problem)
    raise PlannerError(
        f"problem: expected a Problem, a problem name or path, or a workspace dict, got {type(problem).__name__}"
    )


def build_solver(solver: str | Solver, preset_options: dict[str, Any], solver_options: dict[str, Any] | None,
                 options: dict[str, Any], problem: Problem | None = None) -> tuple[Solver, str]:
    """The planner's solver and its name: a registered name with its options (the preset's, then
    ``solver_options``, then the keyword shorthand; a name given twice is an error), or an instance.
    With ``problem``, a run of its ``n_probes`` is checked against the resource bounds
    (:mod:`rasec_opt.bounds`) before the robot's tables or the GP are built."""
    built = _build_solver(solver, preset_options, solver_options, options)
    if problem is not None:
        check_problem_run(problem, type(built[0]), built[0].options(), problem.n_probes,
                          model_grid_cost(problem.robot_config.model), error=PlannerError)
    return built


def _build_solver(solver: str | Solver, preset_options: dict[str, Any], solver_options: dict[str, Any] | None,
                  options: dict[str, Any]) -> tuple[Solver, str]:
    if solver_options is not None and not isinstance(solver_options, dict):
        raise PlannerError(f"solver_options: expected a dict of solver options, got {shown(solver_options)}")
    odd = [k for k in solver_options or {} if not isinstance(k, str)]
    if odd:
        raise PlannerError(f"solver_options: key {shown(odd[0])}: expected option names (str)")
    both = sorted(set(solver_options or {}) & set(options))
    if both:
        raise PlannerError(f"{both[0]}: given both in solver_options and as a keyword; give it once")
    opts = {**preset_options, **(solver_options or {}), **options}
    if isinstance(solver, str):
        return make_solver(solver, **opts), solver
    if isinstance(solver, Solver):
        if opts:
            raise PlannerError("solver_options: pass options to the solver instance, not to Planner")
        return solver, solver.name
    raise PlannerError(f"solver: expected a solver name or a Solver, got {type(solver).__name__}")


def _take_legacy(a: PlannerArgs) -> None:
    """Move the keywords of earlier versions out of ``a.options`` into their groups, with a FutureWarning."""
    old = {k: a.options.pop(k) for k in list(a.options) if k in LEGACY_KEYWORDS}
    if not old:
        return
    hint = {"session": "session=SessionOptions(...)", "sensor": "sensor=Sensor(...)", "limits": "limits={...}"}
    names = sorted(old)
    warnings.warn(f"Planner({', '.join(f'{k}=' for k in names)}): keyword deprecated; pass "
                  + ", ".join(sorted({hint[LEGACY_KEYWORDS[k]] for k in names})) + " instead",
                  FutureWarning, stacklevel=4)
    for group, keys in (("session", _SESSION_KEYS), ("sensor", _SENSOR_KEYS), ("limits", _BUDGET_KEYS)):
        given = {k: old[k] for k in keys if k in old}
        if given and getattr(a, group) is not None:
            raise PlannerError(f"{', '.join(given)}: given with {group}=; give it in {group} only")
        if given and group == "session":
            a.session = SessionOptions(**given)
        elif given:
            setattr(a, group, {k: v for k, v in given.items() if v is not None} or None)


def _check_session(s: Any) -> SessionOptions:
    s = SessionOptions() if s is None else s
    if not isinstance(s, SessionOptions):
        raise PlannerError(f"session: expected SessionOptions or None, got {type(s).__name__}")
    for key in ("overwrite", "first_probe_at_start", "state_fsync"):
        v = getattr(s, key)
        if not isinstance(v, (bool, np.bool_)):
            raise PlannerError(f"{key}: expected True or False, got {shown(v)}")
    if s.state_path is not None and not isinstance(s.state_path, (str, os.PathLike)):
        raise PlannerError(f"state_path: expected a file path (str or Path) or None, got {shown(s.state_path)}")
    b = s.blas_threads
    if b is not None and (isinstance(b, bool) or not isinstance(b, int) or b < 1):
        raise PlannerError(f"blas_threads: expected a positive integer or None, got {shown(b)}")
    return replace(s, overwrite=bool(s.overwrite), first_probe_at_start=bool(s.first_probe_at_start),
                   state_fsync=bool(s.state_fsync))


def _with_sensor(problem: Problem, sensor: Any) -> tuple[Problem, Sensor]:
    """The problem with the sensor's keys in its ``[model]`` table, and the sensor."""
    if sensor is None:
        return problem, Sensor.of(problem.model)
    if isinstance(sensor, dict):
        unknown = [k for k in sensor if k not in _SENSOR_DICT_KEYS]
        if unknown:
            raise PlannerError(f"sensor: unknown key {shown(unknown[0])}; expected some of {list(_SENSOR_DICT_KEYS)} "
                               "(a Sensor for rules)")
        for key, v in sensor.items():
            if key == "outliers" and (not isinstance(v, str) or v not in OUTLIER_MODES):
                raise PlannerError(f"outliers: expected one of {list(OUTLIER_MODES)}, got {shown(v)}")
            if key == "soft_when" and (not isinstance(v, str) or v not in SOFT_WHEN):
                raise PlannerError(f"soft_when: expected 'high' or 'low', got {shown(v)}")
        keys = dict(sensor)
        sensor = None
    elif isinstance(sensor, Sensor):
        _check_rules(sensor.rules)
        keys = sensor.model_keys()
    else:
        raise PlannerError(f"sensor: expected a Sensor, a dict of its keys or None, got {type(sensor).__name__}")
    changed = {k: v for k, v in keys.items() if getattr(problem.model, k) != v}
    if changed:
        try:
            problem = problem.with_overrides(model=changed)
        except ProblemError as exc:
            raise PlannerError(f"{next(iter(changed))}: {exc}") from None
    return problem, Sensor.of(problem.model) if sensor is None else sensor.of_model(problem.model)


#: the keys of a sensor given as a dict: the ``[model]`` keys a :class:`Sensor` sets
_SENSOR_DICT_KEYS = tuple(f.name for f in fields(Sensor) if f.name != "rules")


def _check_rules(rules: Any) -> None:
    """A sensor's screen thresholds: a :class:`Screen` whose every field is of its default's kind
    (a bool, or a number >= 0: an integer where the default is one)."""
    if not isinstance(rules, Screen):
        raise PlannerError(f"sensor: rules: expected a Screen (rasec_opt.screen.Screen), got {type(rules).__name__}")
    for f in fields(Screen):
        v, kind = getattr(rules, f.name), type(f.default)
        if kind is bool:
            ok = isinstance(v, (bool, np.bool_))
        else:
            want = numbers.Integral if kind is int else numbers.Real
            ok = not isinstance(v, (bool, np.bool_)) and isinstance(v, want) and v >= 0  # NaN fails
        if not ok:
            what = "true or false" if kind is bool else "an integer >= 0" if kind is int else "a number >= 0"
            raise PlannerError(f"sensor: rules.{f.name}: expected {what}, got {shown(v)}")


def _with_limits(problem: Problem, limits: Any) -> Problem:
    if limits is None:
        return problem
    if isinstance(limits, Limits):
        return problem.with_overrides(constraints=limits)
    if not isinstance(limits, dict):
        raise PlannerError(f"limits: expected a Limits, a dict of its keys or None, got {type(limits).__name__}")
    for key, v in limits.items():  # checked here, not coerced: float("5") and float(True) were limits
        if key not in LIMIT_KEYS:
            raise PlannerError(f"limits: unknown key {shown(key)}; expected some of {list(LIMIT_KEYS)}")
        if v is not None and (isinstance(v, bool) or not isinstance(v, numbers.Real) or math.isnan(v)
                              or not v > 0):
            raise PlannerError(f"limits: {key}: expected a positive number (inf: none; None: the problem's), "
                               f"got {shown(v)}")
    try:
        return problem.with_overrides(constraints={k: float(v) for k, v in limits.items() if v is not None})
    except (ProblemError, TypeError) as exc:
        raise PlannerError(f"limits: {exc}") from None


def settings_of(a: PlannerArgs) -> Settings:
    """Validate a planner's arguments (see the module docstring); errors are one-line PlannerErrors
    (a bad problem: ProblemError; a bad solver or option: SolverError)."""
    _take_legacy(a)
    session = _check_session(a.session)
    problem = coerce_problem(a.problem)
    preset_name, preset_options, solver = None, {}, a.solver
    if a.preset is not None:
        if solver is not None:
            raise PlannerError(f"solver, preset: give one of them, got solver={solver!r} and preset={a.preset!r}")
        pr = a.preset if isinstance(a.preset, Preset) else load_preset(a.preset)
        problem = pr.apply(problem)
        solver, preset_options, preset_name = pr.solver, dict(pr.options), pr.name
    elif solver is None:
        solver = "rasec"
    problem, sensor = _with_sensor(problem, a.sensor)
    problem = _with_limits(problem, a.limits)
    if problem.model.level != "adaptive":
        problem.fixed_level()  # a phantom-less problem with level = "fixed" fails here, not at the first ask
    seed = a.seed
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed <= MAX_SEED:
        raise PlannerError(f"seed: expected an integer in 0..2**128 - 1, got {shown(seed)}")
    built, name = build_solver(solver, preset_options, a.solver_options, a.options, problem)
    start_rng, rng = (np.random.default_rng(q) for q in np.random.SeedSequence(int(seed)).spawn(2))
    start_mm = problem.robot_config.start_mm if session.start_mm is None else session.start_mm
    if isinstance(start_mm, str):
        if start_mm != "random":
            raise PlannerError(f"start_mm: expected (x_mm, y_mm) or 'random', got {shown(start_mm)}")
        start = problem.grid[int(start_rng.integers(len(problem.grid)))].copy()  # a seeded grid point
    else:
        start = check_point(problem.workspace, start_mm, "start_mm")
    return Settings(problem, preset_name, built, name, int(seed), sensor, session, start, rng)
