"""The hard limits of a run: per-step M and N, and the episode budgets.

One place decides whether a move breaks a limit, so the planner's check of
every proposal and the violation counts of a finished run can never disagree.
A move of ``d`` mm and ``r`` deg, made after ``travel`` mm and ``rotation``
deg were spent, breaks

- ``max_step_mm`` when d > M, ``max_base_rotation_deg`` when r > N;
- ``total_travel_mm`` when d > max(0, B_travel − travel), i.e. it takes the
  cumulative travel past the budget (staying put never does);
- ``total_base_rotation_deg`` likewise for the base rotation,

each with a slack of :data:`SLACK` (1e-6 mm or deg) for rounding.

Budgets are also *paced* (:func:`paced_allowance`): a constrained solver is
offered, at each step, no more of a budget than the pacing rule allows, so
that it cannot spend one budget early and then re-probe in place for the
rest of the episode while the other budget remains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LIMIT_KEYS", "PACE", "REFERENCE_LIMITS", "SLACK", "Limits", "paced_allowance", "reference_limits"]

#: Tolerance of every limit check (mm or deg): rounding, never a real move.
SLACK = 1e-6
#: A move's travel (mm) or rotation (deg) at most this is rounding, not a move (what the
#: solvers' feasibility allows past a limit): a move that keeps the base angle off the grid
#: comes out rotating by about 1e-14 deg.
NOISE = 1e-9

#: The pacing rule's slack: a step may spend up to this many times its even share of what is left.
PACE = 2.0

#: The names of the four limits, as in the problem file's ``[constraints]``.
LIMIT_KEYS = ("max_step_mm", "max_base_rotation_deg", "total_travel_mm", "total_base_rotation_deg")


@dataclass(frozen=True)
class Limits:
    """M and N (per step) and the episode budgets (sums over all steps); ``inf``: none.

    A problem's ``[constraints]`` table, key for key (``problem.constraints``).
    """

    max_step_mm: float = math.inf
    max_base_rotation_deg: float = math.inf
    total_travel_mm: float = math.inf
    total_base_rotation_deg: float = math.inf

    def to_json(self) -> dict[str, float | None]:
        """The four limits by key, ``None`` for none (JSON has no infinity)."""
        return {k: v if math.isfinite(v := getattr(self, k)) else None for k in LIMIT_KEYS}

    def left(self, travel_mm: float, rotation_deg: float) -> tuple[float, float]:
        """What is left of the two budgets after ``travel_mm`` and ``rotation_deg`` (may be < 0)."""
        return self.total_travel_mm - travel_mm, self.total_base_rotation_deg - rotation_deg

    def spent(self, travel_mm: float, rotation_deg: float) -> list[str]:
        """The budgets with no more than :data:`SLACK` left."""
        tl, rl = self.left(travel_mm, rotation_deg)
        out = []
        if math.isfinite(self.total_travel_mm) and tl <= SLACK:
            out.append("total_travel_mm")
        if math.isfinite(self.total_base_rotation_deg) and rl <= SLACK:
            out.append("total_base_rotation_deg")
        return out

    def no_move_left(self, travel_mm: float, rotation_deg: float) -> bool:
        """True when no move but the stay is within the budgets: the travel budget is spent.

        Every move travels more than 0 mm, so a spent travel budget leaves only
        the stay. A spent rotation budget does not: the moves that keep the base
        angle (planar: along the ray from the base) travel without rotating.
        """
        return "total_travel_mm" in self.spent(travel_mm, rotation_deg)

    def broken(self, d_mm: float, r_deg: float, travel_mm: float, rotation_deg: float) -> list[str]:
        """The limits a move of ``d_mm``/``r_deg`` breaks after ``travel_mm``/``rotation_deg`` were spent."""
        tl, rl = self.left(travel_mm, rotation_deg)
        out = []
        if not d_mm <= self.max_step_mm + SLACK:
            out.append("max_step_mm")
        if not r_deg <= self.max_base_rotation_deg + SLACK:
            out.append("max_base_rotation_deg")
        # the slack is given once per episode, not per move: a move that adds more than rounding
        # once the sum is past its budget (by the robot's own moves, say) breaks it
        if d_mm > NOISE and not d_mm <= tl + SLACK:
            out.append("total_travel_mm")
        if r_deg > NOISE and not r_deg <= rl + SLACK:
            out.append("total_base_rotation_deg")
        return out

    def violations(self, d_mm: np.ndarray, r_deg: np.ndarray) -> dict[str, float]:
        """Counts over a run's steps (travel ``d_mm``, rotation ``r_deg`` per step, in order).

        ``steps``: steps over M or N (``step_mm``, ``rotation_deg`` each);
        ``budget_steps``: steps that took a cumulative sum past a budget
        (``budget_travel``, ``budget_rotation`` each); ``any``: steps that
        broke any limit; the worst excesses in mm and deg (0 when none).
        """
        d = np.asarray(d_mm, dtype=float)
        r = np.asarray(r_deg, dtype=float)
        M, N = self.max_step_mm, self.max_base_rotation_deg
        over_d = d > M + SLACK
        over_r = r > N + SLACK
        bt = np.zeros(len(d), dtype=bool)
        br = np.zeros(len(d), dtype=bool)
        cd = cr = 0.0
        for k in range(len(d)):
            b = self.broken(float(d[k]), float(r[k]), cd, cr)
            bt[k] = "total_travel_mm" in b
            br[k] = "total_base_rotation_deg" in b
            cd += float(d[k])
            cr += float(r[k])
        return {
            "steps": int(np.sum(over_d | over_r)),
            "step_mm": int(np.sum(over_d)),
            "rotation_deg": int(np.sum(over_r)),
            "worst_step_excess_mm": float(max(0.0, (d - M).max())) if len(d) and math.isfinite(M) else 0.0,
            "worst_rotation_excess_deg": float(max(0.0, (r - N).max())) if len(r) and math.isfinite(N) else 0.0,
            "budget_steps": int(np.sum(bt | br)),
            "budget_travel": int(np.sum(bt)),
            "budget_rotation": int(np.sum(br)),
            "travel_over_budget_mm": float(max(0.0, cd - self.total_travel_mm)) if math.isfinite(self.total_travel_mm) else 0.0,
            "rotation_over_budget_deg": (float(max(0.0, cr - self.total_base_rotation_deg))
                                         if math.isfinite(self.total_base_rotation_deg) else 0.0),
            "any": int(np.sum(over_d | over_r | bt | br)),
        }


def paced_allowance(left: float, probes_left: int, quantum: float, steps: int = 1, pace: float = PACE) -> float:
    """What the next ``steps`` probes may spend of a budget with ``left`` remaining (mm or deg).

    The rule, for R = ``probes_left`` (this one included), k = ``steps`` and q
    = ``quantum`` (the cost of the smallest useful move: one grid spacing of
    travel, or the rotation such a move typically needs):

    - the even share, with slack: at most ``pace`` · k · left / R, but never
      less than k · q (a small move is always allowed while it is affordable);
    - a reserve for the rest: at least q for every later probe, left − q (R − k),
      unless even that is not affordable (then up to k · q, as far as it goes);
    - and never more than is left.

    So a solver that spends as fast as it is allowed keeps a small move for
    every remaining probe instead of running a budget dry and re-probing in
    place; with no budget (``left`` infinite) nothing is paced.
    """
    if not math.isfinite(left):
        return math.inf
    left = max(0.0, float(left))
    R = max(int(probes_left), 1)
    k = min(max(int(steps), 1), R)
    share = max(k * quantum, pace * k * left / R)
    reserve = max(left - quantum * (R - k), min(left, k * quantum))
    return max(0.0, min(left, share, reserve))


#: The common per-step limits every benchmark row is counted against, whatever limits its
#: preset ran under (the penalty form and the unconstrained presets have none): M = 10 mm,
#: N = 5 deg of the default robot's base rotation. A robot model whose rotated joint moves
#: less per mm of travel scales N by its ``study_rotation_scale`` (the UR5's shoulder pan:
#: 0.1, so N = 0.5 deg).
REFERENCE_LIMITS = Limits(max_step_mm=10.0, max_base_rotation_deg=5.0)


def reference_limits(robot_model: str) -> Limits:
    """The reference M and N for a registered robot model (:data:`REFERENCE_LIMITS`, N scaled)."""
    from .robots import robot_model as model

    try:
        scale = model(robot_model).study_rotation_scale
    except KeyError as exc:
        raise ValueError(str(exc).strip("'\"")) from None
    return Limits(max_step_mm=REFERENCE_LIMITS.max_step_mm,
                  max_base_rotation_deg=REFERENCE_LIMITS.max_base_rotation_deg * (1.0 if scale is None else scale))
