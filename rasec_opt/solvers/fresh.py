"""A fresh probe when the paced step offers none: borrow from later probes' pace, then a base-fixed move.

The budgets are paced (:meth:`~rasec_opt.acquisition.StepState.allowance`): a step
may spend about twice its even share of what is left. Near the end of an episode,
or among probed neighbours, that share can hold no unprobed grid point although
the budgets still pay for one; and once the rotation budget is spent no grid point
may be left at all, while the travel budget still pays for moves that keep the base
angle (planar: along the bearing from the base; UR5: along the line that keeps the
shoulder pan). Re-probing a point already probed there wastes the probe. So, before
a grid solver re-probes or stays:

1. :func:`fresh_pool`: the unprobed grid points within the allowance of the next 2,
   4, 8, ... probes, then within all that is left of the budgets (never past M, N
   or a budget: only the pacing is relaxed, by as little as gives a point);
2. :func:`base_fixed_move`: a point off the grid, along the direction that keeps
   the base angle, within the step's travel allowance, the workspace and M, and at
   least :data:`FRESH_MM` from every probe; the best by the caller's score at the
   nearest grid point.

Units: mm and degrees.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import replace

import numpy as np

from ..acquisition import StepState
from ..limits import NOISE
from ..numerics import nearest_sqdist
from ..robots import rotation_deg
from .base import Proposal, grid_index_at

__all__ = ["FRESH_MM", "base_fixed_move", "fresh_mm", "fresh_pool", "near_a_probe", "paced_wider", "unprobed"]

#: A probe within this distance (mm) of an earlier one repeats it; a base-fixed move keeps
#: at least this far from every probe. On a grid finer than 1 mm, half its spacing
#: (:func:`fresh_mm`): else every neighbour of a probe on a 0.5 mm grid repeated it.
FRESH_MM = 0.5


def fresh_mm(s: StepState) -> float:
    """The repeat distance on ``s``'s grid (mm): :data:`FRESH_MM`, at most half the grid spacing."""
    return min(FRESH_MM, 0.5 * float(s.spacing_mm))


#: Rotation (deg) a base-fixed move may make past the step's rotation limit: rounding only, and
#: no more than the planner's checks count as no rotation at all (:data:`~rasec_opt.limits.NOISE`)
ROT_TOL_DEG = NOISE


def paced_wider(s: StepState) -> Iterator[StepState]:
    """``s`` with the pacing relaxed step by step: the allowance of 2, 4, 8, ... probes, then
    all that is left of the budgets (the per-step M and N always hold)."""
    R = s.probes_left
    if R is None or R <= 1:
        return
    k = 2
    while k < R:
        yield replace(s, probes_left=max(1, math.ceil(R / k)))
        k *= 2
    yield replace(s, probes_left=None)


def unprobed(s: StepState, idx: np.ndarray) -> np.ndarray:
    """The grid indices of ``idx`` not probed and no nearer than :data:`FRESH_MM` to a probe off the
    grid (a continuous solver's probe marks no grid point)."""
    idx = idx[~s.probed[idx]]
    X = np.asarray(s.gp.X, dtype=float).reshape(-1, 2)
    if len(idx) and len(X):
        idx = idx[nearest_sqdist(s.grid[idx], X) > fresh_mm(s) ** 2]
    return idx


def fresh_pool(s: StepState, window: Callable[[StepState], np.ndarray]) -> tuple[np.ndarray, StepState | None]:
    """The unprobed grid points of ``window(state)`` (the grid points within a state's step
    limits) for the first relaxation of :func:`paced_wider` that has any, and that state;
    ``(empty, None)`` when not even all that is left of the budgets reaches one."""
    for w in paced_wider(s):
        fresh = unprobed(s, window(w))
        if len(fresh):
            return fresh, w
    return np.zeros(0, dtype=int), None


