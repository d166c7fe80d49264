"""What every solver takes and returns, and the registry by name."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, get_args

import numpy as np

from ..acquisition import StepState
from ..bounds import GridCost
from ..inert import shown
from ..numerics import nearest_grid_index
from .kit import OptionError, SolverContext, SolverOptions

__all__ = ["FALLBACKS", "Fallback", "Proposal", "Solver", "SolverError", "argmax_first",
           "grid_index_at", "make_solver", "register", "solver_class", "solver_names", "stay_proposal"]

#: Why a proposal is not the solver's regular answer (``Proposal.fallback``; ``None``: it is).
#:
#: - ``"fresh"``: the solver's own plan offered no move (nothing it values is within reach); the
#:   unprobed grid point within this step's paced share that scores best on the solver's terms;
#: - ``"borrow"``: no unprobed grid point within this step's paced share of the budgets; one within
#:   the share of the next probes too (M, N and the budgets still hold);
#: - ``"base_fixed"``: no unprobed grid point within what is left of the budgets; a move off the
#:   grid that keeps the base angle (it spends travel only);
#: - ``"reprobe"``: no unprobed point is feasible; a feasible probed grid point is re-probed;
#: - ``"stay"``: no grid point is feasible; the probe stays exactly at x_{t−1} (always feasible);
#: - ``"timeout"``: in records of earlier versions only: the search hit its time or node limit before
#:   it found a plan (a search limit now shortens the horizon instead);
#: - ``"discrete"``: the continuous polish failed; the discrete plan is used;
#: - ``"grid"``: the continuous solver's answer was rejected; its grid reference is used;
#: - ``"error"``: the solver raised; a simpler solver answered instead;
#: - ``"guard"``: the planner's check found the proposal over a limit and replaced it by the stay;
#: - ``"budget_spent"``: the travel budget is spent (no move but the stay is left); the planner
#:   re-probes where the probe stands.
Fallback = Literal["fresh", "borrow", "base_fixed", "reprobe", "stay", "timeout", "discrete", "grid", "error", "guard", "budget_spent"]
FALLBACKS: tuple[str, ...] = get_args(Fallback)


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
    ``feasible`` whether the move satisfies every limit (M, N and the episode
    budgets; the planner re-checks it); ``fallback`` why this is not the
    solver's regular answer (see :data:`Fallback`; ``None``: it is);
    ``diagnostics`` solver-specific facts (time_ms, status, iterations, …).
    """

    point_mm: np.ndarray
    index: int | None
    objective: float
    feasible: bool = True
    joints_deg: np.ndarray | None = None
    diagnostics: dict[str, Any] = field(default_factory=dict)
    fallback: Fallback | None = None

    def __post_init__(self) -> None:
        if self.fallback is not None and self.fallback not in FALLBACKS:
            raise ValueError(f"fallback: expected one of {FALLBACKS} or None, got {shown(self.fallback)}")


class Solver:
    """Base class: ``propose(state) -> Proposal``; ``reset(context, rng)`` per episode.

    A solver declares its options once, as ``Options`` (a
    :class:`~rasec_opt.solvers.kit.SolverOptions` dataclass); the constructor
    takes them as keywords, validates them and sets each as an attribute.
    """

    name: str = "solver"
    Options: ClassVar[type[SolverOptions]] = SolverOptions
    #: True promises that every proposal obeys the hard limits (M, N and the
    #: remaining episode budgets of the StepState). The planner checks every
    #: proposal of every solver; a constrained solver's proposal over a limit is
    #: replaced by the stay move (``fallback = "guard"``), an unconstrained
    #: solver's is flagged ``feasible = False`` and its violations are counted.
    constrained: bool = False
    #: what the solver needs per grid point (bytes held, microseconds of work per step), for the
    #: cost check before a run (:mod:`rasec_opt.bounds`); every registered solver declares its own
    grid_cost: ClassVar[GridCost] = GridCost(bytes_per_point=0.0, us_per_point=0.0)

    @classmethod
    def grid_cost_for(cls, workspace: Any, limits: Any, options: dict[str, Any]) -> GridCost:
        """The per-point cost on ``workspace`` under ``limits`` with these options (default:
        :attr:`grid_cost`; a solver whose tables grow with M or an option says so here)."""
        return cls.grid_cost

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
        """The next probe for this step's state (the solver's one job); see :class:`Proposal`."""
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
    """Class decorator: make a solver available to :func:`make_solver` by ``name``.

    A name belongs to one class: registering a second class under it raises
    :class:`SolverError` naming both (the same class defined again, as a
    re-imported module does, replaces its older self).
    """

    def deco(cls: type) -> type:
        old = _REGISTRY.get(name)
        if old is not None and old is not cls and _qualname(old) != _qualname(cls):
            raise SolverError(f"solver {name!r}: already registered by {_qualname(old)}; "
                              f"{_qualname(cls)} needs another name")
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def _qualname(cls: Any) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def solver_names() -> list[str]:
    """The registered solver names, sorted (what ``solver=`` and presets accept)."""
    return sorted(_REGISTRY)


def make_solver(name: str, **options: Any) -> Solver:
    """Build a registered solver; unknown names or bad options raise :class:`SolverError`."""
    if name not in _REGISTRY:
        raise SolverError(f"solver: expected one of {solver_names()}, got {shown(name)}")
    return _REGISTRY[name](**options)


def solver_class(name: str) -> type[Solver]:
    """The registered class of solver ``name`` (its ``Options`` describe its options)."""
    if name not in _REGISTRY:
        raise SolverError(f"solver: expected one of {solver_names()}, got {shown(name)}")
    return _REGISTRY[name]


def grid_index_at(s: StepState, point_mm: np.ndarray, tol_mm: float = 1e-9) -> int | None:
    """The grid index of ``point_mm`` if it is a grid point (within ``tol_mm``), else None."""
    p = np.asarray(point_mm, dtype=float)
    if s.shape is not None:
        i = nearest_grid_index(p, s.grid[0], s.spacing_mm, s.shape)
    else:
        i = int(np.argmin(np.hypot(s.grid[:, 0] - p[0], s.grid[:, 1] - p[1])))
    g = s.grid[i]
    return i if abs(g[0] - p[0]) <= tol_mm and abs(g[1] - p[1]) <= tol_mm else None


def stay_proposal(s: StepState, fallback: Fallback = "stay", **diagnostics: Any) -> Proposal:
    """Re-probe exactly at x_{t−1}: zero travel and zero rotation, the one move that
    is always feasible (on the grid or off it). ``objective`` is 0: nothing is planned."""
    joints = None if s.prev_joints_deg is None else np.asarray(s.prev_joints_deg, dtype=float).copy()
    return Proposal(np.asarray(s.prev_mm, dtype=float).copy(), grid_index_at(s, s.prev_mm), 0.0, True,
                    joints_deg=joints, diagnostics=dict(diagnostics), fallback=fallback)


def argmax_first(score: np.ndarray, allowed: np.ndarray | None = None) -> int:
    """Index of the largest score among ``allowed`` (lowest index wins ties)."""
    s = np.where(allowed, score, -np.inf) if allowed is not None else score
    return int(np.argmax(s))
