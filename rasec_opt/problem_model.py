"""The problem as data: workspace, phantom, GP model, robot and limits, validated.

:class:`Problem` and :class:`Workspace` are frozen dataclasses; every way of
building one (a file, a dict, :meth:`Problem.with_overrides`) ends in
:func:`validate_problem`, the cross-field checks. Parsing files and dicts is
:mod:`rasec_opt.problem`.
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import Any

import numpy as np

from . import config, robots
from .bounds import check_phantom
from .inert import shown
from .kernels import Kernel, check_kernel_scale, kernel_from_spec
from .limits import LIMIT_KEYS, Limits
from .numerics import nearest_grid_index
from .phantoms import OUTLIER_KINDS, Phantom, PhantomReadings, Polygon
from .robots import Robot, RobotConfig

__all__ = ["BUDGET_KEYS", "FLAT_OVERRIDES", "MAX_GRID_POINTS", "MAX_PROBES", "MAX_SENSOR_UNITS", "NAME_RE", "SECTIONS", "SOFT_WHEN",
           "ModelConfig", "Problem", "ProblemError", "RobotConfig", "Workspace", "check_budget", "check_grid",
           "clean_name", "validate_problem"]

MAX_GRID_POINTS = 1_000_000
#: Largest magnitude of a value in sensor units (softness, noise, level, prior mean): the
#: planner refuses readings beyond 1e100, and a phantom's readings (λ, γ, spikes of up to
#: 6|λ − γ|, noise) stay below that.
MAX_SENSOR_UNITS = 1e98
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

    def nearest_index(self, point_mm: tuple[float, float] | np.ndarray) -> int:
        """Grid index nearest ``point_mm`` (exact halves go to the lower index)."""
        xs, ys = self.axes
        return nearest_grid_index(point_mm, (xs[0], ys[0]), self.spacing_mm, self.shape)


@dataclass(frozen=True)
class ModelConfig:
    """The ``[model]`` table: the GP and the level set it estimates.

    ``kernel`` names the kernel (SE, OU, TP, SE-OU) and ``params`` its
    parameters (:meth:`Problem.kernel` builds it); ``noise_std`` is the GP's
    noise (sensor units); ``prior_mean`` a number or ``"level"``; ``level``
    ``"fixed"``, ``"adaptive"`` or a number; ``soft_when`` the sensor's
    polarity, ``"high"`` (softness: soft tissue reads high) or ``"low"``
    (hardness: soft tissue reads low); ``outliers`` ``"reprobe"`` (screen
    readings) or ``"off"``. Levels and prior means are in the sensor's own
    units either way.
    """

    kernel: str = "SE-OU"
    params: dict[str, Any] = field(default_factory=dict)
    noise_std: float = 1e-3
    prior_mean: float | str = "level"
    level: float | str = "fixed"
    soft_when: str = "high"
    outliers: str = "off"


#: The sections of :class:`Problem`, one per table of a problem file: table name -> attribute.
SECTIONS = {"workspace": "workspace", "phantom": "phantom", "model": "model", "robot": "robot_config",
            "constraints": "constraints"}

#: The flat keyword spellings of :meth:`Problem.with_overrides`: name -> (section attribute, key).
FLAT_OVERRIDES: dict[str, tuple[str, str]] = {
    "noise_std": ("phantom", "noise_std"),
    "outlier_rate": ("phantom", "outlier_rate"),
    "outlier_kind": ("phantom", "outlier_kind"),
    "kernel_name": ("model", "kernel"),
    "kernel_params": ("model", "params"),
    "model_noise_std": ("model", "noise_std"),
    **{k: ("model", k) for k in ("prior_mean", "level", "soft_when", "outliers")},
    "robot_model": ("robot_config", "model"),
    **{k: ("robot_config", k) for k in ("start_mm", *robots.key_names())},
    **{k: ("constraints", k) for k in LIMIT_KEYS},
}


@dataclass(frozen=True)
class Problem:
    """Everything a run needs, in the sections of a problem file.

    ``name``, ``description`` and ``n_probes`` are the file's top-level keys;
    ``workspace`` (:class:`Workspace`), ``phantom`` (the truth with its
    probe's noise and outliers; ``None`` for a real robot), ``model``
    (:class:`ModelConfig`), ``robot_config`` (:class:`RobotConfig`; the
    ``[robot]`` table, as :attr:`robot` is the robot itself) and
    ``constraints`` (:class:`~rasec_opt.limits.Limits`, the hard limits) its
    tables, key for key.
    ``source`` names the file in every error.
    """

    name: str = "problem"
    description: str = ""
    n_probes: int = 60
    workspace: Workspace = field(default_factory=Workspace)
    phantom: Phantom | None = None
    model: ModelConfig = field(default_factory=ModelConfig)
    robot_config: RobotConfig = field(default_factory=RobotConfig)
    constraints: Limits = field(default_factory=Limits)
    source: str = "<problem>"

    # ---------------------------------------------------------------- derived
    @property
    def grid(self) -> np.ndarray:
        """Candidate points (N x 2, mm), x fastest (see :class:`Workspace`)."""
        return self.workspace.grid

    def kernel(self) -> Kernel:
        """The GP kernel this problem's ``[model]`` describes."""
        return kernel_from_spec(self.model.kernel, self.model.params, where=f"{self.source}: model")

    @cached_property
    def robot(self) -> Robot:
        """The robot ``[robot]`` describes (built once; a robot model may share it between equal placements)."""
        rc = self.robot_config
        try:
            model = robots.robot_model(rc.model)
        except KeyError:
            raise ProblemError(f"{self.source}: robot.model: expected one of {robots.robot_names()}, "
                               f"got {shown(rc.model)}") from None
        ws = self.workspace
        try:
            return model.build(robots.settings_for(rc.model, dict(rc.settings)), ws.grid, tuple(ws.size_mm),
                               ws.spacing_mm)
        except ValueError as exc:  # e.g. a tissue centre out of reach: one line, naming the key
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            key = f"robot.{model.reach_key}" if model.reach_key else "robot"
            raise ProblemError(f"{self.source}: {key}: the {model.label or model.name} cannot reach the patch: "
                               f"{first}") from None

    @cached_property
    def grid_base_angle_deg(self) -> np.ndarray:
        """The robot's base angle (deg) at every grid point (N,)."""
        return np.asarray(self.robot.base_angle_deg(self.grid), dtype=float)

    def fixed_level(self) -> float:
        """The level h when it does not adapt to data."""
        level = self.model.level
        if isinstance(level, (int, float)):
            return float(level)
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
        """A copy with some keys changed, re-validated.

        A section is given whole (``constraints=Limits(...)``) or as a
        table of its keys to change (``constraints={"max_step_mm": 8.0}``,
        ``robot_config={"model": "ur5"}``); a top-level key as itself
        (``n_probes=30``). The flat spellings of :data:`FLAT_OVERRIDES` name
        one key each (``max_step_mm=8.0``, ``robot_model="ur5"``,
        ``kernel_name``/``kernel_params``, ``model_noise_std``, the phantom's
        ``noise_std``/``outlier_rate``/``outlier_kind``); they apply after
        whole sections.
        """
        top: dict[str, Any] = {}
        keys: dict[str, dict[str, Any]] = {}
        changes = {k: config.plain(v) for k, v in changes.items()}
        for name, value in changes.items():
            if name in FLAT_OVERRIDES:
                sec, key = FLAT_OVERRIDES[name]
                keys.setdefault(sec, {})[key] = value
            elif name in SECTIONS.values() and isinstance(value, dict):
                keys.setdefault(name, {}).update({k: config.plain(v) for k, v in value.items()})
            elif name in _FIELDS:
                top[name] = value
            elif name in robots.key_names(renamed=True):  # a robot model registered after import
                keys.setdefault("robot_config", {})[name] = value
            else:
                raise TypeError(f"with_overrides: unknown key {name!r}; expected a field of Problem "
                                f"({sorted(_FIELDS)}) or one of {sorted(FLAT_OVERRIDES)}")
        p = replace(self, **top)
        sections: dict[str, Any] = {}
        for sec, kv in keys.items():
            current = getattr(p, sec)
            if sec == "robot_config":
                sections[sec] = current.with_keys(f"{p.source}: robot", ProblemError, **kv)
                continue
            if current is None:
                raise ProblemError(f"{p.source}: phantom.{next(iter(kv))}: the problem has no phantom")
            unknown = sorted(set(kv) - {f.name for f in fields(current)})
            if unknown:
                raise TypeError(f"with_overrides: {sec} has no key {unknown[0]!r}")
            sections[sec] = replace(current, **kv)
        p = replace(p, **sections)
        validate_problem(p)
        return p

    def with_layout(self, seed: int) -> Problem:
        """For a random-layout problem: the layout drawn with ``seed``."""
        ph = self.phantom
        if ph is None or ph.random is None:
            return self
        layout = replace(ph.random, seed=int(seed))
        try:
            regions = layout.draw(self.workspace.size_mm)
        except (RuntimeError, ValueError) as exc:  # a generator whose layout 0 loads may fail another seed
            table = "shapes" if hasattr(layout, "classes") else "random"
            raise ProblemError(f"{self.source}: phantom.{table}: cannot draw layout {seed}: {exc}") from None
        return replace(self, phantom=replace(ph, regions=regions, random=layout), name=f"{self.name}[{seed}]")


_FIELDS = {f.name for f in fields(Problem)}


#: The episode budgets (``[constraints]`` keys and fields of :attr:`Problem.constraints`).
BUDGET_KEYS = LIMIT_KEYS[2:]


def check_budget(value: Any, where: str) -> float:
    """An episode budget: a positive number (``inf``: none); bools, strings, NaN and <= 0 raise.

    A budget smaller than the step limit M is valid: it simply binds sooner.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or math.isnan(value) or not value > 0:
        raise ProblemError(f"{where}: expected a positive number (omit it for no budget), got {shown(value)}")
    return float(value)


def _mm(v: np.ndarray) -> list[float]:
    """A point for an error line, to 0.001 mm (Python's round: numpy's overflows past 1e305)."""
    return [round(float(a), 3) for a in v]


def check_grid(ws: Workspace, where: str) -> None:
    """The patch's sizes and spacing: positive, the spacing divides both sides, at most
    :data:`MAX_GRID_POINTS` grid points (``where`` names the table in errors)."""
    d = {f.name: getattr(ws, f.name) for f in fields(ws)}
    size = config.pair(d, "size_mm", where, positive=True, error=ProblemError)
    spacing = config.number(d, "spacing_mm", where, positive=True, error=ProblemError)
    cells = [s / spacing for s in size]
    too_many = (f"{where}: size_mm / spacing_mm gives {{:.3g}} grid points; expected at most {MAX_GRID_POINTS} "
                "(a coarser spacing_mm or a smaller size_mm)")
    rough = math.prod(c + 1 for c in cells)  # a float: no overflow for a tiny spacing
    if not rough <= 2 * MAX_GRID_POINTS:
        raise ProblemError(too_many.format(rough))
    for side, s, c in zip("xy", size, cells):
        if round(c) < 1 or abs(c - round(c)) > 1e-9 * max(1.0, c):  # a spacing past the side: no cell
            raise ProblemError(f"{where}.spacing_mm: {spacing:g} mm does not divide size_mm ({side}: {s:g} mm, "
                               f"{c:.4g} cells); expected a spacing that divides both sides")
    n_grid = math.prod(round(c) + 1 for c in cells)  # exact, once the spacing divides both sides
    if n_grid > MAX_GRID_POINTS:
        raise ProblemError(too_many.format(n_grid))


def _check_sections(p: Problem) -> None:
    """Every key of every section, as the file loader checks it: a section built in code or
    changed by :meth:`Problem.with_overrides` is held to the rules of a problem file."""
    src, err = p.source, ProblemError
    for key in ("name", "source"):
        if not isinstance(getattr(p, key), str):
            raise err(f"{src}: {key}: expected a string, got {shown(getattr(p, key))}")
    for attr, cls in (("workspace", Workspace), ("model", ModelConfig), ("robot_config", RobotConfig),
                      ("constraints", Limits), ("phantom", PhantomReadings)):
        sec = getattr(p, attr)
        if not isinstance(sec, cls) and not (attr == "phantom" and sec is None):
            raise err(f"{src}: {attr}: expected a {cls.__name__}, got {type(sec).__name__}")
    check_grid(p.workspace, f"{src}: workspace")
    m, M = vars(p.model), f"{src}: model"
    if not isinstance(m["kernel"], str):
        raise err(f"{M}.kernel: expected a kernel name ('SE', 'OU', 'TP' or 'SE-OU'), got {shown(m['kernel'])}")
    if not isinstance(m["params"], dict):
        raise err(f"{M}.params: expected a table of kernel parameters, got {shown(m['params'])}")
    config.number(m, "noise_std", M, nonneg=True, error=err)
    config.word_or_number(m, "prior_mean", M, ("level",), "level", error=err)
    config.word_or_number(m, "level", M, ("fixed", "adaptive"), "fixed", error=err)
    _in_sensor_range(m, ("noise_std", "prior_mean", "level"), M)
    config.choice(m, "soft_when", M, SOFT_WHEN, "high", error=err)
    config.choice(m, "outliers", M, ("reprobe", "off"), "off", error=err)
    r, R = vars(p.robot_config), f"{src}: robot"
    config.choice(r, "model", R, tuple(robots.robot_names()), robots.default_robot(), error=err)
    if not (isinstance(r["start_mm"], str) and r["start_mm"] == "random"):
        config.pair(r, "start_mm", R, error=err)
    robots.check_keys(dict(p.robot_config.settings), R, err, warn=False)
    ph = p.phantom
    if ph is not None:
        d, P = vars(ph), f"{src}: phantom"
        for key in ("softness_inside", "softness_outside"):
            config.number(d, key, P, error=err)
        config.number(d, "noise_std", P, nonneg=True, error=err)
        config.number(d, "outlier_rate", P, nonneg=True, error=err)
        config.choice(d, "outlier_kind", P, OUTLIER_KINDS, "uniform", error=err)
        _in_sensor_range(d, ("softness_inside", "softness_outside", "noise_std"), P)
        if isinstance(ph, Phantom) and (not isinstance(ph.regions, (tuple, list)) or not ph.regions
                                        or not all(isinstance(g, Polygon) for g in ph.regions)):
            raise err(f"{P}.regions: expected a non-empty list of regions (Polygon, Rect), got {shown(ph.regions)}")


def _in_sensor_range(d: dict[str, Any], keys: tuple[str, ...], where: str) -> None:
    for key in keys:
        v = d[key]
        if not isinstance(v, str) and not abs(float(v)) <= MAX_SENSOR_UNITS:
            raise ProblemError(f"{where}.{key}: expected a magnitude <= {MAX_SENSOR_UNITS:g} (sensor units), got {shown(v)}")


def validate_problem(p: Problem) -> None:
    """Cross-field checks shared by files, dicts and overrides (every key first, as in a file)."""
    src = p.source
    _check_sections(p)
    try:
        k = p.kernel()
    except ValueError as exc:
        raise ProblemError(str(exc).replace(": model: ", ": model.params.")) from None
    try:
        check_kernel_scale(k, p.workspace.spacing_mm, max(p.workspace.size_mm), where=f"{src}: model.params")
    except ValueError as exc:
        raise ProblemError(str(exc)) from None
    if p.phantom is not None:
        check_phantom(len(p.workspace.grid), p.phantom.regions, f"{src}: phantom", error=ProblemError)
        for i, region in enumerate(p.phantom.regions):
            lo, hi = region.bounds()
            half = np.asarray(p.workspace.size_mm) / 2.0
            if np.any(lo < -half - 1e-9) or np.any(hi > half + 1e-9):
                raise ProblemError(
                    f"{src}: phantom.regions[{i}]: region spans {_mm(lo)}..{_mm(hi)} mm, "
                    f"outside the workspace ±{half.tolist()} mm"
                )
    rc, c, m, ph = p.robot_config, p.constraints, p.model, p.phantom
    for key in LIMIT_KEYS[:2]:
        v = getattr(c, key)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or math.isnan(v):
            raise ProblemError(f"{src}: constraints.{key}: expected a positive number (omit it for none), got {shown(v)}")
    if rc.start_mm != "random" and not p.workspace.contains(np.asarray(rc.start_mm))[0]:
        raise ProblemError(f"{src}: robot.start_mm: {list(rc.start_mm)} is outside the workspace")
    if c.max_step_mm < p.workspace.spacing_mm:
        raise ProblemError(
            f"{src}: constraints.max_step_mm: {c.max_step_mm} mm is below the grid spacing "
            f"{p.workspace.spacing_mm} mm, so no grid point is reachable in one step; "
            "expected max_step_mm >= spacing_mm"
        )
    if not c.max_base_rotation_deg > 0:
        raise ProblemError(f"{src}: constraints.max_base_rotation_deg: expected > 0, got {c.max_base_rotation_deg}")
    for key in BUDGET_KEYS:
        check_budget(getattr(c, key), f"{src}: constraints.{key}")
    if isinstance(p.n_probes, bool) or not isinstance(p.n_probes, int) or not 1 <= p.n_probes <= MAX_PROBES:
        raise ProblemError(f"{src}: n_probes: expected an integer in 1..{MAX_PROBES}, got {shown(p.n_probes)}")
    if not isinstance(p.description, str):
        raise ProblemError(f"{src}: description: expected a string, got {shown(p.description)}")
    if m.outliers not in ("reprobe", "off"):
        raise ProblemError(f"{src}: model.outliers: expected 'reprobe' or 'off', got {shown(m.outliers)}")
    if m.soft_when not in SOFT_WHEN:
        raise ProblemError(f"{src}: model.soft_when: expected 'high' or 'low', got {shown(m.soft_when)}")
    if ph is not None:
        if not 0.0 <= ph.outlier_rate < 1.0:
            raise ProblemError(f"{src}: phantom.outlier_rate: expected a number in [0, 1), got {ph.outlier_rate}")
        if ph.outlier_kind not in OUTLIER_KINDS:
            raise ProblemError(f"{src}: phantom.outlier_kind: expected one of {list(OUTLIER_KINDS)}, "
                               f"got {shown(ph.outlier_kind)}")
        lam, gam = ph.softness_inside, ph.softness_outside
        if not (lam < gam if m.soft_when == "low" else lam > gam):
            raise ProblemError(f"{src}: phantom.softness_inside: expected {'<' if m.soft_when == 'low' else '>'} "
                               f"softness_outside ({gam}) with model.soft_when = {m.soft_when!r}, got {lam}")
