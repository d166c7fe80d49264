"""The session of a planner: its state as data, saved, loaded and replayed.

:class:`Session` is the session object a :class:`~rasec_opt.planner.Planner`
holds: its state file (atomic saves through the locked
:class:`~rasec_opt.session.StateFile`). :func:`state_dict` is the planner's
state as data (problem, solver and every option, seed, every told probe and
how many asks preceded it); :func:`load`, :func:`from_dict` and
:func:`from_readings` build planners from a state file, state data or a
recorded session, replaying the asks and tells so a resumed session continues
bit for bit.

Crash safety: with ``state_path`` the planner's whole state (problem, solver,
seed, every told probe and how many asks preceded it) is written atomically
(JSON, temp file + fsync + rename) *before* each ``tell`` takes effect and once
at construction. :meth:`Planner.load` replays it through ask/tell, so a resumed
session continues bit for bit as the uninterrupted one would have — stateful
solvers (LSE's intervals, the random solver's stream) included. A probe whose
``tell`` returned is never lost; a ``tell`` that raised changed nothing. A
session is never silently erased: a new planner refuses an existing state file
(resume it with :meth:`Planner.load`, or pass ``overwrite=True``), and a
planner holds an OS-level lock on its file, so two live planners cannot write
one file (:mod:`rasec_opt.session`).
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .bounds import check_problem_run
from .inert import shown
from .planner_map import real_array
from .planner_setup import LEGACY_KEYWORDS, SessionOptions, coerce_problem
from .problem import ProblemError, problem_from_dict, problem_to_dict
from .robots import model_grid_cost
from .sensor import DEFAULT_SENSOR
from .session import STATE_VERSION, PlannerError, StateFile, check_state
from .solvers import SolverError

__all__ = ["Session", "from_dict", "from_readings", "jsonable", "load", "session_of", "state_dict"]


def session_of(session: Any, legacy: dict[str, Any]) -> Any:
    """``session`` for :func:`load` and :func:`from_dict`, or SessionOptions of the keywords of earlier
    versions (``state_fsync``, ``blas_threads``, ``overwrite``; with a FutureWarning)."""
    bad = sorted(set(legacy) - {"state_fsync", "blas_threads", "overwrite"})
    if bad:
        raise TypeError(f"unexpected keyword argument {bad[0]!r}")
    if session is not None and not isinstance(session, SessionOptions):
        raise PlannerError(f"session: expected SessionOptions or None, got {shown(session)}")
    if not legacy:
        return session
    if session is not None:
        raise PlannerError(f"{', '.join(legacy)}: given with session=; give it in session only")
    warnings.warn(f"{', '.join(f'{k}=' for k in sorted(legacy))}: keyword deprecated; pass "
                  "session=SessionOptions(...) instead", FutureWarning, stacklevel=3)
    return SessionOptions(**legacy)


def state_dict(planner: Any, extra_probe: tuple[np.ndarray, float] | None = None) -> dict[str, Any]:
    """The whole state of ``planner`` as JSON-able data (see :meth:`Planner.to_dict`)."""
    probes = [[s.point_mm[0], s.point_mm[1], s.value] for s in planner.steps]
    asks = list(planner._asks_per_probe)
    if extra_probe is not None:
        x, v = extra_probe
        probes.append([float(x[0]), float(x[1]), float(v)])
        asks.append(planner._asks)
    d = {
        "version": STATE_VERSION,
        "problem": problem_to_dict(planner.problem),
        "solver": planner.solver_name,
        "solver_options": {k: jsonable(a) for k, a in planner.solver_options.items()},
        "seed": planner.seed,
        "start_mm": [float(a) for a in planner.start_mm],
        "first_probe_at_start": planner.first_probe_at_start,
        "probes": probes,
        "asks": asks,
    }
    if planner.sensor.name != DEFAULT_SENSOR:
        d["sensor"] = planner.sensor.name
    if planner._flushed is not None:
        d["flushed"] = planner._flushed
    return d


class Session:
    """The state file of one planner session, if it keeps one (see the module docstring)."""

    def __init__(self, fsync: bool = True):
        self.file: StateFile | None = None
        self.fsync = bool(fsync)

    @property
    def path(self) -> Path | None:
        """The state file kept (None: none)."""
        return None if self.file is None else self.file.path

    def attach(self, sf: StateFile, overwrite: bool, state: dict[str, Any]) -> None:
        """Keep the state in ``sf`` from now on: refuse an existing session unless ``overwrite``, lock, write."""
        refuse_existing(sf, overwrite)
        sf.acquire()
        try:
            sf.clean_temps()
            sf.write(state)
        except BaseException:
            sf.release()
            raise
        self.file = sf

    def write(self, state: dict[str, Any]) -> None:
        """Write ``state`` to the kept file (refused once the planner was closed)."""
        sf = self.file
        if sf is None or not sf.locked:
            raise PlannerError(f"state_path: {self.path}: the planner was closed; "
                               f"resume the session with Planner.load({str(self.path)!r})")
        sf.write(state)

    def save(self, path: str | Path, state: dict[str, Any], overwrite: bool = False) -> None:
        """Write ``state`` to ``path`` atomically: the kept file, or another one while no live planner
        holds it and no session is there (unless ``overwrite``)."""
        sf = StateFile(path, fsync=self.fsync)
        if self.file is not None and sf.same_file(self.file):
            self.write(state)
            return
        sf.acquire()
        try:
            refuse_existing(sf, overwrite)
            sf.clean_temps()
            sf.write(state)
        finally:
            sf.release()

    def close(self) -> None:
        """Release the state file's lock (the file stays). Idempotent."""
        if self.file is not None:
            self.file.release()


