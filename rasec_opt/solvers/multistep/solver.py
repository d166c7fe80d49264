"""The ``multistep`` solver: receding-horizon planning (see the package docstring)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ...acquisition import StepState
from ...bounds import GridCost
from ...numerics import blas_threads
from ...robots import rotation_deg
from ..base import Proposal, Solver, register
from ..grid_exact import Eq1Options, GridExact
from ..kit import option
from .model import Neighbours, PlanModel, reach_cells
from .scp import SCP, ContinuousObjective, cvxpy_errors
from .search import FIRST_PLAN_BUDGETS, Search, SearchLimits

__all__ = ["Multistep", "MultistepOptions"]


# ------------------------------------------------------------------ solver
@dataclass(frozen=True)
class MultistepOptions(Eq1Options):
    horizon: int = option(2, "planned probes H (1 is grid_exact; at most 200: H = 1000 held 2.6 GB)", ge=1, le=200)
    variant: str = option("exact", "branch and bound on the grid, or SCP polishing of its plan off the grid",
                          choices=("exact", "scp"))
    time_limit_ms: float | None = option(None, "wall-clock limit of the branch and bound per step (ms; then the "
                                         "best plan so far and its bound_gap): bounds the time, but the plan then "
                                         "depends on the machine's speed and load (same seed, same result no "
                                         "longer holds); None: no clock, max_nodes bounds the search",
                                         gt=0)
    discount: float = option(1.0, "weight discount^(k−1) of the k-th planned step", gt=0, le=1)
    budget_mm: float | None = option(None, "total travel over the horizon (mm)", ge=0)
    budget_deg: float | None = option(None, "total base rotation over the horizon (deg)", ge=0)
    scp_iterations: int = option(4, "maximum SCP iterations (variant scp)", ge=0)
    max_nodes: int | None = option(5_000, "deterministic anytime budget of the branch and bound per step: nodes "
                                   "(then the best plan so far and its bound_gap); before a first plan up to "
                                   f"{FIRST_PLAN_BUDGETS} times "
                                   "as many, then a shorter horizon; the same plan on every machine; None: unbounded",
                                   ge=1)
    reach_points: int | None = option(3_000, "a planned step after the first considers the grid points within M of "
                                      "its waypoint, at most the disk of about this many points (the first step: "
                                      "every feasible point); without it, no step limit puts the whole grid in "
                                      "every point's table (51 × 51: 1.1 GB); None: no cap",
                                      ge=1)


@register("multistep")
class Multistep(Solver):
    """Receding-horizon lookahead of ``horizon`` probes under the per-step limits M, N.

    Options: :class:`MultistepOptions`.
    """

    grid_cost = GridCost(bytes_per_point=200, us_per_point=10)  # per grid point (rasec_opt.bounds)

    constrained = True

    Options = MultistepOptions

    @classmethod
    def grid_cost_for(cls, workspace: Any, limits: Any, options: dict[str, Any]) -> GridCost:
        """The neighbour table holds, for every grid point, every grid offset within M (the whole
        grid when M is infinite): ~56 B and ~0.3 us per (point, offset) (2601 points with M = ∞:
        1.1 GB, 5 s a step, measured); the search expands at most (H − 1)(4 max_nodes + H + 24)
        nodes a step, ~1 us each."""
        nx, ny = (round(s / workspace.spacing_mm) + 1 for s in workspace.size_mm)
        M = limits.max_step_mm
        opts = cls.Options.build(options)
        r = reach_cells(M, workspace.spacing_mm, opts.reach_points, max(nx, ny))
        square = not math.isfinite(M) and opts.reach_points is None
        offsets = (2 * r + 1) ** 2 if square else min((2 * r + 1) ** 2, math.pi * (r + 1) ** 2)
        H, nodes = opts.horizon, opts.max_nodes
        search_us = (H - 1) * (4 * nodes + H + 24) if nodes is not None else 0.0
        return cls.grid_cost + GridCost(bytes_per_point=56.0 * offsets,
                                        us_per_point=0.3 * offsets + search_us / (nx * ny))

    def __init__(self, **options: Any):
        super().__init__(**options)
        self._nb_key = None
        self._nb = None
        self._scp_key = None
        self._scp = None
        self._fallback_solver = GridExact(theta=self.theta, K_d=self.K_d, K_beta=self.K_beta)

    def reset(self, context: Any, rng: np.random.Generator) -> None:
        self._nb_key = self._nb = None

    # ------------------------------------------------------------ helpers
    def _neighbours(self, m: PlanModel, s: StepState) -> Neighbours:
        key = (s.max_step_mm, s.max_base_rotation_deg, s.shape, s.spacing_mm, id(s.grid_base_deg))
        if key != self._nb_key:
            self._nb = Neighbours(m, s.max_step_mm, s.max_base_rotation_deg, self.reach_points)
            self._nb_key = key
            self._nb_ref = s.grid_base_deg  # keep the array alive so its id stays unique
        return self._nb

    def search(self, s: StepState, H: int | None = None, bound: bool = True) -> tuple[Search, PlanModel]:
        """Run the branch and bound for state ``s`` (exposed for tests and benchmarks)."""
        if s.shape is None:
            raise ValueError("multistep: the state needs a regular grid (StepState.shape)")
        H = self.horizon if H is None else H
        m = PlanModel(s, self.theta, self.K_d, self.K_beta)
        nb = self._neighbours(m, s)
        w = self.discount ** np.arange(H)
        deadline = None
        if self.time_limit_ms is not None:
            deadline = time.perf_counter() + 1e-3 * self.time_limit_ms
        bmm, bdeg = self._budgets(s)
        srch = Search(m, nb, H, w, SearchLimits(bmm, bdeg, deadline, self.max_nodes), bound=bound)
        srch.run()
        return srch, m

    def _budgets(self, s: StepState) -> tuple[float | None, float | None]:
        """Travel and rotation the plan may spend: the horizon budgets capped by the episode's, paced
        over the horizon (:meth:`~rasec_opt.acquisition.StepState.allowance`)."""
        out = []
        for own, left in zip((self.budget_mm, self.budget_deg), s.allowance(self.horizon)):
            b = min(math.inf if own is None else own, max(0.0, float(left)))
            out.append(None if math.isinf(b) else b)
        return out[0], out[1]

    # ------------------------------------------------------------ propose
    def propose(self, s: StepState) -> Proposal:
        t0 = time.perf_counter()
        try:
            with blas_threads(1):
                return self._propose(s, t0)
        except (np.linalg.LinAlgError, RuntimeError) as exc:  # numerics (GPNumericalError too): grid_exact instead
            prop = self._fallback(s)
            prop.fallback = prop.fallback or "error"
            prop.diagnostics.update({"error": f"{type(exc).__name__}: {exc}",
                                     "plan_mm": [prop.point_mm.tolist()], "plan_objective": prop.objective,
                                     "bound_gap": math.nan, "nodes": 0,
                                     "time_ms": 1e3 * (time.perf_counter() - t0)})
            return prop

    def _fallback(self, s: StepState) -> Proposal:
        """``grid_exact``'s proposal within this solver's own plan budgets too (``budget_mm``,
        ``budget_deg`` cap its step limits); the episode's budgets it paces itself, lending the
        next probes' share before it re-probes (:mod:`..fresh`)."""
        if self.budget_mm is not None or self.budget_deg is not None:
            s = replace(s, max_step_mm=min(s.max_step_mm, math.inf if self.budget_mm is None else self.budget_mm),
                        max_base_rotation_deg=min(s.max_base_rotation_deg,
                                                  math.inf if self.budget_deg is None else self.budget_deg))
        return self._fallback_solver.propose(s)

    def _propose(self, s: StepState, t0: float) -> Proposal:
        srch = m = None
        H = self.horizon
        nodes = 0
        capped = timed_out = False
        while H >= 1:  # no plan of length H (none exists, or the budget ran out first): try H − 1
            srch, m = self.search(s, H)
            nodes += srch.nodes
            capped |= srch.capped
            timed_out |= srch.timed_out
            if srch.best_plan is not None:
                break
            H -= 1
        if srch is None or srch.best_plan is None:
            prop = self._fallback(s)
            prop.fallback = prop.fallback or "reprobe"
            prop.diagnostics.update({"plan_mm": [prop.point_mm.tolist()],
                                     "plan_index": [prop.index], "plan_objective": prop.objective,
                                     "bound_gap": math.nan, "nodes": nodes, "horizon_used": 1,
                                     "timed_out": timed_out, "node_capped": capped,
                                     "time_ms": 1e3 * (time.perf_counter() - t0)})
            return prop
        plan = list(srch.best_plan)
        plan_mm = s.grid[plan].copy()
        obj = srch.best_obj
        gap = max(0.0, srch.open_bound - obj) if (srch.timed_out or srch.capped) else 0.0
        if srch.greedy:
            gap = math.inf  # reported as None: the greedy finish has no bound
        diag: dict[str, Any] = {"horizon_used": H, "nodes": nodes, "timed_out": timed_out,
                                "node_capped": capped, "plan_index": plan}
        index: int | None = plan[0]
        if self.variant == "scp":
            w = self.discount ** np.arange(H)
            plan_mm, obj, info = self._scp_polish(s, m, w, plan_mm, obj)
            diag.update(info)
            if info["scp_status"] == "improved":
                index = None
                diag["plan_index"] = None
        point = plan_mm[0].copy()
        fallback = diag.pop("fallback", None)
        diag.update({"plan_mm": plan_mm.tolist(), "plan_objective": float(obj),
                     "bound_gap": None if math.isinf(gap) else float(gap), "greedy_finish": srch.greedy,
                     "time_ms": 1e3 * (time.perf_counter() - t0)})
        return Proposal(point_mm=point, index=index, objective=float(obj), feasible=True, diagnostics=diag,
                        fallback=fallback)

    # ------------------------------------------------------------ SCP
    def _feasible(self, s: StepState, P: np.ndarray, beta: np.ndarray, half) -> bool:
        prev = np.vstack([s.prev_mm, P])
        d = np.linalg.norm(np.diff(prev, axis=0), axis=1)
        b = np.concatenate([[s.prev_base_deg], beta])
        r = rotation_deg(b[:-1], b[1:])
        ok = bool(np.all(d <= s.max_step_mm) and np.all(r <= s.max_base_rotation_deg))  # no slack off the grid
        ok &= bool(np.all(np.abs(P[:, 0]) <= half[0] + 1e-9) and np.all(np.abs(P[:, 1]) <= half[1] + 1e-9))
        bmm, bdeg = self._budgets(s)
        if bmm is not None:
            ok &= float(d.sum()) <= bmm
        if bdeg is not None:
            ok &= float(r.sum()) <= bdeg
        return ok

    def _scp_polish(self, s: StepState, m: PlanModel, w: np.ndarray, P: np.ndarray, obj: float):
        H = len(P)
        half = (float(np.max(np.abs(s.grid[:, 0]))), float(np.max(np.abs(s.grid[:, 1]))))
        bmm, bdeg = self._budgets(s)
        key = (H, s.max_step_mm, s.max_base_rotation_deg, half, bmm is None, bdeg is None)
        info: dict[str, Any] = {"scp_status": "no_improvement", "scp_iterations": 0, "scp_gain": 0.0}
        try:
            if key != self._scp_key:
                self._scp = SCP(H, s.max_step_mm, s.max_base_rotation_deg, half, bmm is not None, bdeg is not None)
                self._scp_key = key
            sub = self._scp
        except cvxpy_errors() as exc:  # cvxpy missing or the problem not buildable
            info.update(scp_status="solver_error", fallback="discrete", scp_error=str(exc))
            return P, obj, info
        J = ContinuousObjective(m, w)
        J0 = float(J(P[None])[0])
        best_P, best_J = P.copy(), J0
        delta = 0.75 * s.spacing_mm
        margin = 0.0
        N = s.max_base_rotation_deg
        eps = 1e-4
        E = np.eye(2 * H).reshape(2 * H, H, 2) * eps
        for it in range(self.scp_iterations):
            info["scp_iterations"] = it + 1
            # ---- linearisation at best_P: objective and rotation by central differences
            plans = np.concatenate([best_P[None] + E, best_P[None] - E], axis=0)
            vals = J(plans)
            grad = ((vals[:2 * H] - vals[2 * H:]) / (2 * eps)).reshape(H, 2)
            pts = np.concatenate([best_P, (best_P[:, None, :] + np.eye(2)[None] * eps).reshape(-1, 2),
                                  (best_P[:, None, :] - np.eye(2)[None] * eps).reshape(-1, 2)])
            bb = J.base_deg(pts)
            bref = bb[:H]
            bplus, bminus = bb[H:3 * H].reshape(H, 2), bb[3 * H:].reshape(H, 2)
            dlt = (bplus - bminus + 180.0) % 360.0 - 180.0
            bgrad = dlt / (2 * eps)
            # unwrap the plan's angles next to the previous base angle
            bunw = np.empty(H)
            last = float(s.prev_base_deg)
            for k in range(H):
                last = last + ((bref[k] - last + 180.0) % 360.0 - 180.0)
                bunw[k] = last
            sub.p0.value = np.asarray(s.prev_mm, dtype=float)
            sub.b0.value = float(s.prev_base_deg)
            sub.Pref.value = best_P
            sub.grad.value = grad
            sub.bgrad.value = bgrad
            sub.bconst.value = bunw - np.sum(bgrad * best_P, axis=1)
            sub.delta.value = delta
            sub.nlim.value = max(0.0, N - margin - 1e-7 * max(1.0, N)) if math.isfinite(N) else 0.0
            if bmm is not None:
                sub.bmm.value = max(0.0, bmm - 1e-7 * max(1.0, bmm))
            if bdeg is not None:
                sub.bdeg.value = max(0.0, bdeg - margin - 1e-7 * max(1.0, bdeg))
            try:
                Pn = sub.solve()
            except cvxpy_errors() as exc:  # the convex solver failed: keep the best plan so far
                info.update(scp_status="solver_error", scp_error=str(exc))
                if best_J == J0:
                    info["fallback"] = "discrete"
                break
            bn = J.base_deg(Pn)
            if not self._feasible(s, Pn, bn, half):
                # linearised rotation was optimistic: keep a margin and a smaller region
                prev = np.concatenate([[s.prev_base_deg], bn])
                excess = float(np.max(rotation_deg(prev[:-1], prev[1:]))) - N if math.isfinite(N) else 0.0
                margin = max(2 * margin, excess, 1e-6)
                delta *= 0.5
                continue
            Jn = float(J(Pn[None])[0])
            if Jn > best_J + 1e-9:
                best_P, best_J = Pn, Jn
                delta = min(2.0 * delta, 2.0 * s.spacing_mm)
            else:
                delta *= 0.5
            if delta < 0.02 * s.spacing_mm:
                break
        if best_J > J0 + 1e-9:
            info.update(scp_status="improved", scp_gain=best_J - J0)
            return best_P, best_J, info
        return P, obj, info
