"""The pieces of ``casadi_joint``'s NLP that are plain data and arithmetic: the grid's
normalisation constants, the Eq. 1 objective at one point with them, one built IPOPT
solver with its constraint rows, and the named layout of the step parameters."""

from __future__ import annotations

import numpy as np

from ..acquisition import StepState
from ..casadi_gp import SymbolicGP
from ..numerics import VectorLayout, minmax_span

__all__ = ["NLP", "STEP", "norm_constants", "objective_at"]


def norm_constants(s: StepState) -> list[tuple[float, float]]:
    """(lo, span) of σ, |μ − h|, distance and rotation over the grid (span 0: constant)."""
    return [minmax_span(v) for v in (s.sigma, np.abs(s.mu - s.level), s.distance_mm, s.rotation_deg)]


def objective_at(
    consts: list[tuple[float, float]],
    weights: tuple[float, float, float, float],
    sigma: float,
    dev: float,
    dist_mm: float,
    rot_deg: float,
) -> float:
    """G = w1 n(σ) − w2 n(|μ−h|) − w3 n(d) − w4 n(rot) with the grid's constants
    (the same value :func:`~rasec_opt.solvers.grid_exact.eq1_objective` gives at a grid point)."""
    g = 0.0
    for sign, w, (lo, span), v in zip((1, -1, -1, -1), weights, consts, (sigma, dev, dist_mm, rot_deg)):
        if w and span:
            g += sign * w * (v - lo) / span
    return float(g)


class NLP:
    """One built IPOPT solver (per size class of n_max) and its parameter layout."""

    def __init__(self, solver, sgp: SymbolicGP, rows: VectorLayout, lbg, ubg):
        self.solver = solver
        self.sgp = sgp
        self.rows = rows
        self.lbg = np.asarray(lbg, dtype=float)
        self.ubg = np.asarray(ubg, dtype=float)


#: the step parameters of the NLP: the level h, the normalisation (weight / span, minimum)
#: of the four terms, x_{t-1} (mm), and the rotation reference (joint mode: previous pan in
#: rad and 0; task mode: x_{t-1} minus the base, mm)
STEP = VectorLayout(("level", 1), ("norm", 8), ("x_prev_mm", 2), ("ref", 2))
