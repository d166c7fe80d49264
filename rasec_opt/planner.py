"""The ask/tell Planner: the one loop of the house.

A planner holds the GP, the solver, the robot's state (where the probe is, the
base angle, the energy spent) and the parts it is composed of: the sensor
(:class:`~rasec_opt.sensor.Sensor`), its screen object (which told readings
the map uses, :mod:`rasec_opt.screened`), the map
(:class:`~rasec_opt.planner_map.PlannerMap`) and the session
(:class:`~rasec_opt.replay.Session`: the state file). ``ask()`` proposes the
next probe; ``tell(point, value)`` records the probe actually made. The
simulator (:mod:`rasec_opt.episode`) and a user's robot loop drive this same
class::

    planner = Planner("paper_two_rings", solver="rasec", seed=0)
    for _ in range(60):
        proposal = planner.ask()
        value = my_robot.palpate(proposal.point_mm)   # caller owns the hardware
        planner.tell(proposal.point_mm, value)
    zone = planner.estimate().incision.best

With a real robot and no phantom, describe the workspace as a dict in the
problem-file schema (:mod:`rasec_opt.problem`), e.g.
``{"workspace": {"size_mm": [50, 50]}, "model": {"level": "adaptive"}}``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Self

import numpy as np

from . import replay
from .acquisition import StepState
from .gp import GridGP
from .limits import Limits
from .numerics import blas_threads
from .one_caller import OneCaller
from .planner_map import MAX_ABS_VALUE, Estimate, PlannerMap, Step
from .planner_setup import PlannerArgs, SessionOptions, settings_of
from .presets import Preset
from .problem import Problem, ProblemError
from .robots import rotation_deg
from .sensor import Sensor
from .session import MAX_ASKS_PER_PROBE, STATE_VERSION, PlannerError, StateFile, check_probe_count
from .solvers import Proposal, Solver, SolverContext
from .solvers.base import stay_proposal

__all__ = ["MAX_ABS_VALUE", "STATE_VERSION", "Estimate", "Planner", "PlannerError", "ProblemError", "SessionOptions", "Step"]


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
    seed : int
        Seeds the start position (when ``start_mm = "random"``) and the solver.
    preset : str or Preset, optional
        A solver preset (``solvers/NAME.toml``, a path, or a
        :class:`~rasec_opt.presets.Preset`): its solver, options and problem
        overrides (limits, robot, kernel), exactly as ``rasec-opt bench``
        applies them. Give ``solver`` or ``preset``, not both; keyword
        ``solver_options`` replace the preset's options of the same name.
    sensor : Sensor or dict, optional
        The readings model (:class:`~rasec_opt.sensor.Sensor`, or a dict of
        its keys): ``soft_when`` (``"high"``: soft tissue reads high;
        ``"low"``: it reads low, a hardness sensor), ``level``, ``noise_std``
        and ``outliers`` (``"reprobe"`` re-probes — stay move — a reading that
        contradicts the map and leaves out single readings their neighbours
        contradict; ``"off"`` uses every reading). Default: the problem's ``[model]``.
    limits : Limits or dict, optional
        The hard limits, whole or as keys to change (``{"total_travel_mm": 400}``):
        M, N and the episode budgets (travel and base rotation summed over the
        session). A constrained solver's proposal that would break one is
        replaced by the stay move; once the travel budget is spent, the planner
        re-probes where the probe stands (``fallback = "budget_spent"``), and once
        the rotation budget is, only moves that keep the base angle remain.
    session : SessionOptions, optional
        How the session starts, runs and is kept (:class:`SessionOptions`):
        ``state_path`` (keep the state in this JSON file, written atomically at
        construction and before every ``tell`` takes effect, locked while the
        planner lives; resume with :meth:`load`), ``overwrite`` (replace a
        session already there; default: refused), ``start_mm``,
        ``first_probe_at_start`` (the first ``ask()`` proposes the start:
        with no data every score is flat), ``state_fsync`` and ``blas_threads``.
    solver_options : dict, optional
        Options for the solver by name (``{"theta": 0.3, "K_d": 0.1}``; see
        ``docs/solvers.md`` or ``rasec-opt solvers NAME``).
    **options
        Shorthand for ``solver_options``: ``Planner(p, "rasec", theta=0.3)``;
        an option given both ways is an error. The keywords of earlier
        versions (``state_path``, ``start_mm``, ``soft_when``, ``outliers``,
        ``total_travel_mm``, ...) still work, with a ``FutureWarning``.

    Raises
    ------
    ProblemError, SolverError, PlannerError
        An invalid problem (e.g. no phantom and ``level = "fixed"``); an unknown
        solver or option; any other bad argument (seed, start point, state path).

    Examples
    --------
    >>> planner = Planner({"model": {"level": 0.5}, "robot": {"start_mm": [0, 0]}}, "grid_exact")
    >>> p = planner.ask()
    >>> planner.tell(p.point_mm, 0.2)
    >>> planner.n
    1
    """

    def __init__(self, problem: Problem | str | Path | dict, solver: str | Solver | None = None, seed: int = 0, *,
                 preset: str | Path | Preset | None = None, sensor: Sensor | dict | None = None,
                 limits: Limits | dict | None = None, session: SessionOptions | None = None,
                 solver_options: dict[str, Any] | None = None, **options: Any):
        self._caller = OneCaller()
        s = settings_of(PlannerArgs(problem, solver, seed, preset, sensor, limits, session, solver_options,
                                    dict(options)))
        self.problem, self.preset, self.seed, self.sensor = s.problem, s.preset, s.seed, s.sensor
        self.solver, self.solver_name = s.solver, s.solver_name
        #: every option of the solver (the state file rebuilds the same solver from it)
        self.solver_options = self.solver.options()
        run = s.session
        self.blas_threads, self.state_fsync = run.blas_threads, run.state_fsync
        self.first_probe_at_start = run.first_probe_at_start
        p = self.problem
        self.limits: Limits = p.constraints
        #: the robot model (travel, base angle, joints)
        self.robot = p.robot
        self._rng = s.rng
        self.grid = p.grid
        self.gp = GridGP(p.kernel(), self.grid, noise_std=p.model.noise_std, prior_mean=0.0)
        #: the map object: level, region, estimate, points and poses
        self.map = PlannerMap(p, self.gp, self.sensor, self.solver)
        #: the screen object: which told readings the map uses
        self.screen = self.sensor.new_screen(self.map)
        #: the session object: the state file, if one is kept
        self.session = replay.Session(fsync=self.state_fsync)
        self.start_mm = s.start
        self._pos = s.start.copy()
        self._base, self._joints = self.map.pose_at(s.start)
        self._probed = np.zeros(len(self.grid), dtype=bool)
        level = "adaptive" if p.model.level == "adaptive" else self.level()
        self.solver.reset(SolverContext(p.workspace, self.robot, self.gp.kernel, level, p.n_probes,
                                        contacts_can_fail=self.sensor.contacts_can_fail), self._rng)
        self.steps: list[Step] = []
        self.travel_mm = 0.0
        self.rotation_deg = 0.0
        self._pending: Proposal | None = None
        self._asks = 0               # ask() calls since the last tell
        self._asks_per_probe: list[int] = []
        self._flushed: int | None = None  # after how many probes a suspect whose re-probe never came was used
        if run.state_path is not None:
            self.session.attach(StateFile(run.state_path, fsync=self.state_fsync), run.overwrite, self.to_dict())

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
        return self.sensor.soft_when

    @property
    def state_path(self) -> Path | None:
        """The state file this planner keeps (None: none)."""
        return self.session.path

    @property
    def left_out(self) -> np.ndarray:
        """Indices of the told readings the map does not use now (see the sensor's ``outliers``)."""
        return self.screen.left_out

    @property
    def prior_mean(self) -> float:
        """The GP's prior mean now, in the sensor's units."""
        return self.map.prior_mean()

    @property
    def travel_left_mm(self) -> float:
        """What is left of the travel budget (``inf``: none; may be < 0 after a told over-budget move)."""
        return self.limits.left(self.travel_mm, self.rotation_deg)[0]

    @property
    def rotation_left_deg(self) -> float:
        """What is left of the base-rotation budget (``inf``: none)."""
        return self.limits.left(self.travel_mm, self.rotation_deg)[1]

    def violations(self) -> dict[str, float]:
        """Steps over M or N, steps past a budget, and the worst excesses (mm, deg); see
        :meth:`rasec_opt.limits.Limits.violations`."""
        return self.limits.violations([s.travel_mm for s in self.steps], [s.rotation_deg for s in self.steps])

    # ------------------------------------------------------------------ map
    def level(self) -> float:
        """The level h now, in the sensor's units: a number, the phantom's (λ+γ)/2 (fixed),
        or the mid-range of the data (adaptive)."""
        return self.map.level()

    def region_map(self) -> tuple[np.ndarray, float, str]:
        """:meth:`region_mean` and what produced the map: ``"gp_mean"`` or ``"solver"``
        (:meth:`Solver.estimate`; a missing, misshapen or non-finite one falls back to the GP mean)."""
        mu, h, source = self.map.region_map(self.state, self.n)
        return self.sensor.reading(mu), self.sensor.reading(h), source

    def region_mean(self) -> tuple[np.ndarray, float]:
        """The map the region is read from (N,) and the level h, in the sensor's units."""
        mu, h, _ = self.region_map()
        return mu, h

    def region_mask(self) -> np.ndarray:
        """The estimated soft region on the grid (N,), cheap (no incision)."""
        mu, h, _ = self.map.region_map(self.state, self.n)
        return mu >= h

    def estimate(self) -> Estimate:
        """Posterior mean and std on the grid (sensor's units), the soft region, P(soft) and the incision zones."""
        with self._caller.enter("estimate"):
            return self.map.estimate(self.state, self.n)

    # ------------------------------------------------------------- ask/tell
    def state(self) -> StepState:
        """The solver's view of the current step (softness orientation: soft is high)."""
        h = self.map.level_soft()
        self.map.sync_prior(h)
        p = self.problem
        return StepState(
            grid=self.grid, mu=self.gp.mean, sigma=self.gp.std, level=h, prev_mm=self._pos,
            prev_base_deg=self._base, grid_base_deg=self.map.grid_base, probed=self._probed, gp=self.gp,
            t=self.n, max_step_mm=p.constraints.max_step_mm,
            max_base_rotation_deg=p.constraints.max_base_rotation_deg, rng=self._rng,
            spacing_mm=p.workspace.spacing_mm, shape=p.workspace.shape, prev_joints_deg=self._joints,
            robot=self.robot, travel_left_mm=self.travel_left_mm, rotation_left_deg=self.rotation_left_deg,
            probes_left=max(1, p.n_probes - self.n), doubtful=self.screen.doubtful(),
        )

    def ask(self) -> Proposal:
        """Propose the next probe.

        Returns a :class:`~rasec_opt.solvers.Proposal`: ``point_mm`` (2,), ``index`` (grid index
        or None), ``joints_deg`` (6,) when the robot model has joints, ``objective``,
        ``feasible`` and ``diagnostics`` (``ask_ms``, ``travel_mm``, ``rotation_deg`` of the
        move, and the solver's own). The map does not change; call :meth:`tell` with the point
        actually probed. Asking again without a tell is allowed (a stateful solver's stream
        advances; a resumed session replays it); at most ``MAX_ASKS_PER_PROBE`` (1000) asks
        precede a tell.

        Every proposal is checked against M, N and the episode budgets here: ``feasible`` is
        true only when it satisfies all of them. A constrained solver's
        (``Solver.constrained``) infeasible proposal is replaced by the stay move — re-probe
        exactly where the probe is — with ``fallback = "guard"`` and the replaced proposal in
        ``diagnostics["guard"]``; once the travel budget is spent (no move but the stay is
        left), a constrained solver is not asked at all (``fallback = "budget_spent"``); with
        only the rotation budget spent it is asked and plans with no rotation left
        (:attr:`StepState.rotation_limit_deg` 0), so it may still move where the base angle
        stays. An unconstrained solver's proposal is returned as it is, flagged, and its
        violations are counted. One caller at a time: a second thread calling while another
        is inside gets :class:`PlannerError`.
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
        reprobe = self.screen.reprobe_reason
        if reprobe is not None:  # the stay move: probe the suspect reading's point again
            prop = self.map.here(self._pos, self._joints, {"reprobe": True, "reason": reprobe})
        elif self.n == 0 and self.first_probe_at_start:  # nothing to plan yet: probe where the probe starts
            prop = self.map.here(self.start_mm, self._joints, {"initial": True})
        elif constrained and self.limits.no_move_left(self.travel_mm, self.rotation_deg):
            prop = stay_proposal(self.state(), "budget_spent", budget_spent=spent)
        else:
            with blas_threads(self.blas_threads):
                prop = self.solver.propose(self.state())
        self._asks += 1
        x, b = self.map.place(prop, self._pos, self._base, self._joints)
        d = float(np.hypot(*(x - self._pos)))
        rot = float(rotation_deg(self._base, b))
        broken = self.limits.broken(d, rot, self.travel_mm, self.rotation_deg)
        if broken and constrained:
            replaced = {"point_mm": [float(a) for a in x], "index": prop.index, "travel_mm": d,
                        "rotation_deg": rot, "broken": broken, "fallback": prop.fallback,
                        "objective": float(prop.objective)}
            prop = stay_proposal(self.state(), "guard", guard=replaced)
            x, b = self.map.place(prop, self._pos, self._base, self._joints)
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

    def tell(self, point_mm: Any, value: Any) -> None:
        """Record a probe at ``point_mm`` (2,) mm measuring ``value`` (the sensor's units).

        ``point_mm`` is the point actually probed: it may differ from the
        proposal and need not be a grid point. Duplicate probes are fine.
        Rejects a non-finite value, a wrong shape or type, or a point outside
        the workspace (or out of the robot's reach), or a probe past the 10,000th, with
        :class:`PlannerError`, leaving the planner — and its state file — unchanged. One caller at
        a time: a second thread calling while another is inside gets it too and changes nothing.
        """
        with self._caller.enter("tell"):
            self._tell(point_mm, value)

    def _tell(self, point_mm: Any, value: Any) -> None:
        check_probe_count(self.n)
        x = self.map.check_point(point_mm, "tell: point_mm")
        v = self.map.check_value(value)
        h = self.level()
        try:
            b, joints = self.map.pose_at(x)
        except ValueError as exc:
            raise PlannerError(f"tell: point_mm: {x.tolist()} mm: {exc}") from None
        if self.state_path is not None:
            # the file first: if it cannot be written, nothing has changed
            self.session.write(self.to_dict(extra_probe=(x, v)))
        snap = self.screen.snapshot()
        try:
            with blas_threads(self.blas_threads):
                screened = self.screen.tell(x, self.sensor.softness(v))
        except Exception:
            self.screen.restore(snap)  # the screen may have changed its records and the map before failing
            if self.state_path is not None:
                self.session.write(self.to_dict())
            raise
        d = float(np.hypot(*(x - self._pos)))
        rot = float(rotation_deg(self._base, b))
        prop = self._pending
        info: dict[str, Any] = {}
        if prop is not None:
            info = {k: replay.jsonable(v_) for k, v_ in prop.diagnostics.items()}
            info["objective"] = float(prop.objective)
            info["proposed_mm"] = [float(a) for a in prop.point_mm]
            info["feasible"] = bool(prop.feasible)
            info["fallback"] = prop.fallback
        if screened:
            info["screen"] = screened
        self.steps.append(Step([float(x[0]), float(x[1])], v, d, rot, b, h,
                               None if joints is None else [float(a) for a in joints], info))
        self._asks_per_probe.append(self._asks)
        self._asks = 0
        self.travel_mm += d
        self.rotation_deg += rot
        self._pos, self._base, self._joints = x, b, joints
        # a point whose readings the map leaves out may be probed again
        self.screen.mark_probed(self._probed, self.map.grid_index(x))
        self._pending = None

    # -------------------------------------------------------------- session
    def to_dict(self, extra_probe: tuple[np.ndarray, float] | None = None) -> dict[str, Any]:
        """The whole state as JSON-able data: problem, solver, seed, every probe.

        ``asks[i]`` is how many ``ask()`` calls preceded probe i (0: told
        without asking); replaying them restores stateful solvers. ``flushed``
        (only when it happened): after how many probes a suspect reading whose
        re-probe would not come was used in the map (:meth:`from_readings`);
        ``sensor`` (only for a sensor model other than the problem's own) its name.
        """
        return replay.state_dict(self, extra_probe)

    def save(self, path: str | Path, overwrite: bool = False) -> None:
        """Write the state to ``path`` atomically (temp file in the same folder, fsync, rename).
        Refused while another live planner holds ``path``, and over an existing file unless
        ``overwrite=True`` (the constructor's rule; the planner's own state file is always
        saved); leftover temp files there are removed."""
        with self._caller.enter("save"):
            self.session.save(path, self.to_dict(), overwrite)

    def close(self) -> None:
        """Release the state file's lock (the file stays; later tells are refused). Idempotent."""
        self.session.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @classmethod
    def load(cls, path: str | Path, state_path: str | Path | bool | None = True,
             session: SessionOptions | None = None, sensor: Sensor | None = None, **legacy: Any) -> Self:
        """Resume a saved planner: the probes and the asks before each are replayed, so stateful
        solvers (LSE's intervals, the random solver's stream) continue exactly as they would have.

        ``state_path=True`` keeps saving to ``path`` (locked first: a file another live planner
        holds is refused); a path saves elsewhere (an existing file there only with
        ``session=SessionOptions(overwrite=True)``); ``None``/``False`` stops saving. Leftover
        temp files of a crash are removed. ``session`` gives ``state_fsync``, ``blas_threads``
        and ``overwrite`` (the keywords of those names still work, with a ``FutureWarning``);
        ``sensor`` the sensor model the session was recorded with, when it is not the
        problem's own (the file names it and is refused without it). A bad file (unreadable,
        bad JSON, wrong version, missing, unknown or bad key) raises :class:`PlannerError`
        naming the file and the key.
        """
        return replay.load(cls, path, state_path, replay.session_of(session, legacy), sensor)

    @classmethod
    def from_readings(cls, problem: Problem | str | Path | dict, readings: Any, solver: str | Solver = "rasec",
                      **kwargs: Any) -> Self:
        """A planner told a recorded session's probes (no asks), for its map and incision.

        ``readings``: a CSV path (format in :mod:`rasec_opt.readings`), a
        :class:`~rasec_opt.readings.Readings`, or an (n x 3) array of x_mm, y_mm, value rows
        in the order probed; the probe starts at the first. ``solver`` picks the estimator:
        its own map when it keeps one (``lattice``, ``bands``), else the GP mean. Other
        keywords go to :class:`Planner`. A bad row raises :class:`PlannerError` naming its
        line or index. A suspect last reading (the sensor's ``outliers``) is used in the map,
        as its re-probe will not come, and the state file records that. A ``state_path`` is
        written once every reading is told: after a bad row there is no file.
        """
        return replay.from_readings(cls, problem, readings, solver, kwargs)

    @classmethod
    def from_dict(cls, d: Any, source: str = "<state>", session: SessionOptions | None = None,
                  sensor: Sensor | None = None, **legacy: Any) -> Self:
        """Rebuild a planner from :meth:`to_dict` data (validated; errors name ``source`` and the key).

        ``session`` gives ``state_fsync`` and ``blas_threads``; ``sensor`` as in :meth:`load`."""
        return replay.from_dict(cls, d, source, replay.session_of(session, legacy), sensor)