def load(cls: Any, path: str | Path, state_path: str | Path | bool | None = True,
         session: Any = None, sensor: Any = None) -> Any:
    """A planner of class ``cls`` resumed from the state file ``path`` (see :meth:`Planner.load`;
    ``session`` the :class:`~rasec_opt.planner_setup.SessionOptions` for ``state_fsync``,
    ``blas_threads`` and ``overwrite``)."""
    opts = SessionOptions() if session is None else session
    sf = StateFile(path, fsync=opts.state_fsync, what="path")
    keep = state_path is True
    if keep:
        sf.acquire()
    try:
        sf.clean_temps()
        planner = from_dict(cls, sf.read(), str(sf.path), opts, sensor)
    except BaseException:
        sf.release()
        raise
    if keep:
        planner.session.file = sf
    elif state_path:
        planner.session.attach(StateFile(state_path, fsync=opts.state_fsync), opts.overwrite, planner.to_dict())
    return planner


def from_readings(cls: Any, problem: Any, readings: Any, solver: Any = "rasec", kwargs: dict | None = None) -> Any:
    """A planner of class ``cls`` told a recorded session's probes (see :meth:`Planner.from_readings`)."""
    from .readings import Readings, ReadingsError, read_readings

    kwargs = dict(kwargs or {})
    if isinstance(readings, (str, Path)):
        try:
            readings = read_readings(readings)
        except ReadingsError as exc:
            raise PlannerError(str(exc)) from None
    if isinstance(readings, Readings):
        pts, vals = readings.points_mm, readings.values
        where = [f"{readings.source}: line {i}" for i in readings.lines]
    else:
        a = real_array(readings, "readings", "an (n x 3) array of x_mm, y_mm, value")
        if a.ndim != 2 or a.shape[1] != 3 or not len(a):
            raise PlannerError(f"readings: expected an (n x 3) array of x_mm, y_mm, value, got shape {a.shape}")
        pts, vals = a[:, :2], a[:, 2]
        where = [f"readings[{i}]" for i in range(len(a))]
    if not len(pts):
        raise PlannerError("readings: no probes")
    session = kwargs.pop("session", None)
    legacy = {k: kwargs.pop(k) for k in list(kwargs) if LEGACY_KEYWORDS.get(k) == "session"}
    if legacy and session is not None:
        raise PlannerError(f"{', '.join(legacy)}: given with session=; give it in session only")
    session = session or SessionOptions()
    if legacy:
        warnings.warn(f"Planner.from_readings({', '.join(f'{k}=' for k in sorted(legacy))}): keyword deprecated; "
                      "pass session=SessionOptions(...) instead", FutureWarning, stacklevel=3)
        session = replace(session, **legacy)
    sf = None if session.state_path is None else StateFile(session.state_path, fsync=session.state_fsync)
    if sf is not None:
        refuse_existing(sf, session.overwrite)
    start = _start_or_raise(pts[0], where[0], problem)
    planner = cls(problem, solver, session=replace(session, state_path=None, start_mm=start), **kwargs)
    check_problem_run(planner.problem, type(planner.solver), planner.solver_options, len(pts),  # every reading
                      model_grid_cost(planner.problem.robot_config.model), error=PlannerError)
    for x, v, w in zip(pts, vals, where):
        try:
            planner.tell(x, v)
        except PlannerError as exc:
            raise PlannerError(f"{w}: {str(exc).removeprefix('tell: ')}") from None
    if planner.screen.flush():
        planner._flushed = planner.n
    if sf is not None:
        planner.session.attach(sf, session.overwrite, planner.to_dict())
    return planner


