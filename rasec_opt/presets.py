"""Solver presets: the benchmark's columns, one TOML file each under ``solvers/``.

A preset names a registered solver, its options and the problem overrides it
needs (hard limits, robot, kernel). Its name is the file's stem::

    # solvers/grid_exact_hybrid.toml
    solver = "grid_exact"                  # a name in rasec_opt.solver_names()
    description = "Eq. 1, hard limits, K_d = K_beta = 0.1"
    slow = false                           # true: left out of `rasec-opt bench` defaults
    order = 40                             # column position (default 100, then by name)

    [options]                              # keyword arguments of the solver
    theta = 0.5
    K_d = 0.1
    K_beta = 0.1

    [problem]                              # overrides applied to every problem
    max_step_mm = 10.0                     # M
    max_base_rotation_deg = 5.0            # N
    # total_travel_mm = 400.0              # episode travel budget
    # total_base_rotation_deg = 190.0      # episode base-rotation budget
    # robot = "ur5"                        # a registered robot
    # kernel = "SE"                        # SE | OU | TP | SE-OU
    # kernel_params = { l_mm = 4.0 }       # replaces the problem's parameters
    # prior_mean = 0.0                     # "level" (default) or a number

Every key is checked when the file is loaded: an unknown key, a wrong type, a
solver that is not registered or an option the solver does not take raises
:class:`PresetError` naming the file and the key.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import config, robots
from .datafiles import data_files, shipped_dir
from .inert import shown
from .kernels import kernel_from_spec
from .limits import LIMIT_KEYS
from .problem import Problem, ProblemError
from .solvers import SolverError, make_solver, solver_names

__all__ = [
    "PRESETS_DIR",
    "PROBLEM_KEYS",
    "Preset",
    "PresetError",
    "default_presets",
    "load_preset",
    "load_presets",
    "preset_from_dict",
    "preset_paths",
]

PRESETS_DIR = shipped_dir("solvers")

_TOP = {"solver", "description", "slow", "order", "options", "problem"}
#: A preset's ``[problem]`` keys: key -> (section of :class:`~rasec_opt.problem.Problem`, its key).
PROBLEM_KEYS: dict[str, tuple[str, str]] = {
    **{k: ("constraints", k) for k in LIMIT_KEYS},
    "robot": ("robot_config", "model"),
    "kernel": ("model", "kernel"),
    "kernel_params": ("model", "params"),
    "prior_mean": ("model", "prior_mean"),
}


class PresetError(SolverError):
    """A solver preset is invalid; the message names the file and the key."""


@dataclass(frozen=True)
class Preset:
    """One benchmark column: solver, options and problem overrides.

    ``problem`` holds overrides by preset key (``max_step_mm``,
    ``max_base_rotation_deg``, ``total_travel_mm``, ``total_base_rotation_deg``,
    ``robot``, ``kernel``, ``kernel_params``, ``prior_mean``).
    Presets are small and picklable (they travel to worker processes).
    """

    name: str
    solver: str
    options: dict[str, Any] = field(default_factory=dict)
    problem: dict[str, Any] = field(default_factory=dict)
    slow: bool = False
    description: str = ""
    order: int = 100
    source: str = "<preset>"

    def apply(self, problem: Problem) -> Problem:
        """``problem`` with this preset's overrides (re-validated).

        Each key of ``[problem]`` sets one key of a problem section
        (:data:`PROBLEM_KEYS`); a new ``kernel`` starts from ``kernel_params``
        (or the kernel's defaults), never from the problem's own parameters.
        """
        if not self.problem:
            return problem
        tables: dict[str, dict[str, Any]] = {}
        for key, value in self.problem.items():
            sec, name = PROBLEM_KEYS[key]
            tables.setdefault(sec, {})[name] = float(value) if sec == "constraints" else value
        if "kernel" in self.problem or "kernel_params" in self.problem:
            tables["model"]["params"] = dict(self.problem.get("kernel_params", {}))
        try:
            return problem.with_overrides(**tables)
        except ProblemError as exc:
            raise PresetError(f"{self.source}: problem: does not apply to {problem.name}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (name, solver, options, problem overrides, slow, order, description)."""
        return {"name": self.name, "solver": self.solver, "options": dict(self.options),
                "problem": dict(self.problem), "slow": self.slow, "order": self.order, "description": self.description}


# ------------------------------------------------------------------ loading
def preset_paths(directory: Path | None = None) -> list[Path]:
    """Every preset file (sorted by name): the user's folders, ``./solvers/``, the shipped ones.

    With ``directory``, only the files in that folder. See :mod:`rasec_opt.datafiles`.
    """
    return data_files("solvers", directory)


def load_preset(name_or_path: str | Path) -> Preset:
    """Load and validate ``solvers/NAME.toml`` (by name or path)."""
    if not isinstance(name_or_path, (str, os.PathLike)) or not str(name_or_path):
        raise PresetError(f"preset: expected a preset name or a .toml path, got {shown(name_or_path)}")
    # a .toml path or one with a folder counts as a path: a bare name is looked up in the preset folders
    text = str(name_or_path)
    as_path = Path(name_or_path).suffix == ".toml" or "/" in text or os.sep in text
    path, data = config.read_toml(name_or_path, "solvers", "solver preset", "presets", PresetError, as_path=as_path)
    return preset_from_dict(data, name=path.stem, source=str(path))


def load_presets(names: list[str] | None = None, include_slow: bool = False) -> list[Preset]:
    """The named presets, or every preset in ``solvers/`` (without the slow ones unless asked)."""
    if names:
        return [load_preset(n) for n in names]
    return default_presets(include_slow=include_slow)


def default_presets(include_slow: bool = False, directory: Path | None = None) -> list[Preset]:
    """Every preset in ``solvers/`` that is not marked ``slow`` (file-name order)."""
    out = sorted((load_preset(p) for p in preset_paths(directory)), key=lambda p: (p.order, p.name))
    return [p for p in out if include_slow or not p.slow]


def preset_from_dict(data: dict, name: str = "preset", source: str = "<dict>") -> Preset:
    """Build a :class:`Preset` from a parsed TOML dictionary, validating every key."""
    config.check_keys(data, _TOP, source, PresetError)
    solver = data.get("solver")
    if solver is None:
        raise PresetError(f"{source}: solver: missing (required: one of {solver_names()})")
    if not isinstance(solver, str):
        raise PresetError(f"{source}: solver: expected a solver name (string), got {shown(solver)}")
    if solver not in solver_names():
        raise PresetError(
            f"{source}: solver: {shown(solver)} is not a registered solver; expected one of {solver_names()} "
            "(a solver registers itself when rasec_opt.solvers imports its module)"
        )
    slow = data.get("slow", False)
    if not isinstance(slow, bool):
        raise PresetError(f"{source}: slow: expected true or false, got {shown(slow)}")
    order = data.get("order", 100)
    if isinstance(order, bool) or not isinstance(order, int):
        raise PresetError(f"{source}: order: expected an integer, got {shown(order)}")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise PresetError(f"{source}: description: expected a string, got {shown(desc)}")
    options = data.get("options", {})
    if not isinstance(options, dict):
        raise PresetError(f"{source}: options: expected a table of solver options, got {shown(options)}")
    try:
        make_solver(solver, **options)
    except SolverError as exc:
        where = f"options.{exc.option}" if exc.option else "options"
        raise PresetError(f"{source}: {where}: {exc}") from None
    prob = data.get("problem", {})
    if not isinstance(prob, dict):
        raise PresetError(f"{source}: problem: expected a table of problem overrides, got {shown(prob)}")
    unknown = sorted(set(prob) - set(PROBLEM_KEYS))
    if unknown:
        raise PresetError(f"{source}: problem.{unknown[0]}: unknown key; expected some of {sorted(PROBLEM_KEYS)}")
    P = f"{source}: problem"
    for key in LIMIT_KEYS:
        if key in prob and not (config.is_number(prob[key]) and prob[key] > 0):
            raise PresetError(f"{P}.{key}: expected a positive number, got {shown(prob[key])}")
    if "robot" in prob:
        config.choice(prob, "robot", P, tuple(robots.robot_names()), robots.default_robot(), error=PresetError)
    if "prior_mean" in prob:
        config.word_or_number(prob, "prior_mean", P, ("level",), "level", error=PresetError)
    if "kernel_params" in prob and not isinstance(prob["kernel_params"], dict):
        raise PresetError(f"{source}: problem.kernel_params: expected a table, got {shown(prob['kernel_params'])}")
    if "kernel" in prob:
        try:
            kernel_from_spec(prob["kernel"], prob.get("kernel_params", {}), where=f"{source}: problem")
        except ValueError as exc:
            raise PresetError(str(exc)) from None
    return Preset(name=name, solver=solver, options=dict(options), problem=dict(prob), slow=slow,
                  description=desc, order=order, source=source)
