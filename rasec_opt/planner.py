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

Polarity, the map and the estimate: :mod:`rasec_opt.planner_map`; the state file, resume and
replay: :mod:`rasec_opt.replay` and :mod:`rasec_opt.session`.
"""

from __future__ import annotations

import math
import numbers
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from .acquisition import StepState
from .gp import GridGP
from .limits import Limits
from .numerics import blas_threads
from .one_caller import OneCaller
from .planner_map import MAX_ABS_VALUE, Estimate, MapMixin, Step
from .presets import Preset, load_preset
from .problem import SOFT_WHEN, Problem, ProblemError
from .replay import SessionMixin, build_solver, coerce_problem, jsonable
from .robots import rotation_deg
from .screen import OUTLIER_MODES, Screen
from .screened import ScreeningMixin
from .session import MAX_ASKS_PER_PROBE, STATE_VERSION, PlannerError, StateFile
from .solvers import Proposal, Solver, SolverContext
from .solvers.base import stay_proposal

__all__ = ["MAX_ABS_VALUE", "STATE_VERSION", "Estimate", "Planner", "PlannerError", "ProblemError", "Step"]


class Planner(SessionMixin, ScreeningMixin, MapMixin):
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
        the stay move; once the travel budget is spent, the planner re-probes
        where the probe stands (``fallback = "budget_spent"``), and once the
        rotation budget is, only moves that keep the base angle remain.
    solver_options : dict, optional
        Options for the solver by name (``{"theta": 0.3, "K_d": 0.1}``; see
        ``docs/solvers.md`` or ``rasec-opt solvers NAME``).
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
        self._caller = OneCaller()
        for key, v in (("overwrite", overwrite), ("first_probe_at_start", first_probe_at_start),
                       ("state_fsync", state_fsync)):
            if not isinstance(v, (bool, np.bool_)):
                raise PlannerError(f"{key}: expected True or False, got {v!r}")
        if state_path is not None and not isinstance(state_path, (str, os.PathLike)):
            raise PlannerError(f"state_path: expected a file path (str or Path) or None, got {state_path!r}")
        self.problem = coerce_problem(problem)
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
        if outliers is not None and (not isinstance(outliers, str) or outliers not in OUTLIER_MODES):
            raise PlannerError(f"outliers: expected one of {list(OUTLIER_MODES)}, got {outliers!r}")
        if outliers is not None and outliers != self.problem.model.outliers:
            self.problem = self.problem.with_overrides(model={"outliers": outliers})
        self.screen = Screen() if self.problem.model.outliers == "reprobe" else None
        if soft_when is not None:
            if not isinstance(soft_when, str) or soft_when not in SOFT_WHEN:
                raise PlannerError(f"soft_when: expected 'high' or 'low', got {soft_when!r}")
            if soft_when != self.problem.model.soft_when:
                try:
                    self.problem = self.problem.with_overrides(model={"soft_when": soft_when})
                except ProblemError as exc:
                    raise PlannerError(f"soft_when: {exc}") from None
        #: +1 (soft reads high) or -1 (soft reads low): readings x sign = softness orientation
        self._sign = -1.0 if self.problem.model.soft_when == "low" else 1.0
        budgets = {}
        for key, v in (("total_travel_mm", total_travel_mm), ("total_base_rotation_deg", total_base_rotation_deg)):
            if v is not None:
                if isinstance(v, bool) or not isinstance(v, numbers.Real) or math.isnan(v) or not v > 0:
                    raise PlannerError(f"{key}: expected a positive number (or None: the problem's), got {v!r}")
                budgets[key] = float(v)
        if budgets:
            self.problem = self.problem.with_overrides(constraints=budgets)
        self.limits: Limits = self.problem.constraints
        if blas_threads is not None and (isinstance(blas_threads, bool) or not isinstance(blas_threads, int)
                                         or blas_threads < 1):
            raise PlannerError(f"blas_threads: expected a positive integer or None, got {blas_threads!r}")
        self.blas_threads = blas_threads
        self.state_fsync = bool(state_fsync)
        p = self.problem
        if p.model.level != "adaptive":
            p.fixed_level()  # a phantom-less problem with level = "fixed" fails here, not at the first ask
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise PlannerError(f"seed: expected an integer >= 0, got {seed!r}")
        self.seed = int(seed)
        self.solver, self.solver_name = build_solver(solver, preset_options, solver_options, options, p)
        #: every option of the solver (the state file rebuilds the same solver from it)
        self.solver_options = self.solver.options()
        ss = np.random.SeedSequence(self.seed)
        start_rng, solver_rng = (np.random.default_rng(s) for s in ss.spawn(2))
        self.grid = p.grid
        self.gp = GridGP(p.kernel(), self.grid, noise_std=p.model.noise_std, prior_mean=0.0)
        self._grid_base = p.grid_base_angle_deg
        if start_mm is None:
            start_mm = p.robot_config.start_mm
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
        level = "adaptive" if p.model.level == "adaptive" else self.level()
        self.solver.reset(SolverContext(p.workspace, p.robot, self.gp.kernel, level, p.n_probes, p.model.outliers),
                          solver_rng)
        self.steps: list[Step] = []
        self.travel_mm = 0.0
        self.rotation_deg = 0.0
        self._pending: Proposal | None = None
        self._obs_x: list[np.ndarray] = []   # every told point, and its reading in softness orientation
        self._obs_v: list[float] = []
        self._status: list[str] = []         # map | suspect | rejected | alone | beyond | early (see _screen_tell)
        self._confirmed: list[bool] = []     # re-probed and agreed: never left out
        self._plain: list[bool] = []         # not suspect on its own when told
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
        return self.problem.model.soft_when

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
            max_step_mm=p.constraints.max_step_mm,
            max_base_rotation_deg=p.constraints.max_base_rotation_deg,
            rng=self._rng,
            spacing_mm=p.workspace.spacing_mm,
            shape=p.workspace.shape,
            prev_joints_deg=self._joints,
            robot=p.robot,
            travel_left_mm=self.travel_left_mm,
            rotation_left_deg=self.rotation_left_deg,
            probes_left=max(1, p.n_probes - self.n),
            doubtful=None if self.screen is None else self._doubtful(),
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
        once the travel budget is spent (no move but the stay is left), a
        constrained solver is not asked at all (``fallback = "budget_spent"``);
        with only the rotation budget spent it is asked and plans with no
        rotation left (:attr:`StepState.rotation_limit_deg` 0), so it may
        still move where the base angle stays. An unconstrained solver's proposal is
        returned as it is, flagged, and its violations are counted.
        At most ``MAX_ASKS_PER_PROBE`` (1000) asks precede a tell (a state file replays them all).
        One caller at a time: a second thread calling while another is inside gets :class:`PlannerError`.
        """
        with self._caller.enter("ask"):
            return self._ask()

    def _ask(self) -> Proposal:
        if self._asks >= MAX_ASKS_PER_PROBE:
            raise PlannerError(f"ask: {self._asks} asks since the last tell, the most a session records; "
                               "tell the probe made before asking again")
        t0 = time.perf_counter()
        constrained = bool(getattr(self.solver, "constrained", False))
        spent = self.limits.spent(self.travel_mm, self.rotation_deg)
        if self._suspect:
            prop = self._reprobe_proposal()
        elif self.n == 0 and self.first_probe_at_start:
            prop = self._start_proposal()
        elif constrained and self.limits.no_move_left(self.travel_mm, self.rotation_deg):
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

    def tell(self, point_mm: Any, value: Any) -> None:
        """Record a probe at ``point_mm`` (2,) mm measuring ``value`` (softness).

        ``point_mm`` is the point actually probed: it may differ from the
        proposal and need not be a grid point. Duplicate probes are fine.
        Rejects a non-finite value, a wrong shape or type, or a point outside
        the workspace (or out of the robot's reach) with :class:`PlannerError`,
        leaving the planner — and its state file — unchanged. One caller at a time: a second
        thread calling while another is inside gets :class:`PlannerError` and changes nothing.
        """
        with self._caller.enter("tell"):
            self._tell(point_mm, value)

    def _tell(self, point_mm: Any, value: Any) -> None:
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
        snap = self._screen_snapshot() if self.screen is not None else None
        try:
            with blas_threads(self.blas_threads):
                if self.screen is None:
                    self.gp.add(x, self._sign * v)  # raises GPNumericalError before changing the GP
                    screened = ""
                else:
                    screened = self._screen_tell(x, self._sign * v)
        except Exception:
            if snap is not None:   # the screen may have changed its records and the map before failing
                self._screen_restore(snap)
            if self.state_path is not None:
                self._write_state(self.to_dict())
            raise
        d = float(np.hypot(*(x - self._pos)))
        rot = float(rotation_deg(self._base, b))
        prop = self._pending
        info: dict[str, Any] = {}
        if prop is not None:
            info = {k: jsonable(v_) for k, v_ in prop.diagnostics.items()}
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
        if self.screen is not None:
            self._sync_probed()  # a point whose readings the map leaves out may be probed again
        self._pending = None
