"""The ask/tell Planner: the one loop of the house.

A planner owns the GP, the solver, and the robot's state (where the probe is,
the base angle, the energy spent, the limits broken). ``ask()`` proposes the
next probe; ``tell(point, value)`` records the probe that was actually made.
The simulator (:mod:`rasec_opt.episode`) and a user's robot loop drive this
same class; nothing in it assumes a simulator::

    planner = Planner("paper_two_rings", solver="rasec", seed=0)
    for _ in range(60):
        proposal = planner.ask()
        value = my_robot.palpate(proposal.point_mm)   # caller owns the hardware
        planner.tell(proposal.point_mm, value)
    zone = planner.estimate().incision.best

A user with a real robot and no phantom describes the workspace as a dict in
the problem-file schema (see :mod:`rasec_opt.problem`)::

    Planner({"workspace": {"size_mm": [50, 50]},
             "model": {"level": "adaptive"},
             "robot": {"model": "planar", "start_mm": [0, 0]}})

Crash safety: with ``state_path`` the planner's whole state (problem, solver,
seed, every told probe and how many asks preceded it) is written atomically
(JSON, temp file + fsync + rename) *before* each ``tell`` takes effect and once
at construction. :meth:`Planner.load` replays it through ask/tell, so a resumed
session continues bit for bit as the uninterrupted one would have — stateful
solvers (LSE's intervals, the random solver's stream) included. A probe whose
``tell`` returned is never lost; a ``tell`` that raised changed nothing.
"""

from __future__ import annotations

import contextlib
import json
import math
import numbers
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .acquisition import StepState
from .gp import GridGP
from .metrics import Incision, incision_zones, soft_probability
from .problem import Problem, ProblemError, load_problem, problem_from_dict, problem_to_dict
from .robots import rotation_deg
from .solvers import Proposal, Solver, SolverError, make_solver

__all__ = ["STATE_VERSION", "Estimate", "Planner", "PlannerError", "ProblemError", "Step"]

STATE_VERSION = 1
_SLACK = 1e-6
_ON_GRID_MM = 1e-9


_BLAS: Any = None  # threadpoolctl controller, built on first use (False: not installed)


def _blas_threads(n: int | None) -> contextlib.AbstractContextManager:
    """Limit BLAS to ``n`` threads for the duration (no-op for None or without threadpoolctl).

    The GP update is one matrix-vector product of n x N; multi-threaded BLAS
    on a busy machine made it ten times slower than one thread (see
    benchmarks/bench_planner.py).
    """
    global _BLAS
    if n is None:
        return contextlib.nullcontext()
    if _BLAS is None:
        try:
            from threadpoolctl import ThreadpoolController

            _BLAS = ThreadpoolController()
        except ImportError:  # optional
            _BLAS = False
    if _BLAS is False:
        return contextlib.nullcontext()
    return _BLAS.limit(limits=int(n), user_api="blas")


class PlannerError(ValueError):
    """A bad argument to the planner or a bad state file; the planner is left unchanged."""


@dataclass
class Estimate:
    """The current map on the grid.

    ``mu``, ``sigma`` (N,): posterior mean and std (softness units); ``level``
    the level h; ``mask`` (N,) the estimated soft region {μ ≥ h};
    ``p_soft`` (N,) the posterior probability P(S ≥ h) = Φ((μ − h)/σ);
    ``shape`` (ny, nx) to reshape grid arrays (row = y); ``incision`` the
    ranked soft zones and the recommended cut (see
    :func:`rasec_opt.metrics.incision_zones`); ``source`` what produced ``mu``
    and the region: ``"gp_mean"`` (the planner's GP) or ``"solver"`` (the
    solver's own map, :meth:`Solver.estimate`).
    """

    mu: np.ndarray
    sigma: np.ndarray
    level: float
    mask: np.ndarray
    shape: tuple[int, int]
    incision: Incision
    p_soft: np.ndarray | None = None
    source: str = "gp_mean"

    def image(self, values: np.ndarray | None = None) -> np.ndarray:
        """A grid array (N,) as an image (ny x nx), row = y (default: ``mu``)."""
        return np.asarray(self.mu if values is None else values).reshape(self.shape)


