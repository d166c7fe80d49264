"""The problem as data: workspace, phantom, GP model, robot and limits, validated.

:class:`Problem` and :class:`Workspace` are frozen dataclasses; every way of
building one (a file, a dict, :meth:`Problem.with_overrides`) ends in
:func:`validate_problem`, the cross-field checks. Parsing files and dicts is
:mod:`rasec_opt.problem`.
"""

from __future__ import annotations

import math
import re
import numbers
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from typing import Any

import numpy as np

from .kernels import Kernel, check_kernel_scale, kernel_from_spec
from .numerics import nearest_grid_index
from .phantoms import OUTLIER_KINDS, Phantom, random_rings
from .robots import PlanarRobot, Robot

__all__ = ["BUDGET_KEYS", "MAX_GRID_POINTS", "MAX_PROBES", "NAME_RE", "SOFT_WHEN", "clean_name", "Problem", "ProblemError", "Workspace", "check_budget",
           "validate_problem"]

MAX_GRID_POINTS = 1_000_000
#: Most probes of one episode (the GP holds one row of the grid per probe).
MAX_PROBES = 10_000
#: A problem's ``name``: it becomes part of output file names, so a plain slug.
NAME_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]{0,63}")


def clean_name(text: str) -> str:
    """``text`` as a plain name (:data:`NAME_RE`): other characters become ``_``; never empty."""
    out = re.sub(r"[^A-Za-z0-9_.\-]", "_", str(text))[:64]
    out = out.lstrip(".-") or "problem"
    return out if NAME_RE.fullmatch(out) else "problem"


#: the sensor's polarity: soft tissue reads "high" (a softness sensor) or "low" (a hardness sensor)
SOFT_WHEN = ("high", "low")


class ProblemError(ValueError):
    """A problem file or description is invalid; the message names file and key."""


