"""Problem files: TOML loading and validation into a :class:`Problem` (see :mod:`rasec_opt.problem_model`).

A problem file (``problems/*.toml``) looks like::

    name = "paper_two_rings"
    n_probes = 60

    [workspace]
    size_mm = [50, 50]
    spacing_mm = 1.0

    [phantom]
    softness_inside = 1.0        # λ
    softness_outside = 0.0       # γ
    noise_std = 0.0
    outlier_rate = 0.0           # fraction of readings replaced by outliers (see phantoms.Probe)
    outlier_kind = "uniform"     # uniform | zero | stuck | spike | mixed
    regions = [
      { shape = "rect", center_mm = [0, -12], size_mm = [30, 10] },
      { shape = "rect", center_mm = [0, 12], size_mm = [30, 10], angle_deg = 0 },
    ]

    [model]
    kernel = "SE-OU"             # SE | OU | TP | SE-OU
    params = { l1_mm = 4.0, l2_mm = 3.5, alpha = 0.25, beta = 0.1 }
    noise_std = 1e-3
    prior_mean = "level"         # "level" or a number
    level = "fixed"              # "fixed" ((λ+γ)/2), "adaptive" (mid-range of data) or a number
    soft_when = "high"           # "high": soft tissue reads high (softness); "low": it reads low (hardness)
    outliers = "off"             # "reprobe": screen readings (re-probe suspects, leave out lone ones), or "off"

    [robot]
    model = "planar"             # a registered robot model (see --robot in `rasec-opt run --help`)
    base_mm = [0, -50]           # the planar robot's base (the UR5: tissue_center_mm, tcp_offset_mm)
    start_mm = "random"          # or [x, y]; "random": a grid point drawn from the run's seed

    [constraints]
    max_step_mm = 10.0           # M (omit for none)
    max_base_rotation_deg = 5.0  # N (omit for none)
    total_travel_mm = 400.0      # episode travel budget (omit for none)
    total_base_rotation_deg = 190.0  # episode base-rotation budget (omit for none)

Every key is checked: an unknown key, a wrong type or a value out of range
raises :class:`ProblemError` naming the file and the key.
"""

from __future__ import annotations

import functools
import inspect
import math
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import config, robots
from .band_family import FamilyError
from .bounds import MAX_REGIONS
from .datafiles import data_files, find_data_file, shipped_dir
from .images import ImageError, ImagePhantom, image_phantom
from .inert import shown
from .limits import LIMIT_KEYS, Limits
from .phantoms import Phantom, Polygon, RandomLayout, Rect, random_rings
from .problem_model import (
    BUDGET_KEYS,
    MAX_PROBES,
    NAME_RE,
    SOFT_WHEN,
    ModelConfig,
    Problem,
    ProblemError,
    RobotConfig,
    Workspace,
    check_budget,
    check_grid,
    clean_name,
    validate_problem,
)
from .shapes import ShapeLayout, check_fits

__all__ = [
    "BUDGET_KEYS",
    "MAX_PROBES",
    "PROBLEMS_DIR",
    "SOFT_WHEN",
    "ModelConfig",
    "Problem",
    "ProblemError",
    "RobotConfig",
    "Workspace",
    "check_budget",
    "clean_name",
    "load_problem",
    "problem_from_dict",
    "problem_paths",
    "problem_to_dict",
]

PROBLEMS_DIR = shipped_dir("problems")

_check_keys = functools.partial(config.check_keys, error=ProblemError)
_num = functools.partial(config.number, error=ProblemError)
_pair = functools.partial(config.pair, error=ProblemError)
_table = functools.partial(config.table, error=ProblemError)
_choice = functools.partial(config.choice, error=ProblemError)
_word_or_number = functools.partial(config.word_or_number, error=ProblemError)


def problem_paths(directory: Path | None = None) -> list[Path]:
    """Every problem file (sorted by name): the user's folders, ``./problems/``, the shipped ones.

    With ``directory``, only the files in that folder. See :mod:`rasec_opt.datafiles`.
    """
    return data_files("problems", directory)


