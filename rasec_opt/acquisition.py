"""Acquisition terms of RASEC (Eq. 6-10) and the baselines' scores.

All functions read a :class:`StepState` — the posterior on the grid and the
robot's state — and return one score per grid point (N,). Larger is better.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .gp import GridGP
from .limits import paced_allowance
from .numerics import nearest_grid_index, normal_cdf, normalize
from .robots import rotation_deg
from .variance_reduction import covariance_row_norms

__all__ = [
    "StepState",
    "ei_score",
    "evr_score",
    "ils_ucb_score",
    "minus_energy",
    "normalize",
    "phi_terms",
    "rasec_score",
]


@dataclass
class StepState:
    """What every solver sees at step t (all grid arrays have length N).

    Units: points in mm, angles in degrees, ``level`` in softness units.
    ``prev_mm`` is x_{t−1} (the robot's current probe position; before the
    first probe, the start position) and ``prev_base_deg`` its base angle.
    ``max_step_mm`` and ``max_base_rotation_deg`` are the per-step limits M
    and N; ``travel_left_mm`` and ``rotation_left_deg`` what is left of the
    episode budgets before this step (``inf``: no budget); ``probes_left`` the
    probes of the episode still to make, this one included (``None``: unknown,
    then the budgets are not paced). A move is feasible when it is within
    :attr:`step_limit_mm` and :attr:`rotation_limit_deg`: the per-step limits
    and the paced share of the budgets (:meth:`allowance`).
    ``doubtful`` (one flag per reading of ``gp``, in its order) marks the readings the
    planner's outlier screen cannot vouch for (see :meth:`~rasec_opt.planner.Planner.state`);
    None when every reading is taken as it is.
    """

    grid: np.ndarray
    mu: np.ndarray
    sigma: np.ndarray
    level: float
    prev_mm: np.ndarray
    prev_base_deg: float
    grid_base_deg: np.ndarray
    probed: np.ndarray
    gp: GridGP
    t: int
    max_step_mm: float = math.inf
    max_base_rotation_deg: float = math.inf
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    spacing_mm: float = 1.0
    shape: tuple[int, int] | None = None
    prev_joints_deg: np.ndarray | None = None
    robot: object | None = None
    travel_left_mm: float = math.inf
    rotation_left_deg: float = math.inf
    doubtful: np.ndarray | None = None
    probes_left: int | None = None

    @property
    def step_limit_mm(self) -> float:
        """The travel allowed in this step: min(M, the paced travel allowance), >= 0 (:meth:`allowance`)."""
        return max(0.0, min(self.max_step_mm, self.allowance()[0]))

    @property
    def rotation_limit_deg(self) -> float:
        """The base rotation allowed in this step: min(N, the paced rotation allowance), >= 0."""
        return max(0.0, min(self.max_base_rotation_deg, self.allowance()[1]))

    @property
    def rotation_quantum_deg(self) -> float:
        """The base rotation a one-spacing move typically needs (deg): the median over the grid of the
        smaller rotation of the x and y neighbour moves (planar: about 0.25°; UR5: about 0.04°)."""
        q = self.__dict__.get("_rq")
        if q is None:
            b = np.asarray(self.grid_base_deg, dtype=float)
            shape = tuple(self.shape) if self.shape is not None else None
            q = self.__dict__["_rq"] = _rotation_quantum_deg(b.tobytes(), shape)
        return q

    def allowance(self, steps: int = 1) -> tuple[float, float]:
        """Travel (mm) and base rotation (deg) the next ``steps`` probes may spend of the budgets.

        What is left of each budget, paced over :attr:`probes_left` by
        :func:`~rasec_opt.limits.paced_allowance` (quanta: one grid spacing of
        travel, :attr:`rotation_quantum_deg`); without ``probes_left``, simply
        what is left. ``inf``: no budget.
        """
        tl, rl = max(0.0, self.travel_left_mm), max(0.0, self.rotation_left_deg)
        if self.probes_left is None:
            return tl, rl
        return (paced_allowance(tl, self.probes_left, self.spacing_mm, steps),
                paced_allowance(rl, self.probes_left, self.rotation_quantum_deg, steps))

    @property
    def distance_mm(self) -> np.ndarray:
        """‖x − x_{t−1}‖ for every grid point."""
        d = self.__dict__.get("_dist")
        if d is None:
            d = np.hypot(self.grid[:, 0] - self.prev_mm[0], self.grid[:, 1] - self.prev_mm[1])
            self.__dict__["_dist"] = d
        return d

    def nearest_index(self, point_mm: np.ndarray) -> int:
        """Grid index nearest ``point_mm`` (exact halves go to the lower index)."""
        shape = self.shape if self.shape is not None else (round(math.sqrt(len(self.grid))),) * 2
        return nearest_grid_index(point_mm, self.grid[0], self.spacing_mm, shape)

    @property
    def rotation_deg(self) -> np.ndarray:
        """|β(x) − β_{t−1}| for every grid point."""
        r = self.__dict__.get("_rot")
        if r is None:
            r = rotation_deg(self.prev_base_deg, self.grid_base_deg)
            self.__dict__["_rot"] = r
        return r

    def feasible_mask(self, slack: float = 1e-9) -> np.ndarray:
        """Grid points within the hard limits of Eq. 1 (b, c) and the remaining episode budgets."""
        return (self.distance_mm <= self.step_limit_mm + slack) & (
            self.rotation_deg <= self.rotation_limit_deg + slack
        )


def phi_terms(s: StepState) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Φ1..Φ4 of Eq. 7-10, each normalised over the whole grid."""
    return (
        normalize(s.sigma),
        normalize(np.abs(s.mu - s.level)),
        normalize(s.distance_mm),
        normalize(s.rotation_deg),
    )


