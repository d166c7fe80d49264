"""A simulated run: a :class:`~rasec_opt.planner.Planner` driven by a phantom's probe.

There is no second loop here: the episode asks the planner, probes the
phantom, tells the planner, and records metrics after each probe.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .inert import shown
from .metrics import prf1
from .planner import Estimate, Planner, PlannerError
from .problem import MAX_PROBES, Problem, ProblemError
from .region_record import region_record
from .replay import coerce_problem
from .shapes import layout_class

__all__ = ["EpisodeResult", "episode_region", "run_episode"]


@dataclass
class EpisodeResult:
    """Everything one seeded run measured; arrays have one entry per probe."""

    problem: str
    solver: str
    seed: int
    probes: np.ndarray            # (T, 3): x_mm, y_mm, value
    precision: np.ndarray         # (T,)
    recall: np.ndarray
    f1: np.ndarray
    f1_interior: np.ndarray       # F1 with boundary grid points left out
    travel_mm: np.ndarray         # cumulative
    rotation_deg: np.ndarray      # cumulative
    step_travel_mm: np.ndarray
    step_rotation_deg: np.ndarray
    step_ms: np.ndarray
    feasible: np.ndarray          # the proposal satisfied every limit (the planner's check)
    fallback: np.ndarray          # the proposal was a fallback (Proposal.fallback is not None)
    violations: dict[str, float]
    level: float
    estimate: Estimate
    planner: Planner = field(repr=False)
    joints_deg: np.ndarray | None = None   # (T, 6) when the robot has joints
    diagnostics: list[dict[str, Any]] = field(default_factory=list, repr=False)
    #: the layout's shape class (:func:`~rasec_opt.shapes.layout_class`): e.g. ``"disc"``, ``"bands"``, or None
    shape_class: str | None = None

    @property
    def final(self) -> dict[str, float]:
        """The last step's metrics: precision, recall, F1 (and interior F1), travel (mm), rotation (deg)."""
        return {
            "precision": float(self.precision[-1]),
            "recall": float(self.recall[-1]),
            "f1": float(self.f1[-1]),
            "f1_interior": float(self.f1_interior[-1]),
            "travel_mm": float(self.travel_mm[-1]),
            "rotation_deg": float(self.rotation_deg[-1]),
        }


def run_episode(
    problem: Problem | str | dict,
    solver: str = "rasec",
    seed: int = 0,
    n_probes: int | None = None,
    solver_options: dict[str, Any] | None = None,
    record_every_step: bool = True,
    planner_options: dict[str, Any] | None = None,
) -> EpisodeResult:
    """Run one seeded episode of ``n_probes`` (default: the problem's) probes.

    The seed fixes the start position (for ``start_mm = "random"``), the
    solver's random stream, the probe noise and the simulated outliers
    (``problem.phantom.outlier_rate``). Same seed, same result. ``planner_options``
    go to the :class:`Planner` (e.g. ``sensor={"outliers": "reprobe"}``).
    """
    problem = coerce_problem(problem)  # a Problem, a name or path, or a dict
    if problem.phantom is None:
        raise ProblemError(f"{problem.source}: phantom: missing; an episode needs a phantom (the truth)")
    if n_probes is not None and (isinstance(n_probes, bool) or not isinstance(n_probes, numbers.Integral)
                                 or not 1 <= n_probes <= MAX_PROBES):
        raise PlannerError(f"n_probes: expected an integer in 1..{MAX_PROBES} or None, got {shown(n_probes)}")
    T = int(n_probes or problem.n_probes)
    planner = Planner(problem, solver, seed=seed, solver_options=solver_options, **(planner_options or {}))
    noise_seed = np.random.SeedSequence([int(seed), 7919]).generate_state(1)[0]
    probe = problem.phantom.probe(seed=int(noise_seed), grid_lookup=(problem.workspace, problem.grid_softness))
    truth = problem.truth_mask
    interior = problem.interior_mask
    P = np.zeros(T); R = np.zeros(T); F = np.zeros(T); FI = np.zeros(T)
    ms = np.zeros(T)
    feas = np.zeros(T, dtype=bool)
    fb = np.zeros(T, dtype=bool)
    diags: list[dict[str, Any]] = []
    for t in range(T):
        prop = planner.ask()
        y = probe(prop.point_mm)
        planner.tell(prop.point_mm, y)
        ms[t] = prop.diagnostics.get("ask_ms", np.nan)
        feas[t] = prop.feasible
        fb[t] = prop.fallback is not None
        diags.append(planner.steps[-1].proposal)
        if record_every_step or t == T - 1:
            est_mask = planner.region_mask()
            P[t], R[t], F[t] = prf1(est_mask, truth)
            FI[t] = prf1(est_mask, truth, where=interior)[2]
    est = planner.estimate()
    steps = planner.steps
    d = np.array([s.travel_mm for s in steps])
    r = np.array([s.rotation_deg for s in steps])
    joints = None
    if steps and steps[0].joints_deg is not None:
        joints = np.array([s.joints_deg for s in steps])
    return EpisodeResult(
        problem=problem.name,
        solver=planner.solver_name,
        seed=int(seed),
        probes=planner.probes,
        precision=P, recall=R, f1=F, f1_interior=FI,
        travel_mm=np.cumsum(d), rotation_deg=np.cumsum(r),
        step_travel_mm=d, step_rotation_deg=r,
        step_ms=ms, feasible=feas, fallback=fb,
        violations=planner.violations(),
        level=est.level,
        estimate=est,
        planner=planner,
        joints_deg=joints,
        diagnostics=diags,
        shape_class=layout_class(problem.phantom.random),
    )


def episode_region(result: EpisodeResult, problem: Problem) -> dict[str, Any]:
    """The final estimated region as a re-checkable JSON record (:mod:`rasec_opt.region_record`),
    with the phantom's true region on the same grid when the problem has one."""
    est = result.estimate
    truth = problem.truth_mask if problem.phantom is not None else None
    return region_record(est.mask, problem.workspace.axes, est.level, est.source, truth, est.soft_when)