def find_toml(name_or_path: str | Path, folder: str | Path = "problems", as_path: bool = True) -> Path | None:
    """A TOML file by path (when ``as_path``), or by name in the search folders of ``folder``.

    ``folder`` is ``"problems"`` or ``"solvers"`` (or a folder of that name).
    """
    return find_data_file(name_or_path, Path(folder).name, as_path=as_path)  # type: ignore[arg-type]


def resolve_problem_path(name_or_path: str | Path) -> Path:
    """The problem file for a name or path; :class:`ProblemError` listing the known names if none."""
    return config.find_or_raise(name_or_path, "problems", "problem file", "problems", ProblemError)


def load_problem(name_or_path: str | Path) -> Problem:
    """Load and validate a problem file by path or by name (``problems/NAME.toml``)."""
    path, data = config.read_toml(name_or_path, "problems", "problem file", "problems", ProblemError)
    return problem_from_dict(data, source=str(path), default_name=clean_name(path.stem))


_TOP = {"name", "description", "n_probes", "workspace", "phantom", "model", "robot", "constraints"}
_SECTIONS = {
    "workspace": {"size_mm", "spacing_mm"},
    "phantom": {"softness_inside", "softness_outside", "noise_std", "regions", "random", "shapes", "outlier_rate",
                "outlier_kind", "image", "pixel_mm", "origin_mm"},
    "model": {"kernel", "params", "noise_std", "prior_mean", "level", "soft_when", "outliers"},
    "robot": {"model", "start_mm"},  # and every registered robot's keys (robots.key_names)
    "constraints": {"max_step_mm", "max_base_rotation_deg", "total_travel_mm", "total_base_rotation_deg"},
}
_RANDOM = {"count", "length_mm", "width_mm", "max_angle_deg", "angle_deg", "gap_mm", "margin_mm", "seed"}


def _region(d: dict, where: str) -> Polygon:
    shape = d.get("shape", "rect") if isinstance(d, dict) else None
    if shape == "rect":
        _check_keys(d, {"shape", "center_mm", "size_mm", "angle_deg"}, where)
        return Rect(
            _pair(d, "center_mm", where),
            _pair(d, "size_mm", where, positive=True),
            _num(d, "angle_deg", where, default=0.0),
        )
    if shape == "polygon":
        _check_keys(d, {"shape", "vertices_mm"}, where)
        v = d.get("vertices_mm")
        if not isinstance(v, list) or len(v) < 3:
            raise ProblemError(f"{where}.vertices_mm: expected a list of >= 3 [x, y] points")
        pts = tuple(_pair({"p": p}, "p", f"{where}.vertices_mm[{i}]") for i, p in enumerate(v))
        V = np.asarray(pts, dtype=float)
        area = 0.5 * abs(float(np.dot(V[:, 0], np.roll(V[:, 1], -1)) - np.dot(V[:, 1], np.roll(V[:, 0], -1))))
        if not area > 1e-9:
            raise ProblemError(f"{where}.vertices_mm: the polygon has zero area; expected >= 3 points not on one line")
        return Polygon(pts)
    raise ProblemError(f"{where}.shape: expected 'rect' or 'polygon', got {shown(shape)}")


def _workspace(d: dict, W: str) -> Workspace:
    ws = Workspace(_pair(d, "size_mm", W, default=(50.0, 50.0), positive=True),
                   float(_num(d, "spacing_mm", W, default=1.0, positive=True)))
    check_grid(ws, W)
    return ws


def _random_layout(rnd: dict, where: str) -> RandomLayout:
    _check_keys(rnd, _RANDOM, where)
    given: dict[str, Any] = {}
    for key in ("count", "length_mm", "width_mm"):
        if key in rnd:
            given[key] = _pair(rnd, key, where, positive=True)
    if "count" in given:
        lo, hi = given["count"]
        if lo != int(lo) or hi != int(hi) or not 1 <= lo <= hi <= 4:
            raise ProblemError(f"{where}.count: expected [min, max], integers 1 <= min <= max <= 4, "
                               f"got {shown(rnd['count'])}")
        given["count"] = (int(lo), int(hi))
    for key in ("max_angle_deg", "gap_mm", "margin_mm"):
        if key in rnd:
            given[key] = float(_num(rnd, key, where, nonneg=True))
    if given.get("max_angle_deg", 0.0) > 90.0:  # a band turned by 90° + a is the band turned by a - 90°
        raise ProblemError(f"{where}.max_angle_deg: expected a number in [0, 90], got {shown(rnd['max_angle_deg'])}")
    if "angle_deg" in rnd:
        if "max_angle_deg" in rnd:
            raise ProblemError(f"{where}.angle_deg: give either angle_deg or max_angle_deg, not both")
        given["angle_deg"] = _pair(rnd, "angle_deg", where)
    layout = RandomLayout(**given, seed=int(_num(rnd, "seed", where, default=0, integer=True, nonneg=True)))
    try:
        _ = layout.family  # the family is validated when it is built
    except FamilyError as exc:
        raise ProblemError(f"{where}.{exc}") from None
    return layout


