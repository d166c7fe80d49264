"""What every solver takes and returns, and the registry by name."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..acquisition import StepState

__all__ = ["Proposal", "Solver", "SolverError", "argmax_first", "check_nonneg", "check_unit", "make_solver", "register", "solver_names"]


class SolverError(ValueError):
    """Unknown solver name or option."""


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
    """Base class: ``propose(state) -> Proposal``; ``reset(problem, rng)`` per episode."""

    name: str = "solver"

    def reset(self, problem: Any, rng: np.random.Generator) -> None:
        """Forget per-episode state (called once before the first step)."""

    def propose(self, state: StepState) -> Proposal:
        raise NotImplementedError

    def options(self) -> dict[str, Any]:
        return {}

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
    """Build a registered solver; unknown names or options raise :class:`SolverError`."""
    if name not in _REGISTRY:
        raise SolverError(f"solver: expected one of {solver_names()}, got {name!r}")
    cls = _REGISTRY[name]
    params = inspect.signature(cls.__init__).parameters
    allowed = [p for p in params if p != "self"]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise SolverError(f"solver {name}: unknown option {unknown[0]!r}; expected some of {allowed}")
    try:
        return cls(**options)
    except (TypeError, ValueError) as exc:
        raise SolverError(f"solver {name}: {exc}") from None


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
