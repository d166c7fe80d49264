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

With ``state_path`` the planner's whole state is written atomically (JSON,
temp file + rename) after every ``tell``; :meth:`Planner.load` resumes it.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .acquisition import StepState
from .gp import GridGP
from .metrics import Incision, incision_zones
from .problem import Problem, ProblemError, load_problem, problem_from_dict, problem_to_dict
from .robots import rotation_deg
from .solvers import Proposal, Solver, make_solver

__all__ = ["Estimate", "Planner", "PlannerError"]

STATE_VERSION = 1
_SLACK = 1e-6


class PlannerError(ValueError):
    """A bad argument to the planner (the planner is left unchanged)."""


@dataclass
class Estimate:
    """The current map: posterior mean/std on the grid (N,), the level, the region."""

    mu: np.ndarray
    sigma: np.ndarray
    level: float
    mask: np.ndarray
    shape: tuple[int, int]
    incision: Incision

    def image(self, values: np.ndarray | None = None) -> np.ndarray:
        """A grid array (N,) as an image (ny x nx), row = y."""
        return np.asarray(self.mu if values is None else values).reshape(self.shape)


@dataclass
class Step:
    """One probe as recorded: where, what was measured, what it cost."""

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
    return load_problem(problem)


class Planner:
    """Ask/tell palpation planner.

    Parameters
    ----------
    problem : Problem, path or name of a problem file, or a dict
        A dict is a workspace description in the problem-file schema (see
        :mod:`rasec_opt.problem`), e.g. ``{"workspace": {"size_mm": [50, 50]},
        "model": {"level": 0.5}, "robot": {"model": "planar"}}``; no phantom
        is needed.
    solver : str or Solver
        A registered solver name (``rasec_opt.solver_names()``) or an instance.
    seed : int
        Seeds the start position (when ``start_mm = "random"``) and the solver.
    start_mm : (x, y), optional
        Where the probe is before the first step (overrides the problem).
    first_probe_at_start : bool
        The first ``ask()`` proposes the start point itself (default): with no
        data every score is flat, so the first probe is where the probe is.
    state_path : path, optional
        Write the state atomically here after every ``tell``.
    **solver_options
        Options for the solver (``theta``, ``K_d``, ``K_beta``, …).
    """

    def __init__(
        self,
        problem: Problem | str | Path | dict,
        solver: str | Solver = "rasec",
        seed: int = 0,
        start_mm: tuple[float, float] | None = None,
        state_path: str | Path | None = None,
        first_probe_at_start: bool = True,
        **solver_options: Any,
    ):
        self.problem = _coerce_problem(problem)
        p = self.problem
        self.seed = int(seed)
        self.solver_name = solver if isinstance(solver, str) else solver.name
        self.solver_options = dict(solver_options)
        self.solver = make_solver(solver, **solver_options) if isinstance(solver, str) else solver
        ss = np.random.SeedSequence(self.seed)
        start_rng, solver_rng = (np.random.default_rng(s) for s in ss.spawn(2))
        self.grid = p.grid
        self.gp = GridGP(p.kernel(), self.grid, noise_std=p.model_noise_std, prior_mean=0.0)
        self._grid_base = p.grid_base_angle_deg
        if start_mm is None:
            start_mm = p.start_mm
        if isinstance(start_mm, str):  # "random": a seeded grid point
            start = self.grid[int(start_rng.integers(len(self.grid)))].copy()
        else:
            start = self._check_point(start_mm, "start_mm")
        self.start_mm = start
        self._pos = start.copy()
        self._base = float(np.asarray(p.robot.base_angle_deg(start[None, :]))[0])
        self._joints = self._joints_at(start)
        self._probed = np.zeros(len(self.grid), dtype=bool)
        self._rng = solver_rng
        self.solver.reset(p, solver_rng)
        self.steps: list[Step] = []
        self.travel_mm = 0.0
        self.rotation_deg = 0.0
        self._pending: Proposal | None = None
        self.state_path = Path(state_path) if state_path is not None else None
        self.first_probe_at_start = bool(first_probe_at_start)

    # ----------------------------------------------------------- properties
    @property
    def n(self) -> int:
        """Probes told so far."""
        return len(self.steps)

    @property
    def position_mm(self) -> np.ndarray:
        return self._pos.copy()

    @property
    def probes(self) -> np.ndarray:
        """(n x 3): x_mm, y_mm, value."""
        return np.array([[*s.point_mm, s.value] for s in self.steps]).reshape(-1, 3)

    def level(self) -> float:
        """The level h now: fixed, a number, or the mid-range of the data (adaptive)."""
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
        """Propose the next probe (does not change the map; call :meth:`tell` after probing)."""
        t0 = time.perf_counter()
        if self.n == 0 and self.first_probe_at_start:
            prop = self._start_proposal()
        else:
            prop = self.solver.propose(self.state())
        if prop.joints_deg is None and prop.index is not None:
            prop.joints_deg = self._grid_joints(prop.index)
        prop.diagnostics.setdefault("time_ms", 1e3 * (time.perf_counter() - t0))
        prop.diagnostics["ask_ms"] = 1e3 * (time.perf_counter() - t0)
        d = float(np.hypot(*(prop.point_mm - self._pos)))
        b = float(np.asarray(self.problem.robot.base_angle_deg(np.asarray(prop.point_mm)[None, :]))[0])
        prop.diagnostics["travel_mm"] = d
        prop.diagnostics["rotation_deg"] = float(rotation_deg(self._base, b))
        self._pending = prop
        return prop

    def _start_proposal(self) -> Proposal:
        """The first probe is made where the probe starts: there is nothing to plan yet."""
        i = self.problem.workspace.nearest_index(self.start_mm)
        on_grid = bool(np.allclose(self.grid[i], self.start_mm, atol=1e-9))
        return Proposal(self.start_mm.copy(), i if on_grid else None, 0.0, True,
                        joints_deg=self._joints, diagnostics={"initial": True})

    def _check_point(self, point_mm: Any, name: str) -> np.ndarray:
        try:
            x = np.asarray(point_mm, dtype=float)
        except (TypeError, ValueError):
            raise PlannerError(f"{name}: expected two numbers (x_mm, y_mm), got {point_mm!r}") from None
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

    def tell(self, point_mm: Any, value: Any) -> None:
        """Record a probe at ``point_mm`` (mm; may differ from the proposal) measuring ``value``.

        Rejects a non-finite value, a wrong shape or a point outside the
        workspace with :class:`PlannerError`, leaving the planner unchanged.
        """
        x = self._check_point(point_mm, "tell: point_mm")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise PlannerError(f"tell: value: expected a finite number, got {value!r}") from None
        if not math.isfinite(v):
            raise PlannerError(f"tell: value: expected a finite number, got {v}")
        h = self.level()
        b = float(np.asarray(self.problem.robot.base_angle_deg(x[None, :]))[0])
        joints = self._joints_at(x)
        self.gp.add(x, v)  # may raise GPNumericalError before anything else changes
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
        self.travel_mm += d
        self.rotation_deg += rot
        self._pos, self._base, self._joints = x, b, joints
        i = self.problem.workspace.nearest_index(x)
        if abs(self.grid[i, 0] - x[0]) <= 1e-9 and abs(self.grid[i, 1] - x[1]) <= 1e-9:
            self._probed[i] = True
        self._pending = None
        if self.state_path is not None:
            self.save(self.state_path)

    def estimate(self) -> Estimate:
        """Posterior mean and std on the grid, the region {μ ≥ h} and the incision zones."""
        h = self.level()
        self._sync_prior(h)
        mu, sd = self.gp.mean, self.gp.std
        mask = mu >= h
        inc = incision_zones(mask, mu, sd, h, self.problem.workspace.axes)
        return Estimate(mu, sd, h, mask, self.problem.workspace.shape, inc)

    # ---------------------------------------------------------------- joints
    def _grid_joints(self, index: int) -> np.ndarray | None:
        gj = getattr(self.problem.robot, "grid_joints_deg", None)
        return None if gj is None else np.asarray(gj[index], dtype=float).copy()

    def _joints_at(self, x: np.ndarray) -> np.ndarray | None:
        j = self.problem.robot.joints_deg(np.asarray(x, dtype=float)[None, :])
        return None if j is None else np.asarray(j, dtype=float)[0]

    # ----------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, Any]:
        """The whole state as JSON-able data: problem, solver, seed, every probe."""
        return {
            "version": STATE_VERSION,
            "problem": problem_to_dict(self.problem),
            "solver": self.solver_name,
            "solver_options": self.solver_options,
            "seed": self.seed,
            "start_mm": [float(a) for a in self.start_mm],
            "first_probe_at_start": self.first_probe_at_start,
            "probes": [[s.point_mm[0], s.point_mm[1], s.value] for s in self.steps],
            "asked": [bool(s.proposal) for s in self.steps],
        }

    def save(self, path: str | Path) -> None:
        """Write the state atomically (temp file in the same folder, fsync, rename)."""
        path = Path(path)
        data = json.dumps(self.to_dict(), indent=1)
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent or ".")
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    @classmethod
    def load(cls, path: str | Path, state_path: str | Path | None | bool = True) -> Planner:
        """Resume a saved planner: the probes are replayed through ask/tell.

        Replaying the asks as well restores stateful solvers (LSE's intervals,
        the random solver's stream), so the resumed run continues exactly as
        the original would have. ``state_path=True`` keeps saving to ``path``.
        """
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise PlannerError(f"{path}: not a readable planner state: {exc}") from None
        if not isinstance(d, dict) or d.get("version") != STATE_VERSION:
            raise PlannerError(f"{path}: version: expected {STATE_VERSION}, got {d.get('version') if isinstance(d, dict) else d!r}")
        try:
            problem = problem_from_dict(d["problem"], source=f"{path}: problem")
        except KeyError as exc:
            raise PlannerError(f"{path}: {exc.args[0]}: missing") from None
        planner = cls(problem, d["solver"], seed=d["seed"], start_mm=tuple(d["start_mm"]),
                      first_probe_at_start=d.get("first_probe_at_start", True),
                      **d.get("solver_options", {}))
        asked = d.get("asked", [True] * len(d["probes"]))
        for (x, y, v), a in zip(d["probes"], asked):
            if a:
                planner.ask()
            planner.tell((x, y), v)
        if state_path is True:
            planner.state_path = path
        elif state_path:
            planner.state_path = Path(state_path)
        return planner


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    if isinstance(v, (list, tuple)):
        return [_jsonable(a) for a in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(a) for k, a in v.items()}
    return str(v)


__all__ += ["ProblemError"]
