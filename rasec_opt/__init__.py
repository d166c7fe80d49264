"""rasec-opt: energy-constrained active palpation planning.

Start with :class:`Planner` (ask/tell), :func:`load_problem` and
:func:`run_episode`; solvers are listed by :func:`solver_names`.
"""

from .episode import EpisodeResult, run_episode
from .gp import GPNumericalError, GridGP
from .kernels import OU, SE, SEOU, TP, Kernel
from .incision import Incision, Zone, incision_zones
from .metrics import prf1
from .phantoms import Phantom, Polygon, Probe, Rect, random_rings
from .planner import Estimate, Planner, PlannerError
from .problem import Problem, ProblemError, Workspace, load_problem, problem_from_dict
from .robots import PlanarRobot, Robot
from .solvers import Proposal, Solver, SolverError, make_solver, register, solver_names

__version__ = "0.1.0"

__all__ = [
    "OU",
    "SE",
    "SEOU",
    "TP",
    "EpisodeResult",
    "Estimate",
    "GPNumericalError",
    "GridGP",
    "Incision",
    "Kernel",
    "Phantom",
    "PlanarRobot",
    "Planner",
    "PlannerError",
    "Polygon",
    "Probe",
    "Problem",
    "ProblemError",
    "Proposal",
    "Rect",
    "Robot",
    "Solver",
    "SolverError",
    "Workspace",
    "Zone",
    "incision_zones",
    "load_problem",
    "make_solver",
    "prf1",
    "problem_from_dict",
    "random_rings",
    "register",
    "run_episode",
    "solver_names",
]
