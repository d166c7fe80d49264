"""What every solver takes and returns, and the registry by name."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..acquisition import StepState
from .kit import OptionError, SolverContext, SolverOptions

__all__ = ["Proposal", "Solver", "SolverError", "argmax_first", "check_nonneg", "check_unit", "make_solver", "register", "solver_class", "solver_names"]


class SolverError(ValueError):
    """Unknown solver name or a bad option; ``option`` names the option when there is one."""

    def __init__(self, message: str, option: str | None = None):
        super().__init__(message)
        self.option = option


@dataclass
class Proposal:
    """A solver's answer: where to probe next.

    ``point_mm`` (2,) in the workspace frame; ``index`` its grid index (or
    ``None`` off the grid); ``joints_deg`` (6,) when the robot model has
    joints; ``objective`` the value of the solver's own objective;
    ``feasible`` whether the move satisfies both hard limits; ``diagnostics``
    solver-specific facts (time_ms, status, iterations, fallback, …).
    """

    point_mm: np.ndarray
    index: int | None
    objective: float
    feasible: bool = True
    joints_deg: np.ndarray | None = None
    diagnostics: dict[str, Any] = field(default_factory=dict)


class Solver:
    """Base class: ``propose(state) -> Proposal``; ``reset(context, rng)`` per episode.

    A solver declares its options once, as ``Options`` (a
    :class:`~rasec_opt.solvers.kit.SolverOptions` dataclass); the constructor
    takes them as keywords, validates them and sets each as an attribute.
    """

    name: str = "solver"
    Options: ClassVar[type[SolverOptions]] = SolverOptions

    def __init__(self, **options: Any):
        try:
            self.opts = self.Options.build(options)
        except OptionError as exc:
            raise SolverError(f"solver {self.name}: {exc}", option=exc.option) from None
        for k, v in self.opts.to_dict().items():
            setattr(self, k, v)

    def reset(self, context: SolverContext, rng: np.random.Generator) -> None:
        """Forget per-episode state (called once before the first step).

        ``context`` holds the workspace, robot, kernel and level — never the phantom.
        """

    def propose(self, state: StepState) -> Proposal:
        raise NotImplementedError

    def options(self) -> dict[str, Any]:
        """Every option by name: ``type(self)(**solver.options())`` rebuilds the same solver."""
        return self.opts.to_dict()

    def estimate(self, state: StepState) -> np.ndarray | None:
        """The solver's own map of softness on the grid (N,), or ``None`` for the GP mean.

        A solver that keeps a better model of the region than the planner's GP
        (learned hyperparameters, a shape model, a classifier) returns its
        posterior mean here; the planner's region is then {estimate ≥ h}.
        It sees only the StepState, never the truth.
        """
        return None


_REGISTRY: dict[str, Callable[..., Solver]] = {}


def register(name: str) -> Callable[[type], type]:
    """Class decorator: make a solver available to :func:`make_solver` by ``name``."""

    def deco(cls: type) -> type:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def solver_names() -> list[str]:
    return sorted(_REGISTRY)


def make_solver(name: str, **options: Any) -> Solver:
    """Build a registered solver; unknown names or bad options raise :class:`SolverError`."""
    if name not in _REGISTRY:
        raise SolverError(f"solver: expected one of {solver_names()}, got {name!r}")
    return _REGISTRY[name](**options)


def solver_class(name: str) -> type[Solver]:
    """The registered class of solver ``name`` (its ``Options`` describe its options)."""
    if name not in _REGISTRY:
        raise SolverError(f"solver: expected one of {solver_names()}, got {name!r}")
    return _REGISTRY[name]


def argmax_first(score: np.ndarray, allowed: np.ndarray | None = None) -> int:
    """Index of the largest score among ``allowed`` (lowest index wins ties)."""
    s = np.where(allowed, score, -np.inf) if allowed is not None else score
    return int(np.argmax(s))


def check_unit(name: str, v: float) -> float:
    """``v`` as a float in [0, 1], else ValueError naming the option."""
    v = float(v)
    if not (math.isfinite(v) and 0.0 <= v <= 1.0):
        raise ValueError(f"{name}: expected a number in [0, 1], got {v}")
    return v


def check_nonneg(name: str, v: float) -> float:
    """``v`` as a finite float >= 0, else ValueError naming the option."""
    v = float(v)
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name}: expected a number >= 0, got {v}")
    return v
