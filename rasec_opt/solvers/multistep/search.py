"""Branch and bound over the pruned grid graph: exact lookahead with a valid upper bound
(see the package docstring), anytime under a time or node limit."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ...robots import rotation_deg
from ..fresh import unprobed
from ..grid_exact import feasible_window
from .model import CHUNK, SLACK, TIE, Neighbours, PlanModel, better

__all__ = ["BOUND_ENTRIES_PER_NODE", "FIRST_PLAN_BUDGETS", "MIN_BOUND_ENTRIES", "Search", "SearchLimits"]


# ---------------------------------------------------------------- B&B search
class _Late(Exception):
    """The bounds of the first plan cost more than the limit allows: finish it greedily."""


#: the bounds of the first plan may fill this many bound-table entries per node of
#: ``max_nodes`` (a node costs about as much as 2000 entries: the budget's cost once
#: more), and at least MIN_BOUND_ENTRIES, before the plan is finished greedily: the
#: deterministic counterpart of the time limit's overrun ("as much again, at least 0.1 s")
BOUND_ENTRIES_PER_NODE = 4000
MIN_BOUND_ENTRIES = 2_000_000

#: before its first complete plan the search may spend this many times the budget
#: (``max_nodes`` nodes; under a time limit this many times the limit, at least 0.1 s
#: each), backtracking out of dead ends (budgets spent, neighbours probed); past it the
#: search gives up on this horizon without a plan and the solver tries a shorter one
FIRST_PLAN_BUDGETS = 4


@dataclass(frozen=True)
class SearchLimits:
    """What one search may spend: the plan's travel (mm) and base rotation (deg) budgets, the
    ``time.perf_counter()`` deadline (s) and the node budget; ``None``: no such limit."""

    budget_mm: float | None
    budget_deg: float | None
    deadline: float | None
    max_nodes: int | None = None


@dataclass(frozen=True)
class _Leaves:
    """The children of a node one level above the leaves, in the order they are tried: grid
    indices, fantasy rows, variances, objectives so far, travel (mm) and rotation (deg) so far,
    bounds."""

    Y: np.ndarray
    vy: np.ndarray
    var: np.ndarray
    tot: np.ndarray
    cum_d: np.ndarray
    cum_r: np.ndarray
    bnd: np.ndarray
    order: np.ndarray


class Search:
    def __init__(self, m: PlanModel, nb: Neighbours, H: int, w: np.ndarray, limits: SearchLimits,
                 bound: bool = True):
        budget_mm, budget_deg = limits.budget_mm, limits.budget_deg
        deadline, max_nodes = limits.deadline, limits.max_nodes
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
        self.greedy = False  # the first plan's bounds cost too much: finish it greedily, without bounds
        # the first plan may overrun the limit by as much again (at least 0.1 s) before it turns greedy
        limit = None if deadline is None else max(deadline - time.perf_counter(), 0.1)
        self.hard_deadline = None if deadline is None else deadline + limit
        self.first_deadline = None if deadline is None else time.perf_counter() + FIRST_PLAN_BUDGETS * limit
        # (plus H: the first descent always reaches its last level)
        self.max_first_nodes = None if max_nodes is None else FIRST_PLAN_BUDGETS * max_nodes + H
        self.stopped = False  # a limit ended the search (with or without a plan)
        self.max_bound_entries = (None if max_nodes is None
                                  else max(BOUND_ENTRIES_PER_NODE * max_nodes, MIN_BOUND_ENTRIES))
        self.bound_entries = 0
        # A_j(x) = max of G0 over the points reachable from x in j feasible steps
        # (neighbour table: disk ∩ wedge), computed lazily where asked for
        # every step after the first joins two distinct grid points, so it travels at least
        # the smallest neighbour offset: a node whose remaining steps cannot fit the travel
        # budget has no complete plan below it and is not expanded
        pos = nb.dist[nb.dist > 0]
        self.min_step = float(pos.min()) if len(pos) else 0.0
        self._g0 = m.g0() if (bound and H > 1) else None
        self._A: dict[int, np.ndarray] = {}

    def A(self, j: int, Y: np.ndarray) -> np.ndarray:
        """A_j at grid indices Y (A_0 = G0, A_j = max over feasible neighbours of A_{j−1})."""
        if j == 0:
            return self._g0[Y]
        if self.best_plan is None:
            if self.max_bound_entries is not None and self.bound_entries > self.max_bound_entries:
                self.capped = True
                raise _Late
            if self.hard_deadline is not None and time.perf_counter() > self.hard_deadline:
                self.timed_out = True
                raise _Late
        arr = self._A.get(j)
        if arr is None:
            arr = self._A[j] = np.full(len(self._g0), np.nan)
        need = Y[np.isnan(arr[Y])]
        if len(need):
            need = np.flatnonzero(np.bincount(need, minlength=len(arr)))
            nb = self.nb
            Z = nb.Z[need]
            self.bound_entries += Z.size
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
        """Stop? With a plan: at the time limit or the node budget ``max_nodes`` (a greedy
        finish stops at its first plan). Without one: at FIRST_PLAN_BUDGETS times them."""
        if self.stopped:
            return True
        if self.best_plan is None:
            if self.max_first_nodes is not None and self.nodes >= self.max_first_nodes:
                self.capped = self.stopped = True
            elif self.first_deadline is not None and time.perf_counter() > self.first_deadline:
                self.timed_out = self.stopped = True
        elif self.greedy:
            self.stopped = True
        elif self.max_nodes is not None and self.nodes >= self.max_nodes:
            self.capped = self.stopped = True
        elif self.deadline is not None and time.perf_counter() > self.deadline:
            self.timed_out = self.stopped = True
        return self.stopped

    # children of the root (x_{t-1}, possibly off the grid)
    def root_children(self):
        s, m = self.m.s, self.m
        idx = unprobed(s, feasible_window(s))  # nor within 0.5 mm of a probe off the grid
        d = s.distance_mm[idx]
        r = s.rotation_deg[idx]
        ok = (d + (self.H - 1) * self.min_step <= self.bmm + SLACK) & (r <= self.bdeg + SLACK)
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
        rest = (self.H - len(path) - 1) * self.min_step  # the least travel of the steps after Y
        ok = ~m.s.probed[Y] & (cum_d + d + rest <= self.bmm + SLACK) & (cum_r + r <= self.bdeg + SLACK)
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
            except _Late:  # the bounds cost more than the limit allows: one greedy plan, gap unknown
                self.greedy = True
                bnd = tot.copy()
        order = np.lexsort((Y, -bnd))
        if k == self.H - 2:
            self._leaf_batches(path, Lf, _Leaves(Y, vy, var, tot, cum_d + d, cum_r + r, bnd, order))
            return
        for pos, j in enumerate(order):
            if bnd[j] < self.best_obj - TIE:
                break
            if self._time_up():
                self.open_bound = max(self.open_bound, float(bnd[j]))
                return
            y = int(Y[j])
            self._expand(path + [y], self.m.extend(Lf, vy[:, j], var[j]), float(tot[j]),
                         cum_d + d[j], cum_r + r[j])
            if self.stopped:
                # the unexplored siblings are open too: the next one has the largest bound
                if pos + 1 < len(order):
                    self.open_bound = max(self.open_bound, float(bnd[order[pos + 1]]))
                return

    def _leaf_batches(self, path, Lf, leaves: _Leaves):
        m, nb = self.m, self.nb
        Y, vy, var, tot, bnd, order = leaves.Y, leaves.vy, leaves.var, leaves.tot, leaves.bnd, leaves.order
        cum_d, cum_r = leaves.cum_d, leaves.cum_r
        pos = 0
        while pos < len(order):
            if bnd[order[pos]] < self.best_obj - TIE:
                return
            if self._time_up():
                self.open_bound = max(self.open_bound, float(bnd[order[pos]]))
                return
            sel = order[pos:pos + CHUNK]
            sel = sel[bnd[sel] >= self.best_obj - TIE]
            pos += CHUNK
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
            mask &= (cum_d[sel][:, None] + dist <= self.bmm + SLACK) & (cum_r[sel][:, None] + rot <= self.bdeg + SLACK)
            wH = self.w[self.H - 1]
            base = tot[sel][:, None] + wH * (m.static[Zs] - m.cD * (dist - m.Dlo) - m.cR * (rot - m.Rlo))
            # entry bound: σ² after y can only be smaller than σ² after the path
            ub = np.where(mask, base + wH * m.g_sigma(var_u)[inv], -np.inf)
            ri, ci = np.nonzero(mask & (ub >= self.best_obj - TIE))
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
                if o < self.best_obj - TIE:
                    break
                plan = tuple(path) + (int(Ys[ri[i]]), int(zsel[i]))
                if better(o, plan, self.best_obj, self.best_plan):
                    self.best_obj, self.best_plan = o, plan
