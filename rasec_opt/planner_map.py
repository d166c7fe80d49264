"""The planner's map and geometry: the level, the region, the estimate, points and poses.

:class:`MapMixin` gives :class:`~rasec_opt.planner.Planner` what it reads
from its GP (or from the solver's own map, :meth:`Solver.estimate`): the level
h, the estimated region and :class:`Estimate` with the incision zones, and the
checks and poses of probe points (grid index, base angle, joints).
:class:`Step` is one recorded probe.

Polarity: a softness sensor reads high on soft tissue, a hardness sensor low
(``[model] soft_when = "low"`` or ``Planner(..., soft_when="low")``). The
planner turns each reading into softness orientation once, at ``tell``
(multiplying by −1 for ``"low"``), so the GP, the level, the prior mean, every
solver's scores and band models and the incision zones all work on "higher is
softer"; :meth:`Planner.estimate`, :meth:`Planner.level`, the recorded steps
and the state file speak the sensor's own units again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .incision import Incision, incision_zones, recommend, soft_probability
from .replay import real_array
from .session import PlannerError
from .solvers import Solver

__all__ = ["MAX_ABS_VALUE", "Estimate", "MapMixin", "Step"]

_ON_GRID_MM = 1e-9
#: largest accepted reading: beyond it the GP's products overflow (no sensor reads 1e100)
MAX_ABS_VALUE = 1e100


@dataclass
class Estimate:
    """The current map on the grid.

    ``mu``, ``sigma`` (N,): posterior mean and std, in the sensor's units (with an adaptive
    level, the std scaled to the data's contrast: see ``_sigma_scale``);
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


class MapMixin:
    """The map half of a planner (see the module docstring)."""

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
        if p.model.level == "adaptive":
            y = self.gp.y
            if len(y) >= 2 and y.max() > y.min():
                return float(0.5 * (y.max() + y.min()))
            if len(y):
                return float(y[0])
            return self._sign * float(p.model.prior_mean) if isinstance(p.model.prior_mean, (int, float)) else 0.0
        return self._sign * p.fixed_level()

    def _sync_prior(self, h: float) -> None:
        pm = self.problem.model.prior_mean
        self.gp.set_prior_mean(h if pm == "level" else self._sign * float(pm))

    def _grid_index(self, x: np.ndarray) -> int | None:
        """The grid index of ``x`` if it is a grid point, else None."""
        i = self.problem.workspace.nearest_index(x)
        g = self.grid[i]
        return i if abs(g[0] - x[0]) <= _ON_GRID_MM and abs(g[1] - x[1]) <= _ON_GRID_MM else None

    def _check_point(self, point_mm: Any, name: str) -> np.ndarray:
        x = real_array(point_mm, name, "two numbers (x_mm, y_mm)")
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
        a = real_array(value, "tell: value", "a finite number")
        if a.shape != ():
            raise PlannerError(f"tell: value: expected one number, got an array of shape {a.shape}")
        v = float(a)
        if not math.isfinite(v):
            raise PlannerError(f"tell: value: expected a finite number, got {v}")
        if abs(v) > MAX_ABS_VALUE:
            raise PlannerError(f"tell: value: expected a magnitude <= {MAX_ABS_VALUE:g}, got {v}")
        return v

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

    def _soft_probes(self, h: float) -> tuple[int, int]:
        """Probes in the map that read soft: at or above h (strictly above for an adaptive level,
        where a flat set of readings sits exactly at h and shows no contrast), and those that read hard
        (below h)."""
        y = self.gp.y
        soft = int(np.sum(y > h) if self.problem.model.level == "adaptive" else np.sum(y >= h))
        return soft, int(np.sum(y < h))

    def _sigma_scale(self) -> float:
        """The factor from the GP's std (the model's units) to the readings' units.

        With an adaptive level the readings' units are unknown: the kernel amplitude and the noise
        are stated for a contrast of one unit (or the phantom's λ − γ), so the std is scaled by the
        data's contrast, range(y) / that reference. The mean and the level follow every positive
        affine map of the readings (y → a·y + b), and so does this std: the region, P(soft) and the
        incision do not depend on the sensor's units. A fixed level states the units: factor 1.
        """
        y = self.gp.y
        if self.problem.model.level != "adaptive" or len(y) < 2 or not y.max() > y.min():
            return 1.0
        ph = self.problem.phantom
        ref = abs(ph.softness_inside - ph.softness_outside) if ph is not None else 1.0
        return float((y.max() - y.min()) / ref) if ref > 0 else 1.0

    def estimate(self) -> Estimate:
        """Posterior mean and std on the grid (sensor's units), the soft region, P(soft) and the incision zones."""
        with self._caller.enter("estimate"):
            return self._estimate()

    def _estimate(self) -> Estimate:
        mu, h, source = self._region_map()
        sd = self.gp.std * self._sigma_scale()
        mask = mu >= h
        n_soft, n_hard = self._soft_probes(h)
        inc = recommend(incision_zones(mask, mu, sd, h, self.problem.workspace.axes), self.n, n_soft, n_hard=n_hard)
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