def _shape_layout(d: dict, where: str) -> ShapeLayout:
    """A ``[phantom.shapes]`` table (:class:`~rasec_opt.shapes.ShapeLayout`): every key checked, one line
    naming the file and the key (an empty range, a size <= 0, a value that is not finite, an angle
    range wider than 180°, an unknown class)."""
    keys = {f.name for f in fields(ShapeLayout)}
    _check_keys(d, keys, where)
    given: dict[str, Any] = {}
    for key, v in d.items():
        if key == "seed":
            given[key] = int(_num(d, "seed", where, integer=True, nonneg=True))
        elif key in ("gap_mm", "margin_mm"):
            given[key] = float(_num(d, key, where, nonneg=True))
        elif not isinstance(v, list):
            what = "a list of class names" if key == "classes" else "[low, high]"
            raise ProblemError(f"{where}.{key}: expected {what}, got {shown(v)}")
        elif key.endswith("count") and all(isinstance(a, int) and not isinstance(a, bool) for a in v):
            given[key] = tuple(int(a) for a in v)
        else:
            given[key] = tuple(v)
    try:
        return ShapeLayout(**given)
    except ValueError as exc:
        raise ProblemError(f"{where.rsplit('.', 1)[0]}.{exc}") from None


def _check_fits(layout: RandomLayout, size_mm: tuple[float, float], where: str) -> None:
    """Refuse at once a layout its draws cannot satisfy (a draw would search for minutes, then fail).

    Necessary conditions, with the smallest band (``length_mm``/``width_mm`` minima) at its best
    allowed angle: one band fits inside the margins; and when a draw may hold two or more bands,
    two of them can keep ``gap_mm`` apart, i.e. along some direction u the two bands' widths plus
    the gap fit in the room's width (two convex sets that far apart are separated along some u).
    Sampled angles, with a tolerance, so that no layout that can be drawn is refused.
    """
    defaults = {k: v.default for k, v in inspect.signature(random_rings).parameters.items()}
    g = {**defaults, **layout.given()}
    fam = layout.family
    (L, W), m, gap = fam.min_band_mm, g["margin_mm"], g["gap_mm"]
    rx, ry = size_mm[0] - 2 * m, size_mm[1] - 2 * m
    a = np.radians(np.linspace(*fam.angle_deg, 181))[:, None]   # band angles
    u = np.linspace(0.0, np.pi, 721)[None, :]                     # directions
    step = max(math.radians(fam.angle_deg[1] - fam.angle_deg[0]) / 180, np.pi / 720)
    tol = (2 * (L + W) + rx + ry) * step + 0.25  # sampling of angles and of the draw's distance check
    c, s = np.cos(a[:, 0]), np.abs(np.sin(a[:, 0]))
    if not np.any((L * c + W * s < rx + tol) & (L * s + W * c < ry + tol)):
        raise ProblemError(f"{where}: the smallest band ({L:g} x {W:g} mm) does not fit in the patch "
                           f"({size_mm[0]:g} x {size_mm[1]:g} mm) inside margin_mm = {m:g}; expected smaller "
                           "length_mm / width_mm / margin_mm")
    band = (L * np.abs(np.cos(u - a)) + W * np.abs(np.sin(u - a))).min(axis=0)   # narrowest width along u
    room = rx * np.abs(np.cos(u[0])) + ry * np.abs(np.sin(u[0]))
    if fam.count[1] >= 2 and not np.any(2 * band + gap <= room + tol):
        raise ProblemError(f"{where}.gap_mm: two bands of at least {L:g} x {W:g} mm cannot keep {gap:g} mm apart "
                           f"inside the margins ({rx:g} x {ry:g} mm), so a draw of 2 or more bands cannot be "
                           "placed; expected a smaller gap_mm, smaller bands or count = [1, 1]")