@dataclass(frozen=True)
class Workspace:
    """The square (or rectangular) patch Γ, origin at its centre, and its grid."""

    size_mm: tuple[float, float] = (50.0, 50.0)
    spacing_mm: float = 1.0

    @cached_property
    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        hx, hy = self.size_mm[0] / 2.0, self.size_mm[1] / 2.0
        nx = round(self.size_mm[0] / self.spacing_mm) + 1
        ny = round(self.size_mm[1] / self.spacing_mm) + 1
        return np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny)

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): grid arrays reshape to this, row = y."""
        xs, ys = self.axes
        return len(ys), len(xs)

    @cached_property
    def grid(self) -> np.ndarray:
        """Candidate points (N x 2, mm), x fastest."""
        xs, ys = self.axes
        X, Y = np.meshgrid(xs, ys)
        return np.column_stack([X.ravel(), Y.ravel()])

    def contains(self, points_mm: np.ndarray, tol_mm: float = 1e-9) -> np.ndarray:
        """Which points (N x 2, mm) lie in the patch (within ``tol_mm``)."""
        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        hx, hy = self.size_mm[0] / 2.0 + tol_mm, self.size_mm[1] / 2.0 + tol_mm
        return (np.abs(P[:, 0]) <= hx) & (np.abs(P[:, 1]) <= hy)

    def nearest_index(self, point_mm) -> int:
        """Grid index nearest ``point_mm`` (exact halves go to the lower index)."""
        xs, ys = self.axes
        return nearest_grid_index(point_mm, (xs[0], ys[0]), self.spacing_mm, self.shape)


@dataclass(frozen=True)
class Problem:
    """Everything a run needs: workspace, truth (optional), model, robot, limits.

    ``phantom`` is ``None`` for a real robot (no truth). ``max_step_mm`` and
    ``max_base_rotation_deg`` are the hard limits M and N of Eq. 1 (``inf``:
    none); ``total_travel_mm`` and ``total_base_rotation_deg`` the hard episode
    budgets (the travel and base rotation summed over all steps; ``inf``: none).
    ``prior_mean`` is a number or ``"level"``; ``level`` is
    ``"fixed"``, ``"adaptive"`` or a number. ``soft_when`` is the sensor's
    polarity: ``"high"`` (softness: soft tissue reads high) or ``"low"``
    (hardness: soft tissue reads low); levels, prior means and phantom
    readings are in the sensor's own units either way.
    """

    name: str = "problem"
    workspace: Workspace = field(default_factory=Workspace)
    phantom: Phantom | None = None
    noise_std: float = 0.0
    outlier_rate: float = 0.0
    outlier_kind: str = "uniform"
    n_probes: int = 60
    kernel_name: str = "SE-OU"
    kernel_params: dict[str, Any] = field(default_factory=dict)
    model_noise_std: float = 1e-3
    prior_mean: float | str = "level"
    level: float | str = "fixed"
    soft_when: str = "high"
    outliers: str = "off"
    robot_model: str = "planar"
    base_mm: tuple[float, float] = (0.0, -50.0)
    start_mm: tuple[float, float] | str = "random"
    tissue_center_m: tuple[float, float, float] | None = None
    tcp_offset_m: tuple[float, float, float] | None = None
    max_step_mm: float = math.inf
    max_base_rotation_deg: float = math.inf
    total_travel_mm: float = math.inf
    total_base_rotation_deg: float = math.inf
    source: str = "<problem>"
    random_layout: dict[str, Any] | None = None
    layout_seed: int | None = None

    # ---------------------------------------------------------------- derived
    @property
    def grid(self) -> np.ndarray:
        """Candidate points (N x 2, mm), x fastest (see :class:`Workspace`)."""
        return self.workspace.grid

    def kernel(self) -> Kernel:
        """The GP kernel this problem's ``[model]`` describes."""
        return kernel_from_spec(self.kernel_name, self.kernel_params, where=f"{self.source}: model")

    @cached_property
    def robot(self) -> Robot:
        if self.robot_model == "planar":
            return PlanarRobot(tuple(self.base_mm))
        if self.robot_model == "ur5":
            try:
                return _ur5(self.workspace.size_mm, self.workspace.spacing_mm,
                            self.tissue_center_m, self.tcp_offset_m)
            except ValueError as exc:  # e.g. a tissue centre out of reach: one line, naming the key
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise ProblemError(f"{self.source}: robot.tissue_center_m: the UR5 cannot reach the patch: "
                                   f"{first}") from None
        raise ProblemError(f"{self.source}: robot.model: expected 'planar' or 'ur5', got {self.robot_model!r}")

    @cached_property
    def grid_base_angle_deg(self) -> np.ndarray:
        return np.asarray(self.robot.base_angle_deg(self.grid), dtype=float)

    def fixed_level(self) -> float:
        """The level h when it does not adapt to data."""
        if isinstance(self.level, (int, float)):
            return float(self.level)
        if self.phantom is None:
            raise ProblemError(
                f"{self.source}: model.level: a problem without a phantom needs a numeric level "
                "or level = 'adaptive'"
            )
        return self.phantom.level

    @cached_property
    def truth_mask(self) -> np.ndarray:
        """True region on the grid, {S ≥ h}: boundary points count as inside."""
        if self.phantom is None:
            raise ProblemError(f"{self.source}: no phantom, so no truth")
        return self.phantom.classify(self.grid) >= 0

    @cached_property
    def grid_softness(self) -> np.ndarray:
        """S(x) on the grid (N,)."""
        return self.phantom.softness(self.grid)

    @cached_property
    def interior_mask(self) -> np.ndarray:
        """Grid points strictly inside or strictly outside (boundary left out)."""
        return self.phantom.classify(self.grid) != 0

    def with_overrides(self, **changes: Any) -> Problem:
        """A copy with some fields changed (e.g. ``robot_model="ur5"``), re-validated."""
        p = replace(self, **changes)
        validate_problem(p)
        return p

    def with_layout(self, seed: int) -> Problem:
        """For a random-layout problem: the layout drawn with ``seed``."""
        if self.random_layout is None:
            return self
        ph = self.phantom
        regions = random_rings(seed, size_mm=self.workspace.size_mm, **self.random_layout)
        return replace(
            self,
            phantom=Phantom(regions, ph.softness_inside, ph.softness_outside),
            layout_seed=int(seed),
            name=f"{self.name}[{seed}]",
        )


@lru_cache(maxsize=8)
def _ur5(size_mm, spacing_mm, tissue_center_m, tcp_offset_m):
    """One IK cache per workspace and placement (shared by problems that differ in limits)."""
    from .ur5 import UR5Robot, tissue_frame

    kwargs: dict[str, Any] = {}
    if tissue_center_m is not None:
        kwargs["tissue_frame"] = tissue_frame(center_m=tuple(tissue_center_m))
    if tcp_offset_m is not None:
        kwargs["tcp_offset_m"] = tuple(tcp_offset_m)
    return UR5Robot(Workspace(tuple(size_mm), spacing_mm).grid, **kwargs)


