"""rasec-opt: energy-constrained active palpation planning.

Start with :class:`Planner` (ask/tell), :func:`load_problem` and
:func:`run_episode`; solvers are listed by :func:`solver_names`, presets by
``rasec-opt presets``.

The names below load on first use (PEP 562), so ``import rasec_opt`` and
``rasec-opt --help`` stay light; ``from rasec_opt import Planner`` imports
what the planner needs, and casadi, cvxpy and pinocchio load only when a
solver or robot model uses them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # for type checkers and the API reference; at run time see __getattr__
    from .band_family import RING_FAMILY, BandFamily, FamilyError
    from .episode import EpisodeResult, run_episode
    from .gp import GPNumericalError, GridGP
    from .images import ImagePhantom
    from .incision import Incision, Zone, incision_zones
    from .kernels import OU, SE, SEOU, TP, Kernel
    from .limits import Limits
    from .metrics import prf1
    from .phantoms import Phantom, PhantomReadings, Polygon, Probe, RandomLayout, Rect, random_rings
    from .planner import Estimate, Planner, PlannerError
    from .planner_setup import SessionOptions
    from .presets import Preset, PresetError, load_preset
    from .problem import (
        ModelConfig,
        Problem,
        ProblemError,
        RobotConfig,
        Workspace,
        load_problem,
        problem_from_dict,
    )
    from .readings import Readings, ReadingsError, read_readings
    from .regions.background_gp import BackgroundGP
    from .regions.band_model import BandModel
    from .regions.base import RegionData, RegionFit, RegionModel, fit_region
    from .regions.evidence import EvidenceFit, EvidenceMap, evidence_estimate
    from .regions.gp_level import GPLevelSet
    from .regions.registry import region_model, region_model_names
    from .robots import PlanarRobot, Robot, RobotKey, RobotModel, register_robot, robot_names
    from .screen import Screen
    from .sensor import Sensor
    from .shapes import ShapeLayout, random_shapes
    from .solvers import Proposal, Solver, SolverError, make_solver, register, solver_names

#: the version, written once in pyproject.toml (rasec_opt.version)
__version__: str = importlib.import_module(".version", __name__).VERSION


#: public name -> the module (inside rasec_opt) that defines it
_WHERE: dict[str, str] = {
    "BandModel": "regions.band_model",
    "EvidenceFit": "regions.evidence",
    "EvidenceMap": "regions.evidence",
    "GPLevelSet": "regions.gp_level",
    "BackgroundGP": "regions.background_gp",
    "RegionData": "regions.base",
    "RegionFit": "regions.base",
    "RegionModel": "regions.base",
    "evidence_estimate": "regions.evidence",
    "region_model": "regions.registry",
    "region_model_names": "regions.registry",
    "fit_region": "regions.base",
    "BandFamily": "band_family",
    "FamilyError": "band_family",
    "RING_FAMILY": "band_family",
    "EpisodeResult": "episode",
    "Estimate": "planner",
    "GPNumericalError": "gp",
    "GridGP": "gp",
    "ImagePhantom": "images",
    "Incision": "incision",
    "Kernel": "kernels",
    "Limits": "limits",
    "ModelConfig": "problem",
    "OU": "kernels",
    "Phantom": "phantoms",
    "PhantomReadings": "phantoms",
    "Sensor": "sensor",
    "SessionOptions": "planner_setup",
    "PlanarRobot": "robots",
    "Planner": "planner",
    "PlannerError": "planner",
    "Polygon": "phantoms",
    "Preset": "presets",
    "PresetError": "presets",
    "Probe": "phantoms",
    "Problem": "problem",
    "ProblemError": "problem",
    "Proposal": "solvers",
    "RandomLayout": "phantoms",
    "Readings": "readings",
    "ReadingsError": "readings",
    "Rect": "phantoms",
    "Robot": "robots",
    "RobotConfig": "problem",
    "RobotKey": "robots",
    "RobotModel": "robots",
    "SE": "kernels",
    "SEOU": "kernels",
    "Screen": "screen",
    "ShapeLayout": "shapes",
    "Solver": "solvers",
    "SolverError": "solvers",
    "TP": "kernels",
    "Workspace": "problem",
    "Zone": "incision",
    "incision_zones": "incision",
    "load_preset": "presets",
    "load_problem": "problem",
    "make_solver": "solvers",
    "prf1": "metrics",
    "problem_from_dict": "problem",
    "random_rings": "phantoms",
    "random_shapes": "shapes",
    "read_readings": "readings",
    "register": "solvers",
    "register_robot": "robots",
    "robot_names": "robots",
    "run_episode": "episode",
    "solver_names": "solvers",
}

__all__ = [
    "OU",
    "RING_FAMILY",
    "SE",
    "SEOU",
    "TP",
    "BackgroundGP",
    "BandFamily",
    "BandModel",
    "EpisodeResult",
    "Estimate",
    "EvidenceFit",
    "EvidenceMap",
    "FamilyError",
    "GPLevelSet",
    "GPNumericalError",
    "GridGP",
    "ImagePhantom",
    "Incision",
    "Kernel",
    "Limits",
    "ModelConfig",
    "Phantom",
    "PhantomReadings",
    "PlanarRobot",
    "Planner",
    "PlannerError",
    "Polygon",
    "Preset",
    "PresetError",
    "Probe",
    "Problem",
    "ProblemError",
    "Proposal",
    "RandomLayout",
    "Readings",
    "ReadingsError",
    "Rect",
    "RegionData",
    "RegionFit",
    "RegionModel",
    "Robot",
    "RobotConfig",
    "RobotKey",
    "RobotModel",
    "Screen",
    "Sensor",
    "SessionOptions",
    "ShapeLayout",
    "Solver",
    "SolverError",
    "Workspace",
    "Zone",
    "evidence_estimate",
    "fit_region",
    "incision_zones",
    "load_preset",
    "load_problem",
    "make_solver",
    "prf1",
    "problem_from_dict",
    "random_rings",
    "random_shapes",
    "read_readings",
    "region_model",
    "region_model_names",
    "register",
    "register_robot",
    "robot_names",
    "run_episode",
    "solver_names",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'rasec_opt' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
