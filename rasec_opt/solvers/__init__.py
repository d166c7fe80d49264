"""Solvers: every way of choosing the next probe, registered by name.

Importing this package registers all built-in solvers; ``make_solver(name,
**options)`` builds one and ``solver_names()`` lists them.
"""

from . import bands, boundary, casadi_joint, edge, grid_exact, lattice, multistep, route, scoring  # noqa: F401  (registers them)
from .base import Proposal, Solver, SolverError, make_solver, register, solver_names

__all__ = ["Proposal", "Solver", "SolverError", "make_solver", "register", "solver_names"]