def _phantom(ph: dict, P: str, source: str, ws: Workspace, soft_when: str) -> Phantom | ImagePhantom:
    lo_soft = soft_when == "low"
    lam = float(_num(ph, "softness_inside", P, default=0.0 if lo_soft else 1.0))
    gam = float(_num(ph, "softness_outside", P, default=1.0 if lo_soft else 0.0))
    if not (lam < gam if lo_soft else lam > gam):
        side = "<" if lo_soft else ">"
        raise ProblemError(f"{P}.softness_inside: expected {side} softness_outside ({gam}) with "
                           f"model.soft_when = {soft_when!r}, got {lam}")
    readings = {"noise_std": float(_num(ph, "noise_std", P, default=0.0, nonneg=True)),
                "outlier_rate": float(_num(ph, "outlier_rate", P, default=0.0, nonneg=True)),
                "outlier_kind": ph.get("outlier_kind", "uniform")}
    given_as = sorted({"regions", "random", "shapes"} & set(ph))
    if len(given_as) > 1:
        raise ProblemError(f"{P}.{given_as[1]}: give one of regions, random and shapes, not {given_as[0]} too")
    if "image" in ph:
        clash = given_as
        if clash:
            raise ProblemError(f"{P}.{clash[0]}: give either image or {clash[0]}, not both")
        base = Path(source).parent if Path(source).is_file() else Path.cwd()
        try:
            return replace(image_phantom(ph, P, base, ws.size_mm, lam, gam), **readings)
        except ImageError as exc:
            raise ProblemError(str(exc)) from None
    stray = sorted({"pixel_mm", "origin_mm"} & set(ph))
    if stray:
        raise ProblemError(f"{P}.{stray[0]}: only with image (an image phantom)")
    if "random" in ph:
        layout = _random_layout(ph["random"], f"{P}.random")
        _check_fits(layout, ws.size_mm, f"{P}.random")
        try:
            regions = layout.draw(ws.size_mm)
        except (RuntimeError, ValueError) as exc:
            raise ProblemError(f"{P}.random: cannot draw this layout: {exc}") from None
        return Phantom(regions, lam, gam, random=layout, **readings)
    if "shapes" in ph:
        shapes = _shape_layout(ph["shapes"], f"{P}.shapes")
        try:
            check_fits(shapes, ws.size_mm, f"{P}.shapes")
        except ValueError as exc:
            raise ProblemError(str(exc)) from None
        try:
            regions = shapes.draw(ws.size_mm)
        except (RuntimeError, ValueError) as exc:
            raise ProblemError(f"{P}.shapes: cannot draw this layout: {exc}") from None
        return Phantom(regions, lam, gam, random=shapes, **readings)  # type: ignore[arg-type]
    regs = ph.get("regions")
    if isinstance(regs, list) and len(regs) > MAX_REGIONS:  # before parsing each one
        raise ProblemError(f"{P}.regions: {len(regs)} regions; expected at most {MAX_REGIONS}")
    if not isinstance(regs, list) or not regs:
        raise ProblemError(f"{P}.regions: missing (required: a list of regions, [phantom.random] or [phantom.shapes])")
    return Phantom(tuple(_region(r, f"{P}.regions[{i}]") for i, r in enumerate(regs)), lam, gam, **readings)


def _model(m: dict, M: str) -> ModelConfig:
    params = m.get("params", {})
    if not isinstance(params, dict):
        raise ProblemError(f"{M}.params: expected a table of kernel parameters")
    return ModelConfig(
        kernel=m.get("kernel", "SE-OU"),
        params=dict(params),
        noise_std=float(_num(m, "noise_std", M, default=1e-3, nonneg=True)),
        prior_mean=_word_or_number(m, "prior_mean", M, ("level",), "level"),
        level=_word_or_number(m, "level", M, ("fixed", "adaptive"), "fixed"),
        soft_when=_choice(m, "soft_when", M, SOFT_WHEN, "high"),
        outliers=_choice(m, "outliers", M, ("reprobe", "off"), "off"),
    )


