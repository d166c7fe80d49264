"""The planner's map and geometry: the level, the region, the estimate, points and poses.

:class:`PlannerMap` is the map object a :class:`~rasec_opt.planner.Planner`
holds: what it reads from its GP (or from the solver's own map,
:meth:`Solver.estimate`): the level h, the estimated region and
:class:`Estimate` with the incision zones, and the checks and poses of probe
points (grid index, base angle, joints). The planner's screen object sees the
planner through it. :class:`Step` is one recorded probe.

Polarity: a softness sensor reads high on soft tissue, a hardness sensor low
(``[model] soft_when = "low"``, or a :class:`~rasec_opt.sensor.Sensor` with
``soft_when="low"``). The planner turns each reading into softness orientation once, at ``tell``
(multiplying by −1 for ``"low"``), so the GP, the level, the prior mean, every
solver's scores and band models and the incision zones all work on "higher is
softer"; :meth:`Planner.estimate`, :meth:`Planner.level`, the recorded steps
and the state file speak the sensor's own units again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .incision import Incision, incision_zones, recommend, soft_probability
from .inert import shown
from .session import PlannerError
from .solvers import Proposal, Solver

if TYPE_CHECKING:
    from .sensor import Sensor

__all__ = ["MAX_ABS_VALUE", "Estimate", "PlannerMap", "Step", "check_point", "real_array"]

_ON_GRID_MM = 1e-9
#: largest accepted reading: beyond it the GP's products overflow (no sensor reads 1e100)
MAX_ABS_VALUE = 1e100


@dataclass
class Estimate:
    """The current map on the grid.

    ``mu``, ``sigma`` (N,): posterior mean and std, in the sensor's units (with an adaptive
    level, the std scaled to the data's contrast: see :meth:`PlannerMap.sigma_scale`);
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
        raise PlannerError(f"{name}: expected {what}, got {shown(value)}") from None
    if a.dtype.kind not in "iuf":
        raise PlannerError(f"{name}: expected {what}, got {shown(value)}")
    with np.errstate(over="ignore"):  # a long double past float64's range is inf, refused by the caller
        return a.astype(float)


