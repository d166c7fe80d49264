"""Solvers: every way of choosing the next probe, registered by name.

Importing this package registers all built-in solvers; ``make_solver(name,
**options)`` builds one and ``solver_names()`` lists them.
"""

from .base import Proposal, Solver, SolverError, make_solver, register, solver_names
from . import grid_exact, scoring  # noqa: F401  (registers the built-in solvers)
from . import multistep  # noqa: F401

__all__ = ["Proposal", "Solver", "SolverError", "make_solver", "register", "solver_names"]