def _robot(r: dict, R: str) -> RobotConfig:
    return RobotConfig(
        model=_choice(r, "model", R, tuple(robots.robot_names()), robots.default_robot()),
        start_mm="random" if r.get("start_mm", "random") == "random" else _pair(r, "start_mm", R),
        settings=tuple(robots.check_keys(r, R, ProblemError).items()),
    )


def _constraints(c: dict, C: str) -> Limits:
    return Limits(**{key: float(_num(c, key, C, positive=True)) for key in LIMIT_KEYS if key in c})


def problem_from_dict(data: dict, source: str = "<dict>", default_name: str = "problem") -> Problem:
    """Build a :class:`Problem` from a parsed TOML/JSON dictionary, validating every key.

    Each table becomes its section (:class:`Workspace`, the phantom,
    :class:`ModelConfig`, :class:`RobotConfig`, :class:`~rasec_opt.limits.Limits`).
    """
    _check_keys(data, _TOP, source)
    if isinstance(data.get("robot"), dict):  # a model not registered is named before the keys only it declares
        _choice(data["robot"], "model", f"{source}: robot", tuple(robots.robot_names()), robots.default_robot())
    sections = {**_SECTIONS, "robot": _SECTIONS["robot"] | set(robots.key_names(renamed=True))}
    tables = {sec: _table(data, sec, keys, f"{source}: {sec}") for sec, keys in sections.items()}
    ws = _workspace(tables["workspace"], f"{source}: workspace")
    model = _model(tables["model"], f"{source}: model")
    phantom = (_phantom(tables["phantom"], f"{source}: phantom", source, ws, model.soft_when)
               if "phantom" in data else None)
    robot = _robot(tables["robot"], f"{source}: robot")
    constraints = _constraints(tables["constraints"], f"{source}: constraints")
    n_probes = data.get("n_probes", 60)
    if isinstance(n_probes, bool) or not isinstance(n_probes, int) or not 1 <= n_probes <= MAX_PROBES:
        raise ProblemError(f"{source}: n_probes: expected an integer in 1..{MAX_PROBES}, got {shown(n_probes)}")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise ProblemError(f"{source}: name: expected a plain name (letters, digits, '_', '-', '.'; "
                           f"at most 64, not starting with '.' or '-'), got {shown(name)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ProblemError(f"{source}: description: expected a string, got {shown(description)}")
    prob = Problem(name=name, description=description, n_probes=n_probes, workspace=ws, phantom=phantom,
                   model=model, robot_config=robot, constraints=constraints, source=source)
    validate_problem(prob)
    return prob


def problem_to_dict(p: Problem) -> dict[str, Any]:
    """The problem in the file schema (regions as explicit polygons): round-trips
    through :func:`problem_from_dict`. Used by saved planner states.

    Every section is written key for key; infinite constraints (none) are left out.
    """
    d: dict[str, Any] = {
        "name": p.name,
        "n_probes": p.n_probes,
        "workspace": {"size_mm": list(p.workspace.size_mm), "spacing_mm": p.workspace.spacing_mm},
        "model": {**_plain(p.model), "params": dict(p.model.params)},
        "robot": {k: list(v) if isinstance(v, tuple) else v for k, v in p.robot_config.as_dict().items()},
        "constraints": {k: v for k, v in _plain(p.constraints).items() if math.isfinite(v)},
    }
    if p.description:
        d["description"] = p.description
    ph = p.phantom
    if ph is not None:
        d["phantom"] = {"softness_inside": ph.softness_inside, "softness_outside": ph.softness_outside,
                        "noise_std": ph.noise_std, "outlier_rate": ph.outlier_rate, "outlier_kind": ph.outlier_kind}
        if isinstance(ph, ImagePhantom):
            d["phantom"].update(image=ph.path, pixel_mm=ph.pixel_mm, origin_mm=list(ph.origin_mm))
        else:
            d["phantom"]["regions"] = [{"shape": "polygon", "vertices_mm": [list(v) for v in r.vertices_mm]}
                                       for r in ph.regions]
    return d


def _plain(section: Any) -> dict[str, Any]:
    """A section's keys with tuples as lists (the file schema)."""
    return {f.name: list(v) if isinstance(v := getattr(section, f.name), tuple) else v for f in fields(section)}