def from_dict(cls: Any, d: Any, source: str = "<state>", session: Any = None, sensor: Any = None) -> Any:
    """A planner of class ``cls`` rebuilt from :func:`state_dict` data (validated; errors name ``source``
    and the key); ``session`` gives ``state_fsync`` and ``blas_threads``, ``sensor`` the sensor model
    the session was recorded with when it is not the problem's own."""
    path = source
    check_state(d, path)
    opts = d.get("solver_options", {})
    probes = d["probes"]
    asks = d.get("asks", [1] * len(probes))
    try:
        problem = problem_from_dict(d["problem"], source=f"{path}: problem")
    except ProblemError as exc:
        raise PlannerError(str(exc)) from None
    recorded = d.get("sensor", DEFAULT_SENSOR)
    given = DEFAULT_SENSOR if sensor is None else getattr(sensor, "name", DEFAULT_SENSOR)
    if given != recorded:
        raise PlannerError(f"{path}: sensor: the session was recorded with sensor model {shown(recorded)}, "
                           f"got {shown(given)}; pass the same sensor (Planner.load(path, sensor=...))")
    if sensor is not None and any(getattr(problem.model, k) != v for k, v in sensor.model_keys().items()):
        raise PlannerError(f"{path}: sensor: its keys {sensor.model_keys()} differ from the recorded [model]")
    base = SessionOptions() if session is None else session
    run = replace(base, state_path=None, overwrite=False, start_mm=d["start_mm"],
                  first_probe_at_start=d.get("first_probe_at_start", True))
    try:
        planner = cls(problem, d["solver"], d["seed"], sensor=sensor, session=run, solver_options=opts)
    except (PlannerError, SolverError, ProblemError) as exc:
        raise PlannerError(f"{path}: {exc}") from None
    for i, ((x, y, v), a) in enumerate(zip(probes, asks)):
        for _ in range(a):
            planner.ask()
        try:
            planner.tell((x, y), v)
        except PlannerError as exc:
            raise PlannerError(f"{path}: probes[{i}]: {exc}") from None
        if d.get("flushed") == i + 1:
            planner._flushed = i + 1
            planner.screen.flush()
    return planner


def refuse_existing(sf: StateFile, overwrite: bool) -> None:
    """A new session never replaces a saved one unless asked to (``overwrite``)."""
    if sf.path.exists() and not overwrite:
        raise PlannerError(
            f"state_path: {sf.path}: a saved session is already there; resume it with "
            f"Planner.load({str(sf.path)!r}), or pass overwrite=True to replace it")


def _start_or_raise(x: np.ndarray, where: str, problem: Any) -> tuple[float, float]:
    """The first reading's point as the start, or the one-line error that names its row."""
    p = coerce_problem(problem)
    if not (np.all(np.isfinite(x)) and p.workspace.contains(np.asarray(x, dtype=float), tol_mm=1e-6)[0]):
        hx, hy = (s / 2 for s in p.workspace.size_mm)
        raise PlannerError(f"{where}: point_mm: {np.asarray(x).tolist()} mm is outside the workspace "
                           f"(|x| <= {hx:g}, |y| <= {hy:g} mm)")
    return float(x[0]), float(x[1])


def jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    if isinstance(v, (list, tuple)):
        return [jsonable(a) for a in v]
    if isinstance(v, dict):
        return {str(k): jsonable(a) for k, a in v.items()}
    return str(v)