def minus_energy(score: np.ndarray, s: StepState, K_d: float, K_beta: float,
                 at: np.ndarray | None = None) -> np.ndarray:
    """``score − K_d Φ3 − K_β Φ4`` (Eq. 6's energy terms), Φ normalised over the whole
    grid and read at indices ``at`` (all points when ``None``, then ``score`` is (N,))."""
    if K_d:
        score = score - K_d * normalize(s.distance_mm, at=at)
    if K_beta:
        score = score - K_beta * normalize(s.rotation_deg, at=at)
    return score


def rasec_score(s: StepState, theta: float = 0.5, K_d: float = 0.5, K_beta: float = 0.5) -> np.ndarray:
    """Eq. 6: (1−θ)Φ1 − θΦ2 − K_d Φ3 − K_β Φ4 (RAS: K_d = K_β = 0)."""
    score = (1.0 - theta) * normalize(s.sigma) - theta * normalize(np.abs(s.mu - s.level))
    return minus_energy(score, s, K_d, K_beta)


def ils_ucb_score(s: StepState, theta: float = 0.5) -> np.ndarray:
    """ILS-UCB (Garg et al. 2016): (1−θ)σ − θ|μ − h|, not normalised."""
    return (1.0 - theta) * s.sigma - theta * np.abs(s.mu - s.level)


def ei_score(s: StepState, xi: float = 0.0) -> np.ndarray:
    """Expected improvement over the softest value seen so far (softer = larger)."""
    if s.gp.n == 0:
        return s.sigma.copy()
    best = float(np.max(s.gp.y)) + xi
    sig = np.maximum(s.sigma, 1e-12)
    z = (s.mu - best) / sig
    return (s.mu - best) * normal_cdf(z) + sig * np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)


def evr_score(s: StepState) -> np.ndarray:
    """Expected variance reduction Σᵢ Cov(xᵢ, x)² / (Var(x) + σ_n²) of a probe at every grid point x.

    Exact for all N points (:func:`~rasec_opt.variance_reduction.covariance_row_norms`:
    FFT convolutions on a regular grid, O(n·N log N) per step; dense blocks otherwise).
    The numerator is capped at its Cauchy-Schwarz bound Var(x)·Σᵢ Var(xᵢ), which the
    exact value never exceeds: at well-known points (Var ≈ 0) that keeps rounding
    error from being amplified by the small denominator.
    """
    gp = s.gp
    var = s.sigma**2
    S = np.minimum(covariance_row_norms(gp.kernel, gp.grid, gp.grid_rows()), var * float(var.sum()))
    return S / (var + gp.noise_var + 1e-12)


@lru_cache(maxsize=16)
def _rotation_quantum_deg(grid_base_deg: bytes, shape: tuple[int, int] | None) -> float:
    """:attr:`StepState.rotation_quantum_deg` of a grid's base angles (float64 bytes): the same for
    every step of an episode, so computed once for it."""
    if shape is None or min(shape) < 2:
        return 0.0
    B = np.frombuffer(grid_base_deg, dtype=float).reshape(shape)
    dx = rotation_deg(B[:-1, :-1], B[:-1, 1:])
    dy = rotation_deg(B[:-1, :-1], B[1:, :-1])
    return float(np.median(np.minimum(dx, dy)))
