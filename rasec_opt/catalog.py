"""What problem files and solver presets are available, with their descriptions.

``rasec-opt problems`` and ``rasec-opt presets`` print these rows; each is a
dict with ``name``, ``description`` (the file's ``description`` key),
``summary`` (probes, patch size in mm, kernel, robot and limits; or the
preset's solver and problem overrides) and ``path`` (where it was found, see
:mod:`rasec_opt.datafiles`).
"""

from __future__ import annotations

import math

from .presets import load_preset, preset_paths
from .problem import load_problem, problem_paths

__all__ = ["preset_rows", "problem_rows"]


def problem_rows() -> list[dict[str, str]]:
    """One row per problem file found (sorted by name); a bad file raises its ProblemError."""
    rows = []
    for path in problem_paths():
        p = load_problem(path)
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


def preset_rows() -> list[dict[str, str]]:
    """One row per preset file found (sorted by name); a bad file raises its PresetError."""
    rows = []
    for path in preset_paths():
        pr = load_preset(path)
        parts = [pr.solver] + (["slow"] if pr.slow else [])
        parts += [f"{k} = {v}" for k, v in pr.problem.items()]
        rows.append({"name": pr.name, "description": pr.description, "summary": ", ".join(parts),
                     "path": str(path)})
    return rows
