"""What problem files and solver presets are available, with their descriptions.

``rasec-opt problems`` and ``rasec-opt presets`` print these rows; each is a
dict with ``name``, ``description`` (the file's ``description`` key),
``summary`` (probes, patch size in mm, kernel, robot and limits; or the
preset's solver and problem overrides) and ``path`` (where it was found, see
:mod:`rasec_opt.datafiles`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .presets import PresetError, load_preset, preset_paths
from .problem import ProblemError, load_problem, problem_paths

__all__ = ["preset_rows", "problem_rows"]

Invalid = list[tuple[str, str]]


def _loaded(paths: list[Path], load: Callable[[Path], Any], errors: tuple[type[Exception], ...],
            invalid: Invalid | None):
    """(path, loaded) for each file that loads; the others raise, or go to ``invalid``."""
    for path in paths:
        try:
            yield path, load(path)
        except errors as exc:
            if invalid is None:
                raise
            msg = " ".join(str(exc).split()) or type(exc).__name__
            invalid.append((str(path), msg if str(path) in msg else f"{path}: {msg}"))


def problem_rows(invalid: Invalid | None = None) -> list[dict[str, str]]:
    """One row per problem file found (sorted by name); a bad file raises its ProblemError
    (or, given the list ``invalid``, is reported there and left out)."""
    rows = []
    for path, p in _loaded(problem_paths(), load_problem, (ProblemError, OSError), invalid):
        parts = [f"{p.n_probes} probes", f"{p.workspace.size_mm[0]:g} x {p.workspace.size_mm[1]:g} mm",
                 p.model.kernel, p.robot_config.model]
        if math.isfinite(p.constraints.max_step_mm):
            parts.append(f"M {p.constraints.max_step_mm:g} mm")
        if math.isfinite(p.constraints.max_base_rotation_deg):
            parts.append(f"N {p.constraints.max_base_rotation_deg:g} deg")
        if getattr(p.phantom, "random", None) is not None:
            parts.append("random layout per seed")
        rows.append({"name": path.stem, "description": p.description, "summary": ", ".join(parts),
                     "path": str(path)})
    return rows


def preset_rows(invalid: Invalid | None = None) -> list[dict[str, str]]:
    """One row per preset file found (sorted by name); a bad file raises its PresetError
    (or, given the list ``invalid``, is reported there and left out)."""
    rows = []
    for path, pr in _loaded(preset_paths(), load_preset, (PresetError, OSError), invalid):
        parts = [pr.solver] + (["slow"] if pr.slow else [])
        parts += [f"{k} = {v}" for k, v in pr.problem.items()]
        rows.append({"name": pr.name, "description": pr.description, "summary": ", ".join(parts),
                     "path": str(path)})
    return rows
