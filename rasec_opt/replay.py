"""The session half of the planner: its state as data, saved, loaded and replayed.

:class:`SessionMixin` gives :class:`~rasec_opt.planner.Planner` its
persistence: :meth:`~SessionMixin.to_dict` (problem, solver and every option,
seed, every told probe and how many asks preceded it), atomic saves through
the locked :class:`~rasec_opt.session.StateFile`, :meth:`~SessionMixin.load`
and :meth:`~SessionMixin.from_dict`, which replay the asks and tells so a
resumed session continues bit for bit, and :meth:`~SessionMixin.from_readings`
for a recorded session.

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

from pathlib import Path
from typing import Any, Self

import numpy as np

from .bounds import check_problem_run
from .problem import Problem, ProblemError, load_problem, problem_from_dict, problem_to_dict
from .robots import model_grid_cost
from .session import STATE_VERSION, PlannerError, StateFile, check_state
from .solvers import Solver, SolverError, make_solver

__all__ = ["SessionMixin", "build_solver", "coerce_problem", "jsonable", "real_array"]


def coerce_problem(problem: Problem | str | Path | dict) -> Problem:
    if isinstance(problem, Problem):
        return problem
    if isinstance(problem, dict):
        return problem_from_dict(problem, source="<workspace>")
    if isinstance(problem, (str, Path)):
        return load_problem(problem)
    raise PlannerError(
        f"problem: expected a Problem, a problem name or path, or a workspace dict, got {type(problem).__name__}"
    )


def _masked(value: Any) -> bool:
    """Whether ``value`` is or holds a numpy masked element (numpy reads one as 0.0 or NaN)."""
    if isinstance(value, np.ma.MaskedArray):  # np.ma.masked is one too
        return bool(np.ma.getmaskarray(value).any())
    if isinstance(value, (list, tuple)):
        return any(_masked(v) for v in value)
    return False


def real_array(value: Any, name: str, what: str) -> np.ndarray:
    """``value`` as a float array, refusing strings, bools, complex, objects and masked values."""
    if _masked(value):
        raise PlannerError(f"{name}: expected {what}, got a masked value (numpy would read it as 0.0)")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise PlannerError(f"{name}: expected {what}, got {value!r}") from None
    if a.dtype.kind not in "iuf":
        raise PlannerError(f"{name}: expected {what}, got {value!r}")
    return a.astype(float)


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
        raise PlannerError(f"solver_options: expected a dict of solver options, got {solver_options!r}")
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


class SessionMixin:
    """Persistence and replay of a :class:`~rasec_opt.planner.Planner` (see the module docstring)."""

    def to_dict(self, extra_probe: tuple[np.ndarray, float] | None = None) -> dict[str, Any]:
        """The whole state as JSON-able data: problem, solver, seed, every probe.

        ``asks[i]`` is how many ``ask()`` calls preceded probe i (0: told
        without asking); replaying them restores stateful solvers. ``flushed``
        (only when it happened): after how many probes a suspect reading whose
        re-probe would not come was used in the map (:meth:`from_readings`).
        """
        probes = [[s.point_mm[0], s.point_mm[1], s.value] for s in self.steps]
        asks = list(self._asks_per_probe)
        if extra_probe is not None:
            x, v = extra_probe
            probes.append([float(x[0]), float(x[1]), float(v)])
            asks.append(self._asks)
        d = {
            "version": STATE_VERSION,
            "problem": problem_to_dict(self.problem),
            "solver": self.solver_name,
            "solver_options": {k: jsonable(a) for k, a in self.solver_options.items()},
            "seed": self.seed,
            "start_mm": [float(a) for a in self.start_mm],
            "first_probe_at_start": self.first_probe_at_start,
            "probes": probes,
            "asks": asks,
        }
        if getattr(self, "_flushed", None) is not None:
            d["flushed"] = self._flushed
        return d

    def save(self, path: str | Path, overwrite: bool = False) -> None:
        """Write the state to ``path`` atomically (temp file in the same folder, fsync, rename).

        Refused while another live planner holds ``path``, and over an existing file unless
        ``overwrite=True`` (the constructor's rule for ``state_path``; the planner's own state
        file is always saved); leftover temp files there are removed.
        """
        with self._caller.enter("save"):
            self._save(path, overwrite)

    def _save(self, path: str | Path, overwrite: bool) -> None:
        sf = StateFile(path, fsync=self.state_fsync)
        if self._file is not None and sf.same_file(self._file):
            self._write_state(self.to_dict())
            return
        sf.acquire()
        try:
            _refuse_existing(sf, overwrite)
            sf.clean_temps()
            sf.write(self.to_dict())
        finally:
            sf.release()

    def _attach(self, sf: StateFile, overwrite: bool) -> None:
        """Keep the state in ``sf`` from now on: refuse an existing session unless ``overwrite``, lock, write."""
        _refuse_existing(sf, overwrite)
        sf.acquire()
        try:
            sf.clean_temps()
            sf.write(self.to_dict())
        except BaseException:
            sf.release()
            raise
        self._file, self.state_path = sf, sf.path

    def _write_state(self, state: dict[str, Any]) -> None:
        sf = self._file
        if sf is None or not sf.locked:
            raise PlannerError(f"state_path: {self.state_path}: the planner was closed; "
                               f"resume the session with Planner.load({str(self.state_path)!r})")
        sf.write(state)

    def close(self) -> None:
        """Release the state file's lock (the file stays; later tells are refused). Idempotent."""
        if self._file is not None:
            self._file.release()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @classmethod
    def load(cls, path: str | Path, state_path: str | Path | bool | None = True,
             state_fsync: bool = True, blas_threads: int | None = 1, overwrite: bool = False) -> Self:
        """Resume a saved planner: the probes (and the asks before each) are replayed.

        Replaying the asks as well restores stateful solvers (LSE's intervals,
        the random solver's stream), so the resumed run continues exactly as
        the original would have. ``state_path=True`` keeps saving to ``path``;
        a path saves elsewhere (an existing file there only with
        ``overwrite=True``); ``None``/``False`` stops saving. A planner that
        keeps saving to ``path`` locks it first: a file another live planner
        holds is refused. Leftover temp files of a crash are removed.

        Raises :class:`PlannerError` naming the file and the key for an
        unreadable file, bad JSON, a wrong version or a missing, unknown or bad key.
        """
        sf = StateFile(path, fsync=state_fsync, what="path")
        keep = state_path is True
        if keep:
            sf.acquire()
        try:
            sf.clean_temps()
            planner = cls.from_dict(sf.read(), source=str(sf.path), state_fsync=state_fsync,
                                    blas_threads=blas_threads)
        except BaseException:
            sf.release()
            raise
        if keep:
            planner._file, planner.state_path = sf, sf.path
        elif state_path:
            planner._attach(StateFile(state_path, fsync=state_fsync), overwrite)
        return planner

    @classmethod
    def from_readings(cls, problem: Problem | str | Path | dict, readings: Any, solver: str | Solver = "rasec",
                      soft_when: str | None = None, **kwargs: Any) -> Self:
        """A planner told a recorded session's probes (no asks), for its map and incision.

        ``readings``: a CSV path (format in :mod:`rasec_opt.readings`), a
        :class:`~rasec_opt.readings.Readings`, or an (n x 3) array of x_mm,
        y_mm, value rows in the order probed. The probe starts at the first
        reading. ``solver`` picks the estimator: its own map when it keeps one
        (``lattice``, ``bands``), else the GP mean. Other keyword arguments go
        to :class:`Planner`. A bad row raises :class:`PlannerError` naming its
        line (CSV) or row index (array).

        A suspect last reading (see the ``outliers`` option) is used in the map,
        as its re-probe will not come; the state file records that, so
        :meth:`load` resumes this very planner. A ``state_path`` is written
        once every reading is told: after a bad row there is no file.
        """
        from .readings import Readings, ReadingsError, read_readings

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
        state_path, overwrite = kwargs.pop("state_path", None), kwargs.pop("overwrite", False)
        sf = None if state_path is None else StateFile(state_path, fsync=kwargs.get("state_fsync", True))
        if sf is not None:
            _refuse_existing(sf, overwrite)
        planner = cls(problem, solver, soft_when=soft_when, start_mm=_start_or_raise(pts[0], where[0], problem),
                      **kwargs)
        check_problem_run(planner.problem, type(planner.solver), planner.solver_options, len(pts),  # every reading
                          model_grid_cost(planner.problem.robot_config.model), error=PlannerError)
        for x, v, w in zip(pts, vals, where):
            try:
                planner.tell(x, v)
            except PlannerError as exc:
                raise PlannerError(f"{w}: {str(exc).removeprefix('tell: ')}") from None
        if planner._suspect:
            planner._flushed = planner.n
            planner._flush_suspect()
        if sf is not None:
            planner._attach(sf, overwrite)
        return planner

    @classmethod
    def from_dict(cls, d: Any, source: str = "<state>", state_fsync: bool = True,
                  blas_threads: int | None = 1) -> Self:
        """Rebuild a planner from :meth:`to_dict` data (validated; errors name ``source`` and the key)."""
        path = source
        check_state(d, path)
        opts = d.get("solver_options", {})
        probes = d["probes"]
        asks = d.get("asks", [1] * len(probes))
        fpas = d.get("first_probe_at_start", True)
        try:
            problem = problem_from_dict(d["problem"], source=f"{path}: problem")
        except ProblemError as exc:
            raise PlannerError(str(exc)) from None
        try:
            planner = cls(problem, d["solver"], seed=d["seed"], start_mm=d["start_mm"],
                          first_probe_at_start=fpas, state_fsync=state_fsync,
                          blas_threads=blas_threads, solver_options=opts)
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
                planner._flush_suspect()
        return planner


def _refuse_existing(sf: StateFile, overwrite: bool) -> None:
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
