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

Polarity: a softness sensor reads high on soft tissue, a hardness sensor low
(``[model] soft_when = "low"`` or ``Planner(..., soft_when="low")``). The
planner turns each reading into softness orientation once, at ``tell``
(multiplying by −1 for ``"low"``), so the GP, the level, the prior mean, every
solver's scores and band models and the incision zones all work on "higher is
softer"; :meth:`Planner.estimate`, :meth:`Planner.level`, the recorded steps
and the state file speak the sensor's own units again.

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

import math
import numbers
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .acquisition import StepState
from .gp import GridGP
from .incision import Incision, incision_zones, soft_probability
from .limits import Limits
from .numerics import blas_threads
from .presets import Preset, load_preset
from .problem import SOFT_WHEN, Problem, ProblemError, load_problem, problem_from_dict, problem_to_dict
from .robots import rotation_deg
from .screen import OUTLIER_MODES, Screen, half_contrast
from .solvers import Proposal, Solver, SolverContext, SolverError, make_solver
from .session import STATE_VERSION, PlannerError, StateFile, check_state
from .solvers.base import stay_proposal

__all__ = ["STATE_VERSION", "Estimate", "Planner", "PlannerError", "ProblemError", "Step"]

_ON_GRID_MM = 1e-9


@dataclass
class Estimate:
    """The current map on the grid.

    ``mu``, ``sigma`` (N,): posterior mean and std, in the sensor's units;
    ``level`` the level h; ``mask`` (N,) the estimated soft region — {μ ≥ h}
    for ``soft_when = "high"``, {μ ≤ h} for ``"low"``; ``p_soft`` (N,) the
    posterior probability that a point is soft, Φ(±(μ − h)/σ);
    ``shape`` (ny, nx) to reshape grid arrays (row = y); ``incision`` the
    ranked soft zones and the recommended cut (see
    :func:`rasec_opt.incision.incision_zones`); ``source`` what produced ``mu``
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
    soft_when: str = "high"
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
    solver : str or Solver, optional
        A registered solver name (``rasec_opt.solver_names()``) or an instance
        of a registered solver class (default ``"rasec"``).
    preset : str or Preset, optional
        A solver preset (``solvers/NAME.toml``, a path, or a
        :class:`~rasec_opt.presets.Preset`): its solver, options and problem
        overrides (limits, robot, kernel), exactly as ``rasec-opt bench``
        applies them. Give ``solver`` or ``preset``, not both; keyword
        ``solver_options`` replace the preset's options of the same name.
    seed : int
        Seeds the start position (when ``start_mm = "random"``) and the solver.
    start_mm : (x, y), optional
        Where the probe is before the first step (mm; overrides the problem).
    state_path : path, optional
        Keep the state in this JSON file: written at construction and before
        every ``tell`` takes effect (atomically). Resume with :meth:`load`.
        The planner locks the file while it lives (:meth:`close` releases it).
    overwrite : bool
        Allow ``state_path`` to name an existing file, replacing the session
        in it (default False: a :class:`PlannerError` says to use :meth:`load`).
    outliers : "reprobe", "off" or None
        Outlier screening (overrides the problem's ``model.outliers``; see
        :mod:`rasec_opt.screen`): ``"reprobe"`` re-probes (stay move) a
        reading that contradicts the map and leaves out of the map single
        readings their neighbours contradict; ``"off"`` uses every reading.
    soft_when : "high", "low" or None
        The sensor's polarity (overrides the problem's ``model.soft_when``):
        ``"high"`` when soft tissue reads high (softness), ``"low"`` when it
        reads low (hardness, e.g. a stiffness sensor).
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
    total_travel_mm, total_base_rotation_deg : float, optional
        Episode budgets (override the problem's ``[constraints]``): the travel
        and base rotation summed over the whole session. Hard limits like M and
        N: a constrained solver's proposal that would break one is replaced by
        the stay move; once a budget is spent, the planner re-probes where the
        probe stands (``fallback = "budget_spent"``).
    solver_options : dict, optional
        Options for the solver by name (``{"theta": 0.3, "K_d": 0.1}``; see
        ``docs/solvers.md`` or ``rasec-opt run --help``).
    **options
        Shorthand for ``solver_options``: ``Planner(p, "rasec", theta=0.3)``.
        Planner parameters always bind to the planner; an option given both
        ways is an error.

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
        solver: str | Solver | None = None,
        seed: int = 0,
        start_mm: tuple[float, float] | None = None,
        state_path: str | Path | None = None,
        overwrite: bool = False,
        first_probe_at_start: bool = True,
        state_fsync: bool = True,
        blas_threads: int | None = 1,
        soft_when: str | None = None,
        preset: str | Path | Preset | None = None,
        total_travel_mm: float | None = None,
        total_base_rotation_deg: float | None = None,
        outliers: str | None = None,
        solver_options: dict[str, Any] | None = None,
        **options: Any,
    ):
        self.problem = _coerce_problem(problem)
        self.preset = None
        preset_options: dict[str, Any] = {}
        if preset is not None:
            if solver is not None:
                raise PlannerError(f"solver, preset: give one of them, got solver={solver!r} and preset={preset!r}")
            pr = preset if isinstance(preset, Preset) else load_preset(preset)
            self.problem = pr.apply(self.problem)
            solver, preset_options = pr.solver, dict(pr.options)
            self.preset = pr.name
        elif solver is None:
            solver = "rasec"
        if outliers is not None and outliers != self.problem.outliers:
            if outliers not in OUTLIER_MODES:
                raise PlannerError(f"outliers: expected one of {list(OUTLIER_MODES)}, got {outliers!r}")
            self.problem = self.problem.with_overrides(outliers=outliers)
        self.screen = Screen() if self.problem.outliers == "reprobe" else None
        if soft_when is not None:
            if soft_when not in SOFT_WHEN:
                raise PlannerError(f"soft_when: expected 'high' or 'low', got {soft_when!r}")
            if soft_when != self.problem.soft_when:
                try:
                    self.problem = self.problem.with_overrides(soft_when=soft_when)
                except ProblemError as exc:
                    raise PlannerError(f"soft_when: {exc}") from None
        #: +1 (soft reads high) or -1 (soft reads low): readings x sign = softness orientation
        self._sign = -1.0 if self.problem.soft_when == "low" else 1.0
        budgets = {}
        for key, v in (("total_travel_mm", total_travel_mm), ("total_base_rotation_deg", total_base_rotation_deg)):
            if v is not None:
                if isinstance(v, bool) or not isinstance(v, numbers.Real) or math.isnan(v) or not v > 0:
                    raise PlannerError(f"{key}: expected a positive number (or None: the problem's), got {v!r}")
                budgets[key] = float(v)
        if budgets:
            self.problem = self.problem.with_overrides(**budgets)
        self.limits = Limits.of(self.problem)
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
        if solver_options is not None and not isinstance(solver_options, dict):
            raise PlannerError(f"solver_options: expected a dict of solver options, got {solver_options!r}")
        both = sorted(set(solver_options or {}) & set(options))
        if both:
            raise PlannerError(f"{both[0]}: given both in solver_options and as a keyword; give it once")
        opts = {**preset_options, **(solver_options or {}), **options}
        if isinstance(solver, str):
            self.solver = make_solver(solver, **opts)
            self.solver_name = solver
        elif isinstance(solver, Solver):
            if opts:
                raise PlannerError("solver_options: pass options to the solver instance, not to Planner")
            self.solver = solver
            self.solver_name = solver.name
        else:
            raise PlannerError(f"solver: expected a solver name or a Solver, got {type(solver).__name__}")
        #: every option of the solver (the state file rebuilds the same solver from it)
        self.solver_options = self.solver.options()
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
        level = "adaptive" if p.level == "adaptive" else self.level()
        self.solver.reset(SolverContext(p.workspace, p.robot, self.gp.kernel, level, p.n_probes), solver_rng)
        self.steps: list[Step] = []
        self.travel_mm = 0.0
        self.rotation_deg = 0.0
        self._pending: Proposal | None = None
        self._obs_x: list[np.ndarray] = []   # every told point, and its reading in softness orientation
        self._obs_v: list[float] = []
        self._status: list[str] = []         # map | suspect | rejected | alone (see _screen_tell)
        self._confirmed: list[bool] = []     # re-probed and agreed: never left out
        self._suspect: list[int] = []        # readings of the point being re-probed
        self._suspect_why = ""
        self._asks = 0               # ask() calls since the last tell
        self._asks_per_probe: list[int] = []
        self.first_probe_at_start = bool(first_probe_at_start)
        self.state_path: Path | None = None
        self._file: StateFile | None = None
        if state_path is not None:
            self._attach(StateFile(state_path, fsync=self.state_fsync), overwrite)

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

    @property
    def soft_when(self) -> str:
        """The sensor's polarity: ``"high"`` (soft reads high) or ``"low"`` (soft reads low)."""
        return self.problem.soft_when

    def level(self) -> float:
        """The level h now, in the sensor's units: a number, the phantom's (λ+γ)/2 (fixed),
        or the mid-range of the data (adaptive)."""
        return self._sign * self._level()

    @property
    def prior_mean(self) -> float:
        """The GP's prior mean now, in the sensor's units."""
        self._sync_prior(self._level())
        return self._sign * self.gp.prior_mean

    def _level(self) -> float:
        """The level in softness orientation (what the GP and the solvers see)."""
        p = self.problem
        if p.level == "adaptive":
            y = self.gp.y
            if len(y) >= 2 and y.max() > y.min():
                return float(0.5 * (y.max() + y.min()))
            if len(y):
                return float(y[0])
            return self._sign * float(p.prior_mean) if isinstance(p.prior_mean, (int, float)) else 0.0
        return self._sign * p.fixed_level()

    def _sync_prior(self, h: float) -> None:
        pm = self.problem.prior_mean
        self.gp.set_prior_mean(h if pm == "level" else self._sign * float(pm))

    def violations(self) -> dict[str, float]:
        """Steps over M or N, steps past a budget, and the worst excesses (mm, deg); see
        :meth:`rasec_opt.limits.Limits.violations`."""
        return self.limits.violations([s.travel_mm for s in self.steps], [s.rotation_deg for s in self.steps])

    @property
    def travel_left_mm(self) -> float:
        """What is left of the travel budget (``inf``: none; may be < 0 after a told over-budget move)."""
        return self.limits.left(self.travel_mm, self.rotation_deg)[0]

    @property
    def rotation_left_deg(self) -> float:
        """What is left of the base-rotation budget (``inf``: none)."""
        return self.limits.left(self.travel_mm, self.rotation_deg)[1]

    # ------------------------------------------------------------- ask/tell
    def state(self) -> StepState:
        """The solver's view of the current step (softness orientation: soft is high)."""
        h = self._level()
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
            travel_left_mm=self.travel_left_mm,
            rotation_left_deg=self.rotation_left_deg,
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

        Every proposal is checked against M, N and the episode budgets here:
        ``feasible`` is true only when it satisfies all of them. A constrained
        solver's (``Solver.constrained``) infeasible proposal is replaced by
        the stay move — re-probe exactly where the probe is — with ``fallback
        = "guard"`` and the replaced proposal in ``diagnostics["guard"]``;
        once a budget is spent, a constrained solver is not asked at all
        (``fallback = "budget_spent"``). An unconstrained solver's proposal is
        returned as it is, flagged, and its violations are counted.
        """
        t0 = time.perf_counter()
        constrained = bool(getattr(self.solver, "constrained", False))
        spent = self.limits.spent(self.travel_mm, self.rotation_deg)
        if self._suspect:
            prop = self._reprobe_proposal()
        elif self.n == 0 and self.first_probe_at_start:
            prop = self._start_proposal()
        elif constrained and spent:
            prop = stay_proposal(self.state(), "budget_spent", budget_spent=spent)
        else:
            with blas_threads(self.blas_threads):
                prop = self.solver.propose(self.state())
        self._asks += 1
        x, b = self._place(prop)
        d = float(np.hypot(*(x - self._pos)))
        rot = float(rotation_deg(self._base, b))
        broken = self.limits.broken(d, rot, self.travel_mm, self.rotation_deg)
        if broken and constrained:
            replaced = {"point_mm": [float(a) for a in x], "index": prop.index, "travel_mm": d,
                        "rotation_deg": rot, "broken": broken, "fallback": prop.fallback,
                        "objective": float(prop.objective)}
            prop = stay_proposal(self.state(), "guard", guard=replaced)
            x, b = self._place(prop)
            d, rot, broken = 0.0, 0.0, []
        prop.feasible = not broken
        if broken:
            prop.diagnostics["broken"] = broken
        prop.diagnostics.setdefault("time_ms", 1e3 * (time.perf_counter() - t0))
        prop.diagnostics["travel_mm"] = d
        prop.diagnostics["rotation_deg"] = rot
        prop.diagnostics["ask_ms"] = 1e3 * (time.perf_counter() - t0)
        self._pending = prop
        return prop

    def _place(self, prop: Proposal) -> tuple[np.ndarray, float]:
        """The proposal's point and base angle; fills in its joints when the robot has them."""
        x = np.asarray(prop.point_mm, dtype=float)
        if np.array_equal(x, self._pos):  # staying: the pose is the current one, exactly
            if prop.joints_deg is None and self._joints is not None:
                prop.joints_deg = np.asarray(self._joints, dtype=float).copy()
            return x, self._base
        if prop.index is not None:
            if prop.joints_deg is None:
                prop.joints_deg = self._grid_joints(prop.index)
            return x, float(self._grid_base[prop.index])
        return x, float(np.asarray(self.problem.robot.base_angle_deg(x[None, :]))[0])

    def _start_proposal(self) -> Proposal:
        """The first probe is made where the probe starts: there is nothing to plan yet."""
        i = self._grid_index(self.start_mm)
        return Proposal(self.start_mm.copy(), i, 0.0, True,
                        joints_deg=None if self._joints is None else self._joints.copy(),
                        diagnostics={"initial": True})

    def _reprobe_proposal(self) -> Proposal:
        """The stay move: probe the suspect reading's point again (no travel, no rotation)."""
        return Proposal(self._pos.copy(), self._grid_index(self._pos), 0.0, True,
                        joints_deg=None if self._joints is None else self._joints.copy(),
                        diagnostics={"reprobe": True, "reason": self._suspect_why})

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
            self._write_state(self.to_dict(extra_probe=(x, v)))
        try:
            with blas_threads(self.blas_threads):
                if self.screen is None:
                    self.gp.add(x, self._sign * v)  # raises GPNumericalError before changing the GP
                    screened = ""
                else:
                    screened = self._screen_tell(x, self._sign * v)
        except Exception:
            if self.state_path is not None:
                self._write_state(self.to_dict())
            raise
        d = float(np.hypot(*(x - self._pos)))
        rot = float(rotation_deg(self._base, b))
        prop = self._pending
        info: dict[str, Any] = {}
        if prop is not None:
            info = {k: _jsonable(v_) for k, v_ in prop.diagnostics.items()}
            info["objective"] = float(prop.objective)
            info["proposed_mm"] = [float(a) for a in prop.point_mm]
            info["feasible"] = bool(prop.feasible)
            info["fallback"] = prop.fallback
        if screened:
            info["screen"] = screened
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

    # ------------------------------------------------------------ screening
    @property
    def left_out(self) -> np.ndarray:
        """Indices of the told readings the map does not use now (see the ``outliers`` option)."""
        return np.flatnonzero([st != "map" for st in self._status])

    def _rebuild_map(self) -> None:
        use = np.asarray([st == "map" for st in self._status], dtype=bool)
        X = np.asarray(self._obs_x, dtype=float).reshape(-1, 2)[use]
        self.gp.reset_data(X, np.asarray(self._obs_v, dtype=float)[use])

    def _screen_tell(self, x: np.ndarray, v: float) -> str:
        """Screen one reading (softness orientation) into the map; returns the verdict ('' if plain).

        Status of each reading: "map" (used), "suspect" (waiting for its
        re-probe), "rejected" (outvoted by its re-probes), "alone" (left out:
        its neighbours contradict it; may be taken back).
        """
        sc = self.screen
        h = self._level()
        self._sync_prior(h)
        i = len(self._obs_v)
        verdict, new_status = "", "map"
        add: list[int] = []
        confirmed = False
        group = self._suspect
        if group and np.array_equal(x, self._obs_x[group[0]]):
            vals = [self._obs_v[j] for j in group] + [v]
            use = sc.resolve(vals, h, half_contrast(self.gp.y, h), sc.suspect(self.gp, x, v, h) is None)
            if use is None:
                verdict, new_status = "reprobe: disagrees, probe again", "suspect"
                group = group + [i]
            else:
                add = [j for j, u in zip(group + [i], use) if u]
                confirmed = len(add) >= 2
                verdict = f"reprobe: {len(add)} of {len(use)} readings used"
                new_status = "map" if i in add else "rejected"
                for j, u in zip(group, use):
                    self._status[j] = "map" if u else "rejected"
                group = []
        else:
            add = list(group)  # the re-probe was not made: use the suspect reading after all
            for j in group:
                self._status[j] = "map"
            last = self._obs_v[-1] if self._obs_v and not np.array_equal(self._obs_x[-1], x) else None
            why = sc.suspect(self.gp, x, v, h, last)
            if why:
                verdict, new_status, self._suspect_why = f"suspect: {why}", "suspect", why
                group = [i]
            else:
                add.append(i)
                group = []
        for j in add:
            xj, vj = (x, v) if j == i else (self._obs_x[j], self._obs_v[j])
            self.gp.add(xj, vj)
        self._obs_x.append(x.copy())
        self._obs_v.append(float(v))
        self._status.append(new_status)
        self._confirmed.append(False)
        for j in add:
            self._confirmed[j] = confirmed
        self._suspect = group
        if add:
            self._recheck()
        return verdict

    def _flush_suspect(self) -> None:
        """Use a suspect reading whose re-probe will not come (the end of a recorded session)."""
        if self._suspect:
            for j in self._suspect:
                self._status[j] = "map"
                self.gp.add(self._obs_x[j], self._obs_v[j])
            self._suspect = []
            self._recheck()

    def _recheck(self) -> None:
        """Leave out single readings their neighbours contradict; take back those no longer contradicted."""
        sc = self.screen
        alone = [j for j, st in enumerate(self._status) if st == "alone"]
        h = self._level()
        self._sync_prior(h)
        c = half_contrast(self.gp.y, h)
        if alone and c > 0:
            mu, sd = self.gp.predict(np.asarray([self._obs_x[j] for j in alone]))
            back = [j for j, m, d in zip(alone, mu, sd)
                    if not ((self._obs_v[j] - h) * (m - h) < 0 and abs(m - h) >= sc.loo_confident * c
                            and d <= sc.loo_sigma * np.sqrt(self.gp.k0))]
            for j in back:
                self._status[j] = "map"
            if back:
                self._rebuild_map()
        for _ in range(3):
            idx = np.flatnonzero([st == "map" for st in self._status])
            h = self._level()
            self._sync_prior(h)
            bad = sc.loo_outliers(self.gp, h, np.asarray(self._confirmed, dtype=bool)[idx])
            if not len(bad):
                break
            self._status[int(idx[bad[0]])] = "alone"
            self._rebuild_map()

    def region_mean(self) -> tuple[np.ndarray, float]:
        """The map the region is read from (N,) and the level h, in the sensor's units.

        The GP mean, unless the solver keeps its own map (:meth:`Solver.estimate`).
        """
        mu, h, _ = self.region_map()
        return mu, h

    def region_map(self) -> tuple[np.ndarray, float, str]:
        """:meth:`region_mean` and what produced the map: ``"gp_mean"`` or ``"solver"``
        (a solver's own map that is missing, misshapen or not finite falls back to the GP mean)."""
        mu, h, source = self._region_map()
        return self._sign * mu, self._sign * h, source

    def _region_mean(self) -> tuple[np.ndarray, float]:
        """:meth:`region_mean` in softness orientation (the region is {μ ≥ h})."""
        mu, h, _ = self._region_map()
        return mu, h

    def _region_map(self) -> tuple[np.ndarray, float, str]:
        h = self._level()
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
        """The estimated soft region on the grid (N,), cheap (no incision)."""
        mu, h = self._region_mean()
        return mu >= h

    def estimate(self) -> Estimate:
        """Posterior mean and std on the grid (sensor's units), the soft region, P(soft) and the incision zones."""
        mu, h, source = self._region_map()
        sd = self.gp.std
        mask = mu >= h
        inc = incision_zones(mask, mu, sd, h, self.problem.workspace.axes)
        s = self._sign
        return Estimate(s * mu, sd, s * h, mask, self.problem.workspace.shape, inc,
                        soft_probability(mu, sd, h), self.soft_when, source)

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
        """Write the state to ``path`` atomically (temp file in the same folder, fsync, rename).

        Refused while another live planner holds ``path``; leftover temp files there are removed.
        """
        sf = StateFile(path, fsync=self.state_fsync)
        if self._file is not None and sf.path == self._file.path:
            self._write_state(self.to_dict())
            return
        sf.acquire()
        try:
            sf.clean_temps()
            sf.write(self.to_dict())
        finally:
            sf.release()

    def _attach(self, sf: StateFile, overwrite: bool) -> None:
        """Keep the state in ``sf`` from now on: refuse an existing session unless ``overwrite``, lock, write."""
        if sf.path.exists() and not overwrite:
            raise PlannerError(
                f"state_path: {sf.path}: a saved session is already there; resume it with "
                f"Planner.load({str(sf.path)!r}), or pass overwrite=True to replace it")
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

    def __enter__(self) -> Planner:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @classmethod
    def load(cls, path: str | Path, state_path: str | Path | bool | None = True,
             state_fsync: bool = True, blas_threads: int | None = 1, overwrite: bool = False) -> Planner:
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
        sf = StateFile(path, fsync=state_fsync)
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
                      soft_when: str | None = None, **kwargs: Any) -> Planner:
        """A planner told a recorded session's probes (no asks), for its map and incision.

        ``readings``: a CSV path (format in :mod:`rasec_opt.readings`), a
        :class:`~rasec_opt.readings.Readings`, or an (n x 3) array of x_mm,
        y_mm, value rows in the order probed. The probe starts at the first
        reading. ``solver`` picks the estimator: its own map when it keeps one
        (``lattice``, ``bands``), else the GP mean. Other keyword arguments go
        to :class:`Planner`. A bad row raises :class:`PlannerError` naming its
        line (CSV) or row index (array).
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
            a = _real_array(readings, "readings", "an (n x 3) array of x_mm, y_mm, value")
            if a.ndim != 2 or a.shape[1] != 3 or not len(a):
                raise PlannerError(f"readings: expected an (n x 3) array of x_mm, y_mm, value, got shape {a.shape}")
            pts, vals = a[:, :2], a[:, 2]
            where = [f"readings[{i}]" for i in range(len(a))]
        if not len(pts):
            raise PlannerError("readings: no probes")
        planner = cls(problem, solver, soft_when=soft_when, start_mm=_start_or_raise(pts[0], where[0], problem),
                      **kwargs)
        for x, v, w in zip(pts, vals, where):
            try:
                planner.tell(x, v)
            except PlannerError as exc:
                raise PlannerError(f"{w}: {str(exc).removeprefix('tell: ')}") from None
        planner._flush_suspect()
        return planner

    @classmethod
    def from_dict(cls, d: Any, source: str = "<state>", state_fsync: bool = True,
                  blas_threads: int | None = 1) -> Planner:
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
        return planner


def _start_or_raise(x: np.ndarray, where: str, problem: Any) -> tuple[float, float]:
    """The first reading's point as the start, or the one-line error that names its row."""
    p = _coerce_problem(problem)
    if not (np.all(np.isfinite(x)) and p.workspace.contains(np.asarray(x, dtype=float), tol_mm=1e-6)[0]):
        hx, hy = (s / 2 for s in p.workspace.size_mm)
        raise PlannerError(f"{where}: point_mm: {np.asarray(x).tolist()} mm is outside the workspace "
                           f"(|x| <= {hx:g}, |y| <= {hy:g} mm)")
    return float(x[0]), float(x[1])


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