def _probes(s: StepState) -> np.ndarray:
    """Every point probed so far (mm): the readings, the probed grid points and x_{t−1}."""
    return np.vstack([np.asarray(s.gp.X, dtype=float).reshape(-1, 2), s.grid[s.probed],
                      np.asarray(s.prev_mm, dtype=float)[None, :]])


def near_a_probe(s: StepState, p: np.ndarray) -> bool:
    """True when ``p`` (mm) lies within :func:`fresh_mm` of a probe: probing there repeats it."""
    return bool(np.min(np.hypot(*(_probes(s) - np.asarray(p, dtype=float)).T)) <= fresh_mm(s))


def _base_angle(robot, P: np.ndarray) -> np.ndarray | None:
    try:
        b = np.asarray(robot.base_angle_deg(np.atleast_2d(P)), dtype=float)
    except ValueError:  # a point the robot cannot reach
        return None
    return b if np.all(np.isfinite(b)) else None


def _keep_angle(robot, x: np.ndarray, b0: float, y: np.ndarray) -> np.ndarray | None:
    """``y`` moved (along the base angle's gradient) onto the base angle ``b0``, or None."""
    for _ in range(3):
        b = _base_angle(robot, y)
        if b is None:
            return None
        err = float(rotation_deg(b0, b[0]))
        if err <= ROT_TOL_DEG:
            return y
        h = 1e-3
        g = _base_angle(robot, np.array([y + [h, 0.0], y + [0.0, h]]))
        if g is None:
            return None
        grad = (g - b[0]) / h
        n2 = float(grad @ grad)
        if n2 <= 0.0:
            return None
        signed = ((b[0] - b0 + 180.0) % 360.0) - 180.0
        y = y - signed * grad / n2
    b = _base_angle(robot, y)
    return y if b is not None and float(rotation_deg(b0, b[0])) <= ROT_TOL_DEG else None


def base_fixed_move(s: StepState, score: Callable[[np.ndarray], np.ndarray]) -> Proposal | None:
    """The best move that keeps the base angle (module docstring, step 2), or None.

    ``score(idx)``: the caller's objective at grid indices (larger is better), read at each
    candidate's nearest grid point. Candidates lie one spacing apart along both senses of
    the direction that keeps the base angle, out to the step's travel limit."""
    robot = s.robot
    reach = s.step_limit_mm
    h = s.spacing_mm
    if not math.isfinite(reach):  # no travel limit at all: a short move is enough
        reach = 10.0 * h
    near = fresh_mm(s)
    if robot is None or reach < near:
        return None
    x = np.asarray(s.prev_mm, dtype=float)
    b0 = float(s.prev_base_deg)
    g = _base_angle(robot, np.array([x + [1e-3, 0.0], x + [0.0, 1e-3], x]))
    if g is None:
        return None
    grad = g[:2] - g[2]
    if not np.any(grad):
        return None
    u = np.array([-grad[1], grad[0]]) / float(np.hypot(*grad))
    lo, hi = s.grid.min(axis=0), s.grid.max(axis=0)
    probes = _probes(s)
    steps = np.arange(1, math.floor(reach / h) + 1) * h
    if not len(steps) or steps[-1] < reach - 1e-9:
        steps = np.append(steps, reach)
    cands: list[np.ndarray] = []
    for t in steps:
        for sgn in (1.0, -1.0):
            y = _keep_angle(robot, x, b0, x + sgn * t * u)
            if y is None or np.any(y < lo) or np.any(y > hi):
                continue
            if float(np.hypot(*(y - x))) > reach or np.min(np.hypot(*(probes - y).T)) <= near:
                continue
            cands.append(y)
    if not cands:
        return None
    P = np.array(cands)
    nearest = np.array([s.nearest_index(p) for p in P])
    val = np.asarray(score(nearest), dtype=float)
    k = int(np.argmax(val))  # ties: the first, the shortest move in the first sense
    p = P[k]
    return Proposal(p.copy(), grid_index_at(s, p), float(val[k]), True,
                    diagnostics={"base_fixed": True, "candidates": len(P)}, fallback="base_fixed")
