"""``multistep``: non-myopic receding-horizon planning under the hard limits of Eq. 1.

At step t the solver plans H probes x_1..x_H (x_0 = x_{t−1}, the robot's
current position) and executes only x_1; the next step replans::

    max  Σ_k w_k G_k(x_k)        w_k = discount^(k−1)
    s.t. ‖x_k − x_{k−1}‖ ≤ M,   |β(x_k) − β(x_{k−1})| ≤ N      (every k)
         Σ_k ‖x_k − x_{k−1}‖ ≤ budget_mm,  Σ_k |Δβ_k| ≤ budget_deg   (optional)

with G_k the Eq. 1 / Eq. 6 score (1−θ)Φ1 − θΦ2 − K_dΦ3 − K_βΦ4 at step k:

- Φ1 uses σ_k, the posterior std after the *fantasised* probes x_1..x_{k−1}.
  The GP variance does not depend on the unseen values, so this is exact: one
  rank-one update per planned probe, done only at the candidate points.
- Φ2 uses μ held at its current value: E[μ_k | data] = μ_t (the posterior
  mean is a martingale), so the current mean is the expected mean along the
  plan; it also keeps Φ2 deterministic and the bound simple. (E|μ_k − h| is
  larger than |μ_t − h| by Jensen; ignoring that is the usual "kriging
  believer" simplification.)
- Φ3, Φ4 are the travel and rotation of step k *from the planned waypoint*
  x_{k−1}.
- Normalisation constants (the whole grid's min and max of σ, |μ − h|,
  distance and rotation) are **frozen at the current step**, so every planned
  step is scored on the same scale and the objective of a plan is one
  consistent number. With H = 1 the objective is exactly ``grid_exact``'s.

Planned points are distinct unprobed grid points (as in ``grid_exact``).

Variants
--------
``variant="exact"`` — depth-first branch and bound on the pruned feasible grid
graph (travel disk and rotation wedge around each waypoint; a neighbour table
per (M, N) is built once). Valid upper bound: fantasised σ can only decrease
and −K_dΦ3 − K_βΦ4 ≤ K_d·min(d)/span + K_β·min(rot)/span (0 when x_{t−1} is
on the grid), so ``G0 = (1−θ)Φ1(σ_t) − θΦ2 + that constant`` bounds every
future step's G; the j-th step after a node lies within j·M of it, so

    bound(node at depth k) = value so far + Σ_{j=1..H−k} w_{k+j} · max_{‖z − x_k‖ ≤ jM} G0(z)

(disk maxima by a grey dilation of the G0 image; unprobed points only). The
last two levels are evaluated in vectorised batches. Ties: the larger
objective wins, then the lexicographically smallest tuple of grid indices.
Under ``time_limit_ms`` (default 1000 ms per step, so a long horizon never runs
unbounded; None lifts it) the search is anytime (the first, greedy-by-bound
descent always completes, so there is always a plan): it returns its best plan and
``bound_gap`` = (largest bound of any unexplored node) − (best objective).

``variant="scp"`` — sequential convex programming over H continuous
waypoints, warm-started from the exact discrete plan: the summed objective is
linearised (central finite differences of the exact continuous objective,
fantasised σ and all), travel is the second-order cone ‖p_k − p_{k−1}‖ ≤ M,
rotation is linearised around the current plan (finite differences on
``robot.base_angle_deg``), and a box trust region; cvxpy + Clarabel, the
Problem built once per (H, M, N, budgets) with Parameters (DPP) and re-solved.
A candidate is accepted only if it satisfies *every* constraint exactly
(distance, ``robot.base_angle_deg`` rotation, workspace, budgets) *and*
improves the true summed objective, so the SCP plan is never worse (in the
planning objective) than the discrete one; if the convex solver fails, the
discrete plan is used and ``fallback = "discrete"``.

Diagnostics: ``plan_mm`` (H x 2), ``plan_index``, ``plan_objective``,
``bound_gap``, ``nodes``, ``time_ms``, ``horizon_used``,
``timed_out``, ``node_capped`` (and ``scp_status``, ``scp_iterations``, ``scp_gain`` for SCP).

Speed and the measured value of the SCP polish: docs/solvers.md.

Episode budgets: the whole plan must fit what is left of them (the travel and
rotation summed over the H steps, as ``budget_mm``/``budget_deg`` do over the
horizon; the tighter of the two binds), so a plan never relies on a move the
budget cannot pay for.

When no plan of length H exists (the feasible unprobed neighbourhood is
exhausted) the horizon is shortened; when not even one unprobed point is
feasible, the proposal is ``grid_exact``'s (re-probe, or stay exactly at x_{t−1}).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.linalg import solve_triangular

from ..acquisition import StepState
from ..numerics import blas_threads, minmax_span
from ..robots import rotation_deg
from .base import Proposal, Solver, register
from .grid_exact import Eq1Options, GridExact, feasible_window
from .kit import option

__all__ = ["Multistep", "PlanModel", "exhaustive_plan", "plan_objective"]

_SLACK = 1e-9     # same slack as feasible_window
_TIE = 1e-12      # objective tolerance for ties (then: smallest index tuple)
_CHUNK = 24       # leaf-parents evaluated per vectorised batch


def _cvxpy_errors() -> tuple[type[BaseException], ...]:
    """The errors a convex subproblem may raise: cvxpy missing, not DCP/DPP, or the solver failing."""
    try:
        import cvxpy as cp
    except ImportError:
        return (ImportError,)
    e = cp.error
    return (ImportError, e.SolverError, e.DCPError, e.DPPError, e.ParameterError, ArithmeticError)


def _better(obj: float, plan: tuple, best_obj: float, best_plan: tuple | None) -> bool:
    if best_plan is None or obj > best_obj + _TIE:
        return True
    return obj >= best_obj - _TIE and plan < best_plan


# --------------------------------------------------------------------- model
class PlanModel:
    """The frozen-normalisation plan objective of one step, on the grid.

    Built from a :class:`StepState`; ``a1·σ + b1`` is (1−θ)Φ1 with σ's
    normalisation frozen at the current step, ``static`` (N,) is −θΦ2,
    ``cD``/``Dlo`` and ``cR``/``Rlo`` the travel and rotation terms
    ``−cD(d − Dlo) − cR(rot − Rlo)``.
    """

    def __init__(self, s: StepState, theta: float, K_d: float, K_beta: float):
        self.s = s
        gp = s.gp
        self.var0 = np.asarray(s.sigma, dtype=float) ** 2
        self.VT = np.ascontiguousarray(gp.grid_rows().T)  # (N, n)
        self.noise = float(gp.noise_var)
        self.floor = 1e-12 * max(gp.k0, 1e-300)
        slo, sspan = minmax_span(s.sigma)
        self.a1 = (1.0 - theta) / sspan if sspan else 0.0
        self.b1 = -self.a1 * slo
        dev = np.abs(s.mu - s.level)
        dlo, dspan = minmax_span(dev)
        self.static = -theta * (dev - dlo) / dspan if dspan else np.zeros(len(dev))
        self.dev_lo, self.dev_span, self.theta = dlo, dspan, theta
        self.sig_lo, self.sig_span = slo, sspan
        Dlo, Dspan = minmax_span(s.distance_mm)
        self.cD = K_d / Dspan if (K_d and Dspan) else 0.0
        self.Dlo = Dlo
        Rlo, Rspan = minmax_span(s.rotation_deg)
        self.cR = K_beta / Rspan if (K_beta and Rspan) else 0.0
        self.Rlo = Rlo
        self.gb = np.asarray(s.grid_base_deg, dtype=float)
        ny, nx = s.shape
        self.nx, self.ny = nx, ny
        h = float(s.spacing_mm)
        self.h = h
        dy, dx = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
        self.ktab = np.asarray(gp.kernel.of_sqdist((h * dx) ** 2 + (h * dy) ** 2), dtype=float)
        idx = np.arange(len(s.grid))
        self.ix, self.iy = idx % nx, idx // nx

    def g_sigma(self, var: np.ndarray) -> np.ndarray:
        return self.a1 * np.sqrt(np.maximum(var, 0.0)) + self.b1

    def g0(self) -> np.ndarray:
        """Upper bound of any future step's G at each grid point (−inf where probed)."""
        g = self.g_sigma(self.var0) + self.static + self.cD * self.Dlo + self.cR * self.Rlo
        return np.where(self.s.probed, -np.inf, g)

    def kern(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Prior covariance between grid indices A (a,) and B (b,) by table lookup."""
        return self.ktab[np.abs(self.iy[A][:, None] - self.iy[B][None, :]),
                         np.abs(self.ix[A][:, None] - self.ix[B][None, :])]

    def fantasy_rows(self, path: list[int], Lf: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Rows v_1..v_k (k x |Y|) of the fantasised probes ``path`` at grid indices Y."""
        if not path:
            return np.zeros((0, len(Y)))
        P = np.asarray(path)
        C = self.kern(P, Y) - self.VT[P] @ self.VT[Y].T
        # forward substitution (k <= H − 1 rows: cheaper than a LAPACK call)
        for i in range(len(path)):
            if i:
                C[i] -= Lf[i, :i] @ C[:i]
            C[i] /= Lf[i, i]
        return C

    def extend(self, Lf: np.ndarray, vy: np.ndarray, var_y: float) -> np.ndarray:
        """The fantasy factor after adding a probe with rows ``vy`` and variance ``var_y``."""
        k = Lf.shape[0]
        out = np.zeros((k + 1, k + 1))
        out[:k, :k] = Lf
        out[k, :k] = vy
        out[k, k] = math.sqrt(max(var_y + self.noise, self.floor))
        return out


# ------------------------------------------------------------ neighbour table
class _Neighbours:
    """For every grid point, its feasible grid neighbours (disk ∩ wedge), padded."""

    def __init__(self, m: PlanModel, M: float, N: float):
        h, nx, ny = m.h, m.nx, m.ny
        r = math.floor(M / h + 1e-9) if math.isfinite(M) else max(nx, ny)
        r = min(r, max(nx, ny))
        oy, ox = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
        oy, ox = oy.ravel(), ox.ravel()
        dist = h * np.hypot(ox, oy)
        keep = dist <= M + _SLACK
        oy, ox, dist = oy[keep], ox[keep], dist[keep]  # raster order: z increases along a row
        self.dist = dist
        Ix = m.ix[:, None] + ox[None, :]
        Iy = m.iy[:, None] + oy[None, :]
        valid = (Ix >= 0) & (Ix < nx) & (Iy >= 0) & (Iy < ny)
        Z = np.where(valid, Iy * nx + Ix, 0)
        if math.isfinite(N):
            rot = rotation_deg(m.gb[:, None], m.gb[Z])
            valid &= rot <= N + _SLACK
        self.Z = np.where(valid, Z, -1)
        self.valid = valid


def _disk_max(img: np.ndarray, r: float) -> np.ndarray:
    """max of ``img`` over the disk of radius r (grid units) around every pixel.

    The disk is the union of the rectangles |dy| <= a, |dx| <= floor(sqrt(r² − a²));
    each rectangle's max is separable (two 1-D max filters), so this is exact
    and much faster than a 2-D footprint filter.
    """
    from scipy.ndimage import maximum_filter1d  # lazy: keeps `import rasec_opt` light

    R = math.floor(r + 1e-9)
    R = min(R, 2 * max(img.shape))
    out = np.full(img.shape, -np.inf)
    prev_w = None
    for a in range(R, -1, -1):
        wdt = math.floor(math.sqrt(max(r * r - a * a, 0.0)) + 1e-9)
        if wdt == prev_w:
            continue  # the taller rectangle with the same width already covers it
        prev_w = wdt
        t = maximum_filter1d(img, 2 * a + 1, axis=0, mode="constant", cval=-np.inf)
        t = maximum_filter1d(t, 2 * wdt + 1, axis=1, mode="constant", cval=-np.inf)
        np.maximum(out, t, out=out)
    return out


# ---------------------------------------------------------------- B&B search
class _Late(Exception):
    """The deadline passed while computing bounds for the first plan."""


class _Search:
    def __init__(self, m: PlanModel, nb: _Neighbours, H: int, w: np.ndarray,
                 budget_mm: float | None, budget_deg: float | None, deadline: float | None,
                 bound: bool = True, max_nodes: int | None = None):
        self.m, self.nb, self.H, self.w = m, nb, H, w
        self.max_nodes = max_nodes
        self.capped = False
        self.bmm = math.inf if budget_mm is None else float(budget_mm)
        self.bdeg = math.inf if budget_deg is None else float(budget_deg)
        self.deadline = deadline
        self.use_bound = bound
        self.best_obj = -math.inf
        self.best_plan: tuple | None = None
        self.nodes = 0
        self.timed_out = False
        self.open_bound = -math.inf
        self.greedy = False  # long past the deadline before the first plan: finish it greedily, without bounds
        # the first plan may overrun the limit by as much again (at least 0.1 s) before it turns greedy
        self.hard_deadline = None if deadline is None else deadline + max(deadline - time.perf_counter(), 0.1)
        # A_j(x) = max of G0 over the points reachable from x in j feasible steps
        # (neighbour table: disk ∩ wedge), computed lazily where asked for
        self._g0 = m.g0() if (bound and H > 1) else None
        self._A: dict[int, np.ndarray] = {}

    def A(self, j: int, Y: np.ndarray) -> np.ndarray:
        """A_j at grid indices Y (A_0 = G0, A_j = max over feasible neighbours of A_{j−1})."""
        if j == 0:
            return self._g0[Y]
        if self.best_plan is None and self.hard_deadline is not None and time.perf_counter() > self.hard_deadline:
            raise _Late
        arr = self._A.get(j)
        if arr is None:
            arr = self._A[j] = np.full(len(self._g0), np.nan)
        need = Y[np.isnan(arr[Y])]
        if len(need):
            need = np.flatnonzero(np.bincount(need, minlength=len(arr)))
            nb = self.nb
            Z = nb.Z[need]
            valid = nb.valid[need]
            Zs = np.where(valid, Z, 0)
            mark = np.zeros(len(arr), dtype=bool)
            mark[Zs[valid]] = True
            U = np.flatnonzero(mark)
            prevA = np.full(len(arr), -np.inf)
            prevA[U] = self.A(j - 1, U)
            arr[need] = np.max(np.where(valid, prevA[Zs], -np.inf), axis=1)
        return arr[Y]

    def rest(self, depth: int, Y: np.ndarray) -> np.ndarray:
        """Upper bound of the steps after a node at ``depth`` located at Y."""
        out = np.zeros(len(Y))
        if not self.use_bound:
            return out + np.inf if depth < self.H else out
        for j in range(1, self.H - depth + 1):
            out += self.w[depth + j - 1] * self.A(j, Y)
        return out

    def _time_up(self) -> bool:
        """Stop? (time limit, or the deterministic node budget ``max_nodes``)."""
        if self.max_nodes is not None and self.nodes >= self.max_nodes:
            self.capped = True
        elif self.deadline is not None and time.perf_counter() > self.deadline:
            self.timed_out = True
        return self.timed_out or self.capped

    # children of the root (x_{t-1}, possibly off the grid)
    def root_children(self):
        s, m = self.m.s, self.m
        idx = feasible_window(s)
        idx = idx[~s.probed[idx]]
        d = s.distance_mm[idx]
        r = s.rotation_deg[idx]
        ok = (d <= self.bmm + _SLACK) & (r <= self.bdeg + _SLACK)
        idx, d, r = idx[ok], d[ok], r[ok]
        g = m.g_sigma(m.var0[idx]) + m.static[idx] - m.cD * (d - m.Dlo) - m.cR * (r - m.Rlo)
        return idx, np.zeros((0, len(idx))), m.var0[idx], self.w[0] * g, d, r

    def node_children(self, path, Lf, cum_d, cum_r):
        m, nb = self.m, self.nb
        x = path[-1]
        row = nb.valid[x]
        Y = nb.Z[x][row]
        d = nb.dist[row]
        r = rotation_deg(m.gb[x], m.gb[Y])
        ok = ~m.s.probed[Y] & (cum_d + d <= self.bmm + _SLACK) & (cum_r + r <= self.bdeg + _SLACK)
        for p in path:
            ok &= Y != p
        Y, d, r = Y[ok], d[ok], r[ok]
        vy = m.fantasy_rows(path, Lf, Y)
        var = m.var0[Y] - np.sum(vy * vy, axis=0)
        k = len(path)
        g = m.g_sigma(var) + m.static[Y] - m.cD * (d - m.Dlo) - m.cR * (r - m.Rlo)
        return Y, vy, var, self.w[k] * g, d, r

    def run(self):
        if self.H == 1:
            Y, _, _, g, _, _ = self.root_children()
            self.nodes = len(Y)
            if len(Y):
                order = np.lexsort((Y, -g))
                j = order[0]
                self.best_obj, self.best_plan = float(g[j]), (int(Y[j]),)
            return
        self._expand([], np.zeros((0, 0)), 0.0, 0.0, 0.0)

    def _expand(self, path, Lf, val, cum_d, cum_r):
        """Expand a node at depth k = len(path) < H − 1."""
        k = len(path)
        self.nodes += 1
        Y, vy, var, g, d, r = self.root_children() if k == 0 else self.node_children(path, Lf, cum_d, cum_r)
        if len(Y) == 0:
            return
        tot = val + g
        if self.greedy:
            bnd = tot.copy()
        else:
            try:
                bnd = tot + self.rest(k + 1, Y)
            except _Late:  # the bounds cost more than the time left: one greedy plan, gap unknown
                self.greedy = self.timed_out = True
                bnd = tot.copy()
        order = np.lexsort((Y, -bnd))
        if k == self.H - 2:
            self._leaf_batches(path, Lf, Y, vy, var, tot, cum_d + d, cum_r + r, bnd, order)
            return
        for j in order:
            if bnd[j] < self.best_obj - _TIE:
                break
            if self.best_plan is not None and self._time_up():
                self.open_bound = max(self.open_bound, float(bnd[j]))
                return
            y = int(Y[j])
            self._expand(path + [y], self.m.extend(Lf, vy[:, j], var[j]), float(tot[j]),
                         cum_d + d[j], cum_r + r[j])
            if self.timed_out or self.capped:
                return

    def _leaf_batches(self, path, Lf, Y, vy, var, tot, cum_d, cum_r, bnd, order):
        m, nb = self.m, self.nb
        pos = 0
        while pos < len(order):
            if bnd[order[pos]] < self.best_obj - _TIE:
                return
            if self.best_plan is not None and self._time_up():
                self.open_bound = max(self.open_bound, float(bnd[order[pos]]))
                return
            sel = order[pos:pos + _CHUNK]
            sel = sel[bnd[sel] >= self.best_obj - _TIE]
            pos += _CHUNK
            Ys = Y[sel]
            self.nodes += len(sel)
            Z = nb.Z[Ys]                                  # (c, O)
            mask = nb.valid[Ys].copy()
            Zs = np.where(mask, Z, 0)
            mark = np.zeros(len(m.var0), dtype=np.intp)
            mark[Zs] = 1
            U = np.flatnonzero(mark)
            mark[U] = np.arange(len(U))
            inv = mark[Zs]                                # Zs == U[inv]
            vu = m.fantasy_rows(path, Lf, U)              # (k, |U|)
            var_u = m.var0[U] - np.sum(vu * vu, axis=0)   # σ² after the path (not yet y)
            dist = nb.dist[None, :]
            rot = rotation_deg(m.gb[Ys][:, None], m.gb[Zs])
            mask &= ~m.s.probed[Zs] & (Zs != Ys[:, None])
            for p in path:
                mask &= Zs != p
            mask &= (cum_d[sel][:, None] + dist <= self.bmm + _SLACK) & (cum_r[sel][:, None] + rot <= self.bdeg + _SLACK)
            wH = self.w[self.H - 1]
            base = tot[sel][:, None] + wH * (m.static[Zs] - m.cD * (dist - m.Dlo) - m.cR * (rot - m.Rlo))
            # entry bound: σ² after y can only be smaller than σ² after the path
            ub = np.where(mask, base + wH * m.g_sigma(var_u)[inv], -np.inf)
            ri, ci = np.nonzero(mask & (ub >= self.best_obj - _TIE))
            if len(ri) == 0:
                continue
            sY = np.sqrt(np.maximum(var[sel] + m.noise, m.floor))
            vys = vy[:, sel]
            if len(ri) > 0.3 * ub.size:  # dense: one matrix product over the window
                C = m.kern(Ys, U) - m.VT[Ys] @ m.VT[U].T - vys.T @ vu   # (c, |U|)
                cyz = C[ri, inv[ri, ci]]
            else:                        # sparse: only the entries that can still win
                yy, uu = Ys[ri], inv[ri, ci]
                zz = U[uu]
                cyz = (m.ktab[np.abs(m.iy[yy] - m.iy[zz]), np.abs(m.ix[yy] - m.ix[zz])]
                       - np.einsum("ij,ij->i", m.VT[yy], m.VT[zz])
                       - np.einsum("ki,ki->i", vys[:, ri], vu[:, uu]))
            v = cyz / sY[ri]
            leaf = base[ri, ci] + wH * m.g_sigma(var_u[inv[ri, ci]] - v * v)
            zsel = Zs[ri, ci]
            for i in np.lexsort((zsel, Ys[ri], -leaf)):   # larger objective, then smaller (y, z)
                o = float(leaf[i])
                if o < self.best_obj - _TIE:
                    break
                plan = tuple(path) + (int(Ys[ri[i]]), int(zsel[i]))
                if _better(o, plan, self.best_obj, self.best_plan):
                    self.best_obj, self.best_plan = o, plan


# ------------------------------------------------------------ references
def plan_objective(s: StepState, plan, theta=0.5, K_d=0.0, K_beta=0.0, discount=1.0) -> float:
    """The summed objective of a grid plan, computed independently with ``gp.variance_after``.

    Slow (a fantasy of the whole grid per step); the reference for tests.
    """
    plan = [int(i) for i in plan]
    m = PlanModel(s, theta, K_d, K_beta)
    total = 0.0
    prev_mm, prev_b = np.asarray(s.prev_mm, float), float(s.prev_base_deg)
    for k, i in enumerate(plan):
        var = s.gp.variance_after(s.grid[plan[:k]]) if k else s.sigma ** 2
        d = float(np.hypot(*(s.grid[i] - prev_mm)))
        r = float(rotation_deg(prev_b, m.gb[i]))
        g = m.a1 * math.sqrt(max(var[i], 0.0)) + m.b1 + m.static[i] - m.cD * (d - m.Dlo) - m.cR * (r - m.Rlo)
        total += discount ** k * g
        prev_mm, prev_b = s.grid[i], m.gb[i]
    return total


def exhaustive_plan(s: StepState, H: int, theta=0.5, K_d=0.0, K_beta=0.0, discount=1.0,
                    budget_mm=None, budget_deg=None):
    """Enumerate every feasible plan (brute force, for tests): (objective, plan)."""
    best_obj, best_plan = -math.inf, None
    bmm = math.inf if budget_mm is None else budget_mm
    bdeg = math.inf if budget_deg is None else budget_deg

    def rec(state, plan, cd, cr):
        nonlocal best_obj, best_plan
        if len(plan) == H:
            o = plan_objective(s, plan, theta, K_d, K_beta, discount)
            if _better(o, tuple(plan), best_obj, best_plan):
                best_obj, best_plan = o, tuple(plan)
            return
        for i in feasible_window(state):
            i = int(i)
            if s.probed[i] or i in plan:
                continue
            d = float(np.hypot(*(s.grid[i] - state.prev_mm)))
            r = float(rotation_deg(state.prev_base_deg, s.grid_base_deg[i]))
            if cd + d > bmm + _SLACK or cr + r > bdeg + _SLACK:
                continue
            nxt = replace(state, prev_mm=s.grid[i].copy(), prev_base_deg=float(s.grid_base_deg[i]))
            rec(nxt, plan + [i], cd + d, cr + r)

    rec(s, [], 0.0, 0.0)
    return best_obj, best_plan


# ------------------------------------------------------------ continuous
class _ContinuousObjective:
    """The same plan objective for off-grid waypoints (batched over plans).

    J(P) for plans P (B x H x 2, mm): σ_k from the exact posterior covariance
    of the H points (Schur complement of the fantasised earlier waypoints),
    μ from ``gp.predict``, travel and rotation exact (``robot.base_angle_deg``).
    """

    def __init__(self, m: PlanModel, w: np.ndarray):
        self.m, self.w = m, w
        s = m.s
        self.gp, self.robot = s.gp, s.robot
        self.p0 = np.asarray(s.prev_mm, dtype=float)
        self.b0 = float(s.prev_base_deg)

    def base_deg(self, P: np.ndarray) -> np.ndarray:
        return np.asarray(self.robot.base_angle_deg(P), dtype=float)

    def __call__(self, plans: np.ndarray) -> np.ndarray:
        m, gp = self.m, self.gp
        B, H, _ = plans.shape
        pts = plans.reshape(-1, 2)
        kp = gp.kernel.diag(pts)
        Kpp = gp.kernel(pts, pts)
        if gp.n:
            alpha, L = gp.weights()
            Kx = gp.kernel(gp.X, pts)
            mu = gp.prior_mean + Kx.T @ alpha
            Vp = solve_triangular(L, Kx, lower=True, check_finite=False)
            Cpp = Kpp - Vp.T @ Vp
        else:
            mu = np.full(len(pts), gp.prior_mean)
            Cpp = Kpp
        var_t = np.maximum(kp - 0.0, 0.0) if not gp.n else np.maximum(np.diag(Cpp), 0.0)
        mu = mu.reshape(B, H)
        var_t = var_t.reshape(B, H)
        C = np.stack([Cpp[b * H:(b + 1) * H, b * H:(b + 1) * H] for b in range(B)])  # (B, H, H)
        beta = self.base_deg(pts).reshape(B, H)
        prev = np.concatenate([np.broadcast_to(self.p0, (B, 1, 2)), plans], axis=1)
        d = np.linalg.norm(np.diff(prev, axis=1), axis=2)
        bprev = np.concatenate([np.full((B, 1), self.b0), beta], axis=1)
        r = rotation_deg(bprev[:, :-1], bprev[:, 1:])
        dev = np.abs(mu - m.s.level)
        static = -m.theta * (dev - m.dev_lo) / m.dev_span if m.dev_span else np.zeros_like(dev)
        J = np.zeros(B)
        for k in range(H):
            if k == 0:
                var = var_t[:, 0]
            else:
                A = C[:, :k, :k] + m.noise * np.eye(k)
                c = C[:, :k, k]
                var = C[:, k, k] - np.einsum("bi,bi->b", c, np.linalg.solve(A, c[..., None])[..., 0])
            g = m.g_sigma(var) + static[:, k] - m.cD * (d[:, k] - m.Dlo) - m.cR * (r[:, k] - m.Rlo)
            J += self.w[k] * g
        return J


class _SCP:
    """The convex subproblem (built once, re-solved with new Parameters)."""

    def __init__(self, H: int, M: float, N: float, half: tuple[float, float],
                 budget_mm: bool, budget_deg: bool):
        import cvxpy as cp

        self.cp = cp
        # ---- decision variables
        P = cp.Variable((H, 2))
        # ---- parameters
        self.p0 = cp.Parameter(2)
        self.b0 = cp.Parameter()
        self.Pref = cp.Parameter((H, 2))
        self.grad = cp.Parameter((H, 2))
        self.bgrad = cp.Parameter((H, 2))
        self.bconst = cp.Parameter(H)        # β(Pref_k) − ∇β·Pref_k (unwrapped near b0)
        self.delta = cp.Parameter(nonneg=True)
        self.nlim = cp.Parameter(nonneg=True)  # N minus a safety margin
        self.bmm = cp.Parameter(nonneg=True)   # travel budget of the plan (if budget_mm)
        self.bdeg = cp.Parameter(nonneg=True)  # rotation budget of the plan (if budget_deg)
        # ---- objective: linear model of the summed G, small proximal term
        obj = cp.sum(cp.multiply(self.grad, P)) - 1e-3 * cp.sum_squares(P - self.Pref)
        # ---- constraints
        cons = [cp.abs(P[:, 0]) <= half[0], cp.abs(P[:, 1]) <= half[1],
                cp.abs(P - self.Pref) <= self.delta]
        prev = [self.p0] + [P[k] for k in range(H - 1)]
        steps = [cp.norm(P[k] - prev[k]) for k in range(H)]
        if math.isfinite(M):
            cons += [s_ <= M - 1e-7 * max(1.0, M) for s_ in steps]  # strictly inside: solver tolerance
        if budget_mm:
            cons.append(sum(steps) <= self.bmm)
        beta = [self.bconst[k] + self.bgrad[k] @ P[k] for k in range(H)]
        bprev = [self.b0] + beta[:-1]
        rots = [cp.abs(beta[k] - bprev[k]) for k in range(H)]
        if math.isfinite(N):
            cons += [r_ <= self.nlim for r_ in rots]
        if budget_deg:
            cons.append(sum(rots) <= self.bdeg)
        self.P = P
        self.problem = cp.Problem(cp.Maximize(obj), cons)
        assert self.problem.is_dpp()

    def solve(self):
        self.problem.solve(solver="CLARABEL", warm_start=True)
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self.P.value is None:
            raise RuntimeError(f"convex subproblem: {self.problem.status}")
        return np.array(self.P.value)


# ------------------------------------------------------------------ solver
@dataclass(frozen=True)
class MultistepOptions(Eq1Options):
    horizon: int = option(2, "planned probes H (1 is grid_exact)", ge=1)
    variant: str = option("exact", "branch and bound on the grid, or SCP polishing of its plan off the grid",
                          choices=("exact", "scp"))
    time_limit_ms: float | None = option(1000.0, "anytime limit of the branch and bound per step (ms; the best "
                                         "plan so far, its bound_gap reported; None: unbounded)", gt=0)
    discount: float = option(1.0, "weight discount^(k−1) of the k-th planned step", gt=0, le=1)
    budget_mm: float | None = option(None, "total travel over the horizon (mm)", ge=0)
    budget_deg: float | None = option(None, "total base rotation over the horizon (deg)", ge=0)
    scp_iterations: int = option(4, "maximum SCP iterations (variant scp)", ge=0)
    max_nodes: int | None = option(None, "deterministic anytime budget: branch-and-bound nodes (then bound_gap)",
                                   ge=1)


@register("multistep")
class Multistep(Solver):
    """Receding-horizon lookahead of ``horizon`` probes under the per-step limits M, N.

    Options: :class:`MultistepOptions`.
    """

    constrained = True

    Options = MultistepOptions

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
    def _neighbours(self, m: PlanModel, s: StepState) -> _Neighbours:
        key = (s.max_step_mm, s.max_base_rotation_deg, s.shape, s.spacing_mm, id(s.grid_base_deg))
        if key != self._nb_key:
            self._nb = _Neighbours(m, s.max_step_mm, s.max_base_rotation_deg)
            self._nb_key = key
            self._nb_ref = s.grid_base_deg  # keep the array alive so its id stays unique
        return self._nb

    def search(self, s: StepState, H: int | None = None, bound: bool = True) -> tuple[_Search, PlanModel]:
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
        srch = _Search(m, nb, H, w, bmm, bdeg, deadline, bound=bound, max_nodes=self.max_nodes)
        srch.run()
        return srch, m

    def _budgets(self, s: StepState) -> tuple[float | None, float | None]:
        """Travel and rotation the plan may spend: the horizon budgets capped by the episode's."""
        out = []
        for own, left in ((self.budget_mm, s.travel_left_mm), (self.budget_deg, s.rotation_left_deg)):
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
            prop = self._fallback_solver.propose(s)
            prop.fallback = prop.fallback or "error"
            prop.diagnostics.update({"error": f"{type(exc).__name__}: {exc}",
                                     "plan_mm": [prop.point_mm.tolist()], "plan_objective": prop.objective,
                                     "bound_gap": math.nan, "nodes": 0,
                                     "time_ms": 1e3 * (time.perf_counter() - t0)})
            return prop

    def _propose(self, s: StepState, t0: float) -> Proposal:
        srch = m = None
        H = self.horizon
        nodes = 0
        while H >= 1:
            srch, m = self.search(s, H)
            nodes += srch.nodes
            if srch.best_plan is not None:
                break
            if srch.timed_out or srch.capped:
                break
            H -= 1
        if srch is None or srch.best_plan is None:
            prop = self._fallback_solver.propose(s)
            if srch is not None and (srch.timed_out or srch.capped):
                prop.fallback = "timeout"
            else:
                prop.fallback = prop.fallback or "reprobe"
            prop.diagnostics.update({"plan_mm": [prop.point_mm.tolist()],
                                     "plan_index": [prop.index], "plan_objective": prop.objective,
                                     "bound_gap": math.nan, "nodes": nodes, "horizon_used": 1,
                                     "time_ms": 1e3 * (time.perf_counter() - t0)})
            return prop
        plan = list(srch.best_plan)
        plan_mm = s.grid[plan].copy()
        obj = srch.best_obj
        gap = max(0.0, srch.open_bound - obj) if (srch.timed_out or srch.capped) else 0.0
        if srch.greedy:
            gap = math.inf  # reported as None: the greedy finish has no bound
        diag: dict[str, Any] = {"horizon_used": H, "nodes": nodes, "timed_out": srch.timed_out,
                                "node_capped": srch.capped, "plan_index": plan}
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
                self._scp = _SCP(H, s.max_step_mm, s.max_base_rotation_deg, half, bmm is not None, bdeg is not None)
                self._scp_key = key
            sub = self._scp
        except _cvxpy_errors() as exc:  # cvxpy missing or the problem not buildable
            info.update(scp_status="solver_error", fallback="discrete", scp_error=str(exc))
            return P, obj, info
        J = _ContinuousObjective(m, w)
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
            except _cvxpy_errors() as exc:  # the convex solver failed: keep the best plan so far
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