def check_point(workspace: Any, point_mm: Any, name: str) -> np.ndarray:
    """``point_mm`` as a (2,) array inside ``workspace``, or :class:`PlannerError` naming ``name``."""
    x = real_array(point_mm, name, "two numbers (x_mm, y_mm)")
    if x.shape != (2,):
        raise PlannerError(f"{name}: expected shape (2,) (x_mm, y_mm), got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise PlannerError(f"{name}: expected finite coordinates, got {x.tolist()}")
    if not workspace.contains(x, tol_mm=1e-6)[0]:
        hx, hy = (s / 2 for s in workspace.size_mm)
        raise PlannerError(f"{name}: {x.tolist()} mm is outside the workspace (|x| <= {hx:g}, |y| <= {hy:g} mm)")
    return x


class PlannerMap:
    """The map of a planner: level, region, estimate, points and poses (see the module docstring).

    ``problem`` the validated problem, ``gp`` the GP the readings go into (softness orientation),
    ``sensor`` the readings model (polarity, level), ``solver`` the solver whose own map, if it
    keeps one, the region is read from.
    """

    def __init__(self, problem: Any, gp: Any, sensor: Sensor, solver: Solver):
        self.problem, self.gp, self.sensor, self.solver = problem, gp, sensor, solver
        self.workspace = problem.workspace
        self.grid = problem.grid
        self.grid_base = problem.grid_base_angle_deg
        self.adaptive = problem.model.level == "adaptive"

    def level(self) -> float:
        """The level h now, in the sensor's units: a number, the phantom's (λ+γ)/2 (fixed),
        or the mid-range of the data (adaptive)."""
        return self.sensor.reading(self.level_soft())

    def prior_mean(self) -> float:
        """The GP's prior mean now, in the sensor's units."""
        self.sync_prior(self.level_soft())
        return self.sensor.reading(self.gp.prior_mean)

    def level_soft(self) -> float:
        """The level in softness orientation (what the GP and the solvers see)."""
        p, s = self.problem, self.sensor
        if self.adaptive:
            y = self.gp.y
            if len(y) >= 2 and y.max() > y.min():
                return float(0.5 * (y.max() + y.min()))
            if len(y):
                return float(y[0])
            return s.softness(float(p.model.prior_mean)) if isinstance(p.model.prior_mean, (int, float)) else 0.0
        return s.softness(p.fixed_level())

    def sync_prior(self, h: float) -> None:
        """Set the GP's prior mean for level ``h`` (softness orientation): h itself, or the model's number."""
        pm = self.problem.model.prior_mean
        self.gp.set_prior_mean(h if pm == "level" else self.sensor.softness(float(pm)))

    def grid_index(self, x: np.ndarray) -> int | None:
        """The grid index of ``x`` if it is a grid point, else None."""
        i = self.workspace.nearest_index(x)
        g = self.grid[i]
        return i if abs(g[0] - x[0]) <= _ON_GRID_MM and abs(g[1] - x[1]) <= _ON_GRID_MM else None

    def check_point(self, point_mm: Any, name: str) -> np.ndarray:
        """``point_mm`` as a (2,) array inside the workspace, or :class:`PlannerError` naming ``name``."""
        return check_point(self.workspace, point_mm, name)

    @staticmethod
    def check_value(value: Any) -> float:
        """A told reading as a finite float of magnitude at most :data:`MAX_ABS_VALUE`, or PlannerError."""
        a = real_array(value, "tell: value", "a finite number")
        if a.shape != ():
            raise PlannerError(f"tell: value: expected one number, got an array of shape {a.shape}")
        v = float(a)
        if not math.isfinite(v):
            raise PlannerError(f"tell: value: expected a finite number, got {v}")
        if abs(v) > MAX_ABS_VALUE:
            raise PlannerError(f"tell: value: expected a magnitude <= {MAX_ABS_VALUE:g}, got {v}")
        return v

    def region_map(self, state: Callable[[], Any], n: int) -> tuple[np.ndarray, float, str]:
        """The map the region is read from (N,), the level h (softness orientation) and its source:
        ``"gp_mean"``, or ``"solver"`` when the solver keeps its own map (:meth:`Solver.estimate`,
        asked with ``state()`` once ``n`` probes are told); a missing, misshapen or non-finite
        one falls back to the GP mean."""
        h = self.level_soft()
        self.sync_prior(h)
        has_own = type(self.solver).estimate is not Solver.estimate
        own = self.solver.estimate(state()) if (n and has_own) else None
        if own is None:
            return self.gp.mean, h, "gp_mean"
        own = np.asarray(own, dtype=float)
        if own.shape != (len(self.grid),) or not np.all(np.isfinite(own)):
            return self.gp.mean, h, "gp_mean"
        return own, h, "solver"

    def _soft_probes(self, h: float) -> tuple[int, int]:
        """Probes in the map that read soft: at or above h (strictly above for an adaptive level,
        where a flat set of readings sits exactly at h and shows no contrast), and those that read hard
        (below h)."""
        y = self.gp.y
        soft = int(np.sum(y > h) if self.adaptive else np.sum(y >= h))
        return soft, int(np.sum(y < h))

    def sigma_scale(self) -> float:
        """The factor from the GP's std (the model's units) to the readings' units.

        With an adaptive level the readings' units are unknown: the kernel amplitude and the noise
        are stated for a contrast of one unit (or the phantom's λ − γ), so the std is scaled by the
        data's contrast, range(y) / that reference. The mean and the level follow every positive
        affine map of the readings (y → a·y + b), and so does this std: the region, P(soft) and the
        incision do not depend on the sensor's units. A fixed level states the units: factor 1.
        """
        y = self.gp.y
        if not self.adaptive or len(y) < 2 or not y.max() > y.min():
            return 1.0
        ph = self.problem.phantom
        ref = abs(ph.softness_inside - ph.softness_outside) if ph is not None else 1.0
        return float((y.max() - y.min()) / ref) if ref > 0 else 1.0

    def estimate(self, state: Callable[[], Any], n: int) -> Estimate:
        """The :class:`Estimate` after ``n`` told probes (``state`` as in :meth:`region_map`)."""
        mu, h, source = self.region_map(state, n)
        sd = self.gp.std * self.sigma_scale()
        mask = mu >= h
        n_soft, n_hard = self._soft_probes(h)
        inc = recommend(incision_zones(mask, mu, sd, h, self.workspace.axes), n, n_soft, n_hard=n_hard)
        s = self.sensor
        return Estimate(s.reading(mu), sd, s.reading(h), mask, self.workspace.shape, inc,
                        soft_probability(mu, sd, h), s.soft_when, source)

    def grid_joints(self, index: int) -> np.ndarray | None:
        """The robot's joints (deg) cached at grid point ``index`` (None: a robot without joints)."""
        gj = getattr(self.problem.robot, "grid_joints_deg", None)
        return None if gj is None else np.asarray(gj[index], dtype=float).copy()

    def pose_at(self, x: np.ndarray) -> tuple[float, np.ndarray | None]:
        """Base angle (deg) and joints (deg, or None) at ``x``: cached on the grid, solved off it."""
        i = self.grid_index(x)
        if i is not None:
            return float(self.grid_base[i]), self.grid_joints(i)
        robot = self.problem.robot
        j = robot.joints_deg(np.asarray(x, dtype=float)[None, :])
        joints = None if j is None else np.asarray(j, dtype=float)[0]
        b = float(np.asarray(robot.base_angle_deg(x[None, :]))[0])
        return b, joints

    def here(self, x: np.ndarray, joints: np.ndarray | None, diagnostics: dict[str, Any]) -> Proposal:
        """The proposal to probe ``x`` (where the probe is, pose ``joints``): no travel, no rotation."""
        return Proposal(np.array(x, dtype=float), self.grid_index(x), 0.0, True,
                        joints_deg=None if joints is None else np.array(joints, dtype=float), diagnostics=diagnostics)

    def place(self, prop: Proposal, pos: np.ndarray, base: float, joints: np.ndarray | None) -> tuple[np.ndarray, float]:
        """The proposal's point and base angle, seen from the probe at ``pos`` (base angle ``base``,
        ``joints``); fills in the proposal's joints when the robot has them."""
        x = np.asarray(prop.point_mm, dtype=float)
        if np.array_equal(x, pos):  # staying: the pose is the current one, exactly
            if prop.joints_deg is None and joints is not None:
                prop.joints_deg = np.asarray(joints, dtype=float).copy()
            return x, base
        if prop.index is not None:
            if prop.joints_deg is None:
                prop.joints_deg = self.grid_joints(prop.index)
            return x, float(self.grid_base[prop.index])
        robot = self.problem.robot
        if prop.joints_deg is None:  # off the grid (a continuous or base-fixed move): solved at x
            j = robot.joints_deg(x[None, :])
            prop.joints_deg = None if j is None else np.asarray(j, dtype=float)[0].copy()
        return x, float(np.asarray(robot.base_angle_deg(x[None, :]))[0])