#: The episode budgets (Problem fields and ``[constraints]`` keys).
BUDGET_KEYS = ("total_travel_mm", "total_base_rotation_deg")


def check_budget(value: Any, where: str) -> float:
    """An episode budget: a positive number (``inf``: none); bools, strings, NaN and <= 0 raise.

    A budget smaller than the step limit M is valid: it simply binds sooner.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or math.isnan(value) or not value > 0:
        raise ProblemError(f"{where}: expected a positive number (omit it for no budget), got {value!r}")
    return float(value)


def validate_problem(p: Problem) -> None:
    """Cross-field checks shared by files, dicts and overrides."""
    src = p.source
    try:
        k = p.kernel()
    except ValueError as exc:
        raise ProblemError(str(exc).replace(": model: ", ": model.params.")) from None
    try:
        check_kernel_scale(k, p.workspace.spacing_mm, max(p.workspace.size_mm), where=f"{src}: model.params")
    except ValueError as exc:
        raise ProblemError(str(exc)) from None
    if p.phantom is not None:
        for i, region in enumerate(p.phantom.regions):
            lo, hi = region.bounds()
            half = np.asarray(p.workspace.size_mm) / 2.0
            if np.any(lo < -half - 1e-9) or np.any(hi > half + 1e-9):
                raise ProblemError(
                    f"{src}: phantom.regions[{i}]: region spans {lo.round(3).tolist()}..{hi.round(3).tolist()} mm, "
                    f"outside the workspace ±{half.tolist()} mm"
                )
    if p.start_mm != "random" and not p.workspace.contains(np.asarray(p.start_mm))[0]:
        raise ProblemError(f"{src}: robot.start_mm: {list(p.start_mm)} is outside the workspace")
    if p.max_step_mm < p.workspace.spacing_mm:
        raise ProblemError(
            f"{src}: constraints.max_step_mm: {p.max_step_mm} mm is below the grid spacing "
            f"{p.workspace.spacing_mm} mm, so no grid point is reachable in one step; "
            "expected max_step_mm >= spacing_mm"
        )
    if not p.max_base_rotation_deg > 0:
        raise ProblemError(f"{src}: constraints.max_base_rotation_deg: expected > 0, got {p.max_base_rotation_deg}")
    for key in BUDGET_KEYS:
        check_budget(getattr(p, key), f"{src}: constraints.{key}")
    if p.robot_model not in ("planar", "ur5"):
        raise ProblemError(f"{src}: robot.model: expected 'planar' or 'ur5', got {p.robot_model!r}")
    if isinstance(p.n_probes, bool) or not isinstance(p.n_probes, int) or not 1 <= p.n_probes <= MAX_PROBES:
        raise ProblemError(f"{src}: n_probes: expected an integer in 1..{MAX_PROBES}, got {p.n_probes!r}")
    if not 0.0 <= p.outlier_rate < 1.0:
        raise ProblemError(f"{src}: phantom.outlier_rate: expected a number in [0, 1), got {p.outlier_rate}")
    if p.outlier_kind not in OUTLIER_KINDS:
        raise ProblemError(f"{src}: phantom.outlier_kind: expected one of {list(OUTLIER_KINDS)}, "
                           f"got {p.outlier_kind!r}")
    if p.outliers not in ("reprobe", "off"):
        raise ProblemError(f"{src}: model.outliers: expected 'reprobe' or 'off', got {p.outliers!r}")
    if p.soft_when not in SOFT_WHEN:
        raise ProblemError(f"{src}: model.soft_when: expected 'high' or 'low', got {p.soft_when!r}")
    if p.phantom is not None:
        lam, gam = p.phantom.softness_inside, p.phantom.softness_outside
        if not (lam < gam if p.soft_when == "low" else lam > gam):
            raise ProblemError(f"{src}: phantom.softness_inside: expected {'<' if p.soft_when == 'low' else '>'} "
                               f"softness_outside ({gam}) with model.soft_when = {p.soft_when!r}, got {lam}")