@dataclass
class Step:
    """One probe as recorded: where, what was measured, what it cost (mm, deg)."""

    point_mm: list[float]
    value: float
    travel_mm: float
    rotation_deg: float
    base_deg: float
    level: float
    joints_deg: list[float] | None = None
    proposal: dict[str, Any] = field(default_factory=dict)


def _coerce_problem(problem: Problem | str | Path | dict) -> Problem:
    if isinstance(problem, Problem):
        return problem
    if isinstance(problem, dict):
        return problem_from_dict(problem, source="<workspace>")
    if isinstance(problem, (str, Path)):
        return load_problem(problem)
    raise PlannerError(
        f"problem: expected a Problem, a problem name or path, or a workspace dict, got {type(problem).__name__}"
    )


def _real_array(value: Any, name: str, what: str) -> np.ndarray:
    """``value`` as a float array, refusing strings, bools, complex and objects."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise PlannerError(f"{name}: expected {what}, got {value!r}") from None
    if a.dtype.kind not in "iuf":
        raise PlannerError(f"{name}: expected {what}, got {value!r}")
    return a.astype(float)


class Planner:
    """Ask/tell palpation planner.

    Parameters
    ----------
    problem : Problem, path or name of a problem file, or a dict
        A dict is a workspace description in the problem-file schema (see
        :mod:`rasec_opt.problem`), e.g. ``{"workspace": {"size_mm": [50, 50]},
        "model": {"level": 0.5}, "robot": {"model": "planar"}}``; no phantom
        is needed, but then ``model.level`` must be a number or
        ``"adaptive"`` (``"fixed"`` means "the phantom's (λ+γ)/2").
    solver : str or Solver
        A registered solver name (``rasec_opt.solver_names()``) or an instance
        of a registered solver class.
    seed : int
        Seeds the start position (when ``start_mm = "random"``) and the solver.
    start_mm : (x, y), optional
        Where the probe is before the first step (mm; overrides the problem).
    state_path : path, optional
        Keep the state in this JSON file: written at construction and before
        every ``tell`` takes effect (atomically). Resume with :meth:`load`.
    first_probe_at_start : bool
        The first ``ask()`` proposes the start point itself (default): with no
        data every score is flat, so the first probe is where the probe is.
    state_fsync : bool
        fsync the state file at every write (default). The temp-file + rename
        already survives a crash of the process; fsync also survives a crash
        of the machine, at a few ms per ``tell``.
    blas_threads : int or None
        BLAS threads inside ``ask``/``tell`` (default 1, when threadpoolctl is
        installed; None: leave BLAS alone). Same results either way.
    **solver_options
        Options for the solver (``theta``, ``K_d``, ``K_beta``, …).

    Raises
    ------
    ProblemError
        The problem is invalid (e.g. no phantom and ``level = "fixed"``).
    SolverError
        Unknown solver or option.
    PlannerError
        Any other bad argument (seed, start point, state path).

    Examples
    --------
    >>> planner = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]}}, "grid_exact")
    >>> p = planner.ask()
    >>> planner.tell(p.point_mm, 0.2)
    >>> planner.n
    1
    """

    def __init__(
        self,
        problem: Problem | str | Path | dict,
        solver: str | Solver = "rasec",
        seed: int = 0,
        start_mm: tuple[float, float] | None = None,
        state_path: str | Path | None = None,
        first_probe_at_start: bool = True,
        state_fsync: bool = True,
        blas_threads: int | None = 1,
        **solver_options: Any,
    ):
        self.problem = _coerce_problem(problem)
        if blas_threads is not None and (isinstance(blas_threads, bool) or not isinstance(blas_threads, int)
                                         or blas_threads < 1):
            raise PlannerError(f"blas_threads: expected a positive integer or None, got {blas_threads!r}")
        self.blas_threads = blas_threads
        self.state_fsync = bool(state_fsync)
        p = self.problem
        if p.level != "adaptive":
            p.fixed_level()  # a phantom-less problem with level = "fixed" fails here, not at the first ask
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise PlannerError(f"seed: expected an integer >= 0, got {seed!r}")
        self.seed = int(seed)
        if isinstance(solver, str):
            self.solver = make_solver(solver, **solver_options)
            self.solver_name = solver
            self.solver_options = dict(solver_options)
        elif isinstance(solver, Solver):
            if solver_options:
                raise PlannerError("solver_options: pass options to the solver instance, not to Planner")
            self.solver = solver
            self.solver_name = solver.name
            self.solver_options = dict(solver.options())
        else:
            raise PlannerError(f"solver: expected a solver name or a Solver, got {type(solver).__name__}")
        ss = np.random.SeedSequence(self.seed)
        start_rng, solver_rng = (np.random.default_rng(s) for s in ss.spawn(2))
        self.grid = p.grid
        self.gp = GridGP(p.kernel(), self.grid, noise_std=p.model_noise_std, prior_mean=0.0)
        self._grid_base = p.grid_base_angle_deg
        if start_mm is None:
            start_mm = p.start_mm
        if isinstance(start_mm, str):
            if start_mm != "random":
                raise PlannerError(f"start_mm: expected (x_mm, y_mm) or 'random', got {start_mm!r}")
            start = self.grid[int(start_rng.integers(len(self.grid)))].copy()  # a seeded grid point
        else:
            start = self._check_point(start_mm, "start_mm")
        self.start_mm = start
        self._pos = start.copy()
        self._base, self._joints = self._pose_at(start)
        self._probed = np.zeros(len(self.grid), dtype=bool)
        self._rng = solver_rng
        self.solver.reset(p, solver_rng)
        self.steps: list[Step] = []
        self.travel_mm = 0.0
        self.rotation_deg = 0.0
        self._pending: Proposal | None = None
        self._asks = 0               # ask() calls since the last tell
        self._asks_per_probe: list[int] = []
        self.first_probe_at_start = bool(first_probe_at_start)
        self.state_path: Path | None = None
        if state_path is not None:
            self.state_path = self._check_state_path(state_path)
            self.save(self.state_path)

    # ----------------------------------------------------------- properties
    @property
    def n(self) -> int:
        """Probes told so far."""
        return len(self.steps)

    @property
    def position_mm(self) -> np.ndarray:
        """Where the probe is now (the last told point, or the start), (2,) mm."""
        return self._pos.copy()

    @property
    def probes(self) -> np.ndarray:
        """(n x 3): x_mm, y_mm, value."""
        return np.array([[*s.point_mm, s.value] for s in self.steps]).reshape(-1, 3)

    def level(self) -> float:
        """The level h now: a number, the phantom's (λ+γ)/2 (fixed), or the mid-range of the data (adaptive)."""
        p = self.problem
        if p.level == "adaptive":
            y = self.gp.y
            if len(y) >= 2 and y.max() > y.min():
                return float(0.5 * (y.max() + y.min()))
            if len(y):
                return float(y[0])
            return float(p.prior_mean) if isinstance(p.prior_mean, (int, float)) else 0.0
        return p.fixed_level()

    def _sync_prior(self, h: float) -> None:
        pm = self.problem.prior_mean
        self.gp.set_prior_mean(h if pm == "level" else float(pm))

    def violations(self) -> dict[str, float]:
        """Steps over M or N, and the worst excess (mm, deg)."""
        M, N = self.problem.max_step_mm, self.problem.max_base_rotation_deg
        d = np.array([s.travel_mm for s in self.steps])
        r = np.array([s.rotation_deg for s in self.steps])
        over_d = d > M + _SLACK if len(d) else np.zeros(0, bool)
        over_r = r > N + _SLACK if len(r) else np.zeros(0, bool)
        return {
            "steps": int(np.sum(over_d | over_r)),
            "step_mm": int(np.sum(over_d)),
            "rotation_deg": int(np.sum(over_r)),
            "worst_step_excess_mm": float(max(0.0, (d - M).max())) if len(d) and math.isfinite(M) else 0.0,
            "worst_rotation_excess_deg": float(max(0.0, (r - N).max())) if len(r) and math.isfinite(N) else 0.0,
        }

    # ------------------------------------------------------------- ask/tell
    def state(self) -> StepState:
        """The solver's view of the current step."""
        h = self.level()
        self._sync_prior(h)
        p = self.problem
        return StepState(
            grid=self.grid,
            mu=self.gp.mean,
            sigma=self.gp.std,
            level=h,
            prev_mm=self._pos,
            prev_base_deg=self._base,
            grid_base_deg=self._grid_base,
            probed=self._probed,
            gp=self.gp,
            t=self.n,
            max_step_mm=p.max_step_mm,
            max_base_rotation_deg=p.max_base_rotation_deg,
            rng=self._rng,
            spacing_mm=p.workspace.spacing_mm,
            shape=p.workspace.shape,
            prev_joints_deg=self._joints,
            robot=p.robot,
        )

    def ask(self) -> Proposal:
        """Propose the next probe.

        Returns a :class:`~rasec_opt.solvers.Proposal`: ``point_mm`` (2,),
        ``index`` (grid index or None), ``joints_deg`` (6,) when the robot
        model has joints, ``objective``, ``feasible`` and ``diagnostics``
        (``ask_ms``, ``travel_mm``, ``rotation_deg`` of the move, and the
        solver's own). The map does not change; call :meth:`tell` with the
        point actually probed. Asking again without a tell is allowed (a
        stateful solver's stream advances; a resumed session replays it).
        """
        t0 = time.perf_counter()
        if self.n == 0 and self.first_probe_at_start:
            prop = self._start_proposal()
        else:
            with _blas_threads(self.blas_threads):
                prop = self.solver.propose(self.state())
        self._asks += 1
        x = np.asarray(prop.point_mm, dtype=float)
        if prop.index is not None:
            b = float(self._grid_base[prop.index])
            if prop.joints_deg is None:
                prop.joints_deg = self._grid_joints(prop.index)
        else:
            b = float(np.asarray(self.problem.robot.base_angle_deg(x[None, :]))[0])
        prop.diagnostics.setdefault("time_ms", 1e3 * (time.perf_counter() - t0))
        prop.diagnostics["travel_mm"] = float(np.hypot(*(x - self._pos)))
        prop.diagnostics["rotation_deg"] = float(rotation_deg(self._base, b))
        prop.diagnostics["ask_ms"] = 1e3 * (time.perf_counter() - t0)
        self._pending = prop
        return prop

    def _start_proposal(self) -> Proposal:
        """The first probe is made where the probe starts: there is nothing to plan yet."""
        i = self._grid_index(self.start_mm)
        return Proposal(self.start_mm.copy(), i, 0.0, True,
                        joints_deg=None if self._joints is None else self._joints.copy(),
                        diagnostics={"initial": True})

    def _grid_index(self, x: np.ndarray) -> int | None:
        """The grid index of ``x`` if it is a grid point, else None."""
        i = self.problem.workspace.nearest_index(x)
        g = self.grid[i]
        return i if abs(g[0] - x[0]) <= _ON_GRID_MM and abs(g[1] - x[1]) <= _ON_GRID_MM else None

    def _check_point(self, point_mm: Any, name: str) -> np.ndarray:
        x = _real_array(point_mm, name, "two numbers (x_mm, y_mm)")
        if x.shape != (2,):
            raise PlannerError(f"{name}: expected shape (2,) (x_mm, y_mm), got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise PlannerError(f"{name}: expected finite coordinates, got {x.tolist()}")
        if not self.problem.workspace.contains(x, tol_mm=1e-6)[0]:
            hx, hy = (s / 2 for s in self.problem.workspace.size_mm)
            raise PlannerError(
                f"{name}: {x.tolist()} mm is outside the workspace (|x| <= {hx:g}, |y| <= {hy:g} mm)"
            )
        return x

    def _check_value(self, value: Any) -> float:
        a = _real_array(value, "tell: value", "a finite number")
        if a.shape != ():
            raise PlannerError(f"tell: value: expected one number, got an array of shape {a.shape}")
        v = float(a)
        if not math.isfinite(v):
            raise PlannerError(f"tell: value: expected a finite number, got {v}")
        return v

    def tell(self, point_mm: Any, value: Any) -> None:
        """Record a probe at ``point_mm`` (2,) mm measuring ``value`` (softness).

        ``point_mm`` is the point actually probed: it may differ from the
        proposal and need not be a grid point. Duplicate probes are fine.
        Rejects a non-finite value, a wrong shape or type, or a point outside
        the workspace (or out of the robot's reach) with :class:`PlannerError`,
        leaving the planner — and its state file — unchanged.
        """
        x = self._check_point(point_mm, "tell: point_mm")
        v = self._check_value(value)
        h = self.level()
        try:
            b, joints = self._pose_at(x)
        except ValueError as exc:
            raise PlannerError(f"tell: point_mm: {x.tolist()} mm: {exc}") from None
        if self.state_path is not None:
            # the file first: if it cannot be written, nothing has changed
            self._write(self.state_path, self.to_dict(extra_probe=(x, v)))
        try:
            with _blas_threads(self.blas_threads):
                self.gp.add(x, v)  # raises GPNumericalError before changing the GP
        except Exception:
            if self.state_path is not None:
                self._write(self.state_path, self.to_dict())
            raise
        d = float(np.hypot(*(x - self._pos)))
        rot = float(rotation_deg(self._base, b))
        prop = self._pending
        info: dict[str, Any] = {}
        if prop is not None:
            info = {k: _jsonable(v_) for k, v_ in prop.diagnostics.items()}
            info["objective"] = float(prop.objective)
            info["proposed_mm"] = [float(a) for a in prop.point_mm]
        self.steps.append(
            Step([float(x[0]), float(x[1])], v, d, rot, b, h,
                 None if joints is None else [float(a) for a in joints], info)
        )
        self._asks_per_probe.append(self._asks)
        self._asks = 0
        self.travel_mm += d
        self.rotation_deg += rot
        self._pos, self._base, self._joints = x, b, joints
        i = self._grid_index(x)
        if i is not None:
            self._probed[i] = True
        self._pending = None

    def region_mean(self) -> tuple[np.ndarray, float]:
        """The map the region is read from (N,) and the level h.

        The GP mean, unless the solver keeps its own map (:meth:`Solver.estimate`).
        """
        mu, h, _ = self.region_map()
        return mu, h

    def region_map(self) -> tuple[np.ndarray, float, str]:
        """:meth:`region_mean` and what produced the map: ``"gp_mean"`` or ``"solver"``
        (a solver's own map that is missing, misshapen or not finite falls back to the GP mean)."""
        h = self.level()
        self._sync_prior(h)
        has_own = type(self.solver).estimate is not Solver.estimate
        own = self.solver.estimate(self.state()) if (self.n and has_own) else None
        if own is None:
            return self.gp.mean, h, "gp_mean"
        own = np.asarray(own, dtype=float)
        if own.shape != (len(self.grid),) or not np.all(np.isfinite(own)):
            return self.gp.mean, h, "gp_mean"
        return own, h, "solver"

    def region_mask(self) -> np.ndarray:
        """The estimated region {μ ≥ h} on the grid (N,), cheap (no incision)."""
        mu, h = self.region_mean()
        return mu >= h

    def estimate(self) -> Estimate:
        """Posterior mean and std on the grid, the region {μ ≥ h}, P(soft) and the incision zones."""
        mu, h, source = self.region_map()
        sd = self.gp.std
        mask = mu >= h
        inc = incision_zones(mask, mu, sd, h, self.problem.workspace.axes)
        return Estimate(mu, sd, h, mask, self.problem.workspace.shape, inc, soft_probability(mu, sd, h), source)

    # ---------------------------------------------------------------- joints
    def _grid_joints(self, index: int) -> np.ndarray | None:
        gj = getattr(self.problem.robot, "grid_joints_deg", None)
        return None if gj is None else np.asarray(gj[index], dtype=float).copy()

    def _pose_at(self, x: np.ndarray) -> tuple[float, np.ndarray | None]:
        """Base angle (deg) and joints (deg, or None) at ``x``: cached on the grid, solved off it."""
        i = self._grid_index(x)
        if i is not None:
            return float(self._grid_base[i]), self._grid_joints(i)
        robot = self.problem.robot
        j = robot.joints_deg(np.asarray(x, dtype=float)[None, :])
        joints = None if j is None else np.asarray(j, dtype=float)[0]
        b = float(np.asarray(robot.base_angle_deg(x[None, :]))[0])
        return b, joints

    # ----------------------------------------------------------- persistence
    def to_dict(self, extra_probe: tuple[np.ndarray, float] | None = None) -> dict[str, Any]:
        """The whole state as JSON-able data: problem, solver, seed, every probe.

        ``asks[i]`` is how many ``ask()`` calls preceded probe i (0: told
        without asking); replaying them restores stateful solvers.
        """
        probes = [[s.point_mm[0], s.point_mm[1], s.value] for s in self.steps]
        asks = list(self._asks_per_probe)
        if extra_probe is not None:
            x, v = extra_probe
            probes.append([float(x[0]), float(x[1]), float(v)])
            asks.append(self._asks)
        return {
            "version": STATE_VERSION,
            "problem": problem_to_dict(self.problem),
            "solver": self.solver_name,
            "solver_options": {k: _jsonable(a) for k, a in self.solver_options.items()},
            "seed": self.seed,
            "start_mm": [float(a) for a in self.start_mm],
            "first_probe_at_start": self.first_probe_at_start,
            "probes": probes,
            "asks": asks,
        }

    def save(self, path: str | Path) -> None:
        """Write the state to ``path`` atomically (temp file in the same folder, fsync, rename)."""
        self._write(Path(path), self.to_dict())

    @staticmethod
    def _check_state_path(path: str | Path) -> Path:
        path = Path(path)
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise PlannerError(f"state_path: {path}: folder {parent} does not exist")
        if path.is_dir():
            raise PlannerError(f"state_path: {path}: is a folder, expected a file path")
        return path

    def _write(self, path: Path, state: dict[str, Any]) -> None:
        data = json.dumps(state, separators=(",", ":"), allow_nan=False)
        try:
            fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        except OSError as exc:
            raise PlannerError(f"{path}: cannot write the planner state: {exc}") from None
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(data)
                fh.flush()
                if self.state_fsync:
                    os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException as exc:
            if os.path.exists(tmp):
                os.unlink(tmp)
            if isinstance(exc, OSError):
                raise PlannerError(f"{path}: cannot write the planner state: {exc}") from None
            raise

    @classmethod
    def load(cls, path: str | Path, state_path: str | Path | bool | None = True,
             state_fsync: bool = True, blas_threads: int | None = 1) -> Planner:
        """Resume a saved planner: the probes (and the asks before each) are replayed.

        Replaying the asks as well restores stateful solvers (LSE's intervals,
        the random solver's stream), so the resumed run continues exactly as
        the original would have. ``state_path=True`` keeps saving to ``path``;
        a path saves elsewhere; ``None``/``False`` stops saving.

        Raises :class:`PlannerError` naming the file and the key for an
        unreadable file, bad JSON, a wrong version or a missing or bad key.
        """
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise PlannerError(f"{path}: not a readable planner state: {exc}") from None
        planner = cls.from_dict(d, source=str(path), state_fsync=state_fsync, blas_threads=blas_threads)
        if state_path is True:
            planner.state_path = cls._check_state_path(path)
        elif state_path:
            planner.state_path = cls._check_state_path(state_path)
            planner.save(planner.state_path)
        return planner

    @classmethod
    def from_dict(cls, d: Any, source: str = "<state>", state_fsync: bool = True,
                  blas_threads: int | None = 1) -> Planner:
        """Rebuild a planner from :meth:`to_dict` data (validated; errors name ``source`` and the key)."""
        path = source
        if not isinstance(d, dict):
            raise PlannerError(f"{path}: expected a JSON object (a planner state), got {type(d).__name__}")
        for key in ("version", "problem", "solver", "seed", "start_mm", "probes"):
            if key not in d:
                raise PlannerError(f"{path}: {key}: missing (required)")
        if d["version"] != STATE_VERSION:
            raise PlannerError(f"{path}: version: expected {STATE_VERSION}, got {d['version']!r}")
        if not isinstance(d["problem"], dict):
            raise PlannerError(f"{path}: problem: expected an object, got {type(d['problem']).__name__}")
        if not isinstance(d["solver"], str):
            raise PlannerError(f"{path}: solver: expected a solver name, got {d['solver']!r}")
        opts = d.get("solver_options", {})
        if not isinstance(opts, dict):
            raise PlannerError(f"{path}: solver_options: expected an object, got {opts!r}")
        probes = d["probes"]
        if not isinstance(probes, list) or not all(
            isinstance(q, list) and len(q) == 3
            and all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in q)
            for q in probes
        ):
            raise PlannerError(f"{path}: probes: expected a list of [x_mm, y_mm, value]")
        asks = d.get("asks", [1] * len(probes))
        if (not isinstance(asks, list) or len(asks) != len(probes)
                or not all(isinstance(a, int) and not isinstance(a, bool) and a >= 0 for a in asks)):
            raise PlannerError(f"{path}: asks: expected {len(probes)} integers >= 0 (one per probe)")
        fpas = d.get("first_probe_at_start", True)
        if not isinstance(fpas, bool):
            raise PlannerError(f"{path}: first_probe_at_start: expected true or false, got {fpas!r}")
        try:
            problem = problem_from_dict(d["problem"], source=f"{path}: problem")
        except ProblemError as exc:
            raise PlannerError(str(exc)) from None
        reserved = sorted(set(opts) & {"problem", "solver", "seed", "start_mm", "state_path", "first_probe_at_start",
                                       "state_fsync", "blas_threads"})
        if reserved:
            raise PlannerError(f"{path}: solver_options: {reserved[0]!r} is not a solver option")
        try:
            planner = cls(problem, d["solver"], seed=d["seed"], start_mm=d["start_mm"],
                          first_probe_at_start=fpas, state_fsync=state_fsync,
                          blas_threads=blas_threads, **opts)
        except (PlannerError, SolverError, ProblemError) as exc:
            raise PlannerError(f"{path}: {exc}") from None
        for i, ((x, y, v), a) in enumerate(zip(probes, asks)):
            for _ in range(a):
                planner.ask()
            try:
                planner.tell((x, y), v)
            except PlannerError as exc:
                raise PlannerError(f"{path}: probes[{i}]: {exc}") from None
        return planner


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    if isinstance(v, (list, tuple)):
        return [_jsonable(a) for a in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(a) for k, a in v.items()}
    return str(v)
