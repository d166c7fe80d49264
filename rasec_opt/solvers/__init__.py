"""Solvers: every way of choosing the next probe, registered by name.

Each module of this package that defines a solver registers it with
:func:`register`; importing the package imports every module in it (so a new
solver is just a new module), ``make_solver(name, **options)`` builds one and
``solver_names()`` lists them.
"""

import importlib
import pkgutil

from .base import Proposal, Solver, SolverError, make_solver, register, solver_class, solver_names
from .kit import SolverContext, SolverOptions, option

for _mod in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    if not _mod.startswith("_"):
        importlib.import_module(f"{__name__}.{_mod}")

__all__ = [
    "Proposal",
    "Solver",
    "SolverContext",
    "SolverError",
    "SolverOptions",
    "make_solver",
    "option",
    "register",
    "solver_class",
    "solver_names",
]
