"""``route``: plan the episode as a route under hard per-step limits and episode budgets.

Idea. The accurate solver (``lattice``: exploration lattice, then edge
pinning on a band model) moves wherever the information is, which costs 2-4x
the travel and rotation of RASEC and breaks under hard limits. ``route``
keeps lattice's map and pinning values but decides *where to go* as a
routing problem:

* **Exploration by band hypotheses** (:mod:`.route_cover`): every smallest
  band of the family that holds no probe yet is an open hypothesis; a grid
  point is worth the number of open hypotheses it lies in. Every probe closes
  the hypotheses it lies in, including the probes made on the way to a
  target, so intermediate probes are never wasted, and hypotheses that
  overlap a band already found are closed too.
* **Cost in probes and budget**: reaching a point takes
  ``max(ceil(d / M), ceil(r / N))`` steps (travel d, base rotation r of the
  robot model: the planar bearing or the UR5's shoulder pan), and spends d
  and r of the budgets. A target's rate is its value divided by
  ``steps + w_travel d / D + w_rotation r / R``, with D, R the travel and
  rotation left per remaining probe: moves along a line of constant base
  angle (a spoke through the planar base) are cheap, sideways moves near
  the base dear. The best-rate target is chosen anew at every step (receding
  horizon) and approached by the feasible step that leaves the fewest steps
  to it, taking the most valuable one among those.
* **Phases**: exploration while hypotheses are open and more than
  ``pin_share`` of the probes and budgets are left; then lattice's edge
  pinning values (straddling-pair bisection, fitted-box edges, splits).
* **Hard limits**: every proposal lies within min(M, travel left) and
  min(N, rotation left) of the current pose; when nothing else is, the
  proposal is to stay (re-probe x_{t-1}), which is always feasible.

The map is lattice's band model (rotated boxes, cluster splitting), which
falls back to the GP's {μ ≥ h} component on regions no box fits.

Only the StepState (and, at reset, the problem's probe count) is read — never
the phantom. Deterministic. Units: mm and degrees.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..acquisition import StepState
from ..robots import rotation_deg
from .bands import _box_sd, _rot
from .edge import _nearest
from .base import Proposal, Solver, register
from .lattice import Lattice
from .route_cover import Hypotheses
from .route_design import best_tour
from .scoring import _check_nonneg

__all__ = ["Route"]


def _check_pos(name: str, v: float) -> float:
    v = float(v)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name}: expected a number > 0, got {v}")
    return v


class _Pinning(Lattice):
    """Lattice's pinning values and band model, the fit computed once per step."""

    _key: tuple | None = None
    _fit = None

    def _estimate(self, s: StepState):
        X, y = s.gp.X, s.gp.y
        key = (len(X), float(X.sum()), float((X ** 2).sum()), float(y.sum()), float(s.level))
        if key != self._key:
            self._key, self._fit = key, super()._estimate(s)
        return self._fit


@register("route")
class Route(Solver):
    """Band-hypothesis exploration and edge pinning, routed under limits and budgets (module docstring).

    Parameters
    ----------
    min_band_mm : (length, width)
        The smallest band of the family (mm); exploration hits every band at least this big.
    max_angle_deg : float
        Bands are rotated within ±this (degrees, mod 90°), also the box angle prior.
    pin_share : float in [0, 1)
        Exploration stops when no more than this share of the probes or of a budget is left.
    w_travel, w_rotation : float
        Weight of a move's travel and rotation (relative to what is left per probe) in its cost.
    n_probes : int
        The episode's probe count (0: the problem's).
    """

    constrained = True

    def __init__(self, min_band_mm: tuple = (20.0, 6.0), max_angle_deg: float = 20.0,
                 pin_share: float = 0.45, w_travel: float = 0.3, w_rotation: float = 0.3,
                 gap_mm: float = 2.0, ext_mm: float = 6.5, ext_weight: float = 0.5, max_band_mm: tuple = (35.0, 12.0),
                 side_weight: float = 1.0, n_probes: int = 0,
                 budget_travel_mm: float = math.inf, budget_rotation_deg: float = math.inf):
        L, W = (float(a) for a in min_band_mm)
        if not (L > 0 and W > 0 and math.isfinite(L) and math.isfinite(W)):
            raise ValueError(f"min_band_mm: expected two numbers > 0, got {min_band_mm}")
        self.min_band_mm = (L, W)
        self.max_angle_deg = _check_nonneg("max_angle_deg", max_angle_deg)
        self.pin_share = _check_nonneg("pin_share", pin_share)
        if self.pin_share >= 1.0:
            raise ValueError(f"pin_share: expected a number in [0, 1), got {pin_share}")
        self.w_travel = _check_nonneg("w_travel", w_travel)
        self.w_rotation = _check_nonneg("w_rotation", w_rotation)
        self.gap_mm = _check_nonneg("gap_mm", gap_mm)
        if isinstance(n_probes, bool) or int(n_probes) != n_probes or n_probes < 0:
            raise ValueError(f"n_probes: expected an integer >= 0, got {n_probes}")
        self.n_probes = int(n_probes)
        self.budget_travel_mm = float(budget_travel_mm)
        self.budget_rotation_deg = float(budget_rotation_deg)
        self.side_weight = _check_nonneg("side_weight", side_weight)
        self.ext_mm = _check_nonneg("ext_mm", ext_mm)
        self.ext_weight = _check_nonneg("ext_weight", ext_weight)
        self.max_band_mm = (float(max_band_mm[0]), float(max_band_mm[1]))
        self._pin = _Pinning(angle_prior_deg=self.max_angle_deg, side_weight=self.side_weight)
        self._pin._lat = np.zeros((0, 2))
        self._hyp: Hypotheses | None = None
        self._gain_ref: float | None = None
        self._tour: np.ndarray | None = None
        self._ptr = 0
        self._tour_name = ""
        self._horizon = self.n_probes or 60
        self._budget0: tuple[float, float] | None = None

    def options(self):
        o = {"min_band_mm": list(self.min_band_mm), "max_angle_deg": self.max_angle_deg,
             "pin_share": self.pin_share, "w_travel": self.w_travel, "w_rotation": self.w_rotation,
             "gap_mm": self.gap_mm, "side_weight": self.side_weight,
             "ext_mm": self.ext_mm, "ext_weight": self.ext_weight,
             "max_band_mm": list(self.max_band_mm), "n_probes": self.n_probes}
        if math.isfinite(self.budget_travel_mm):
            o["budget_travel_mm"] = self.budget_travel_mm
        if math.isfinite(self.budget_rotation_deg):
            o["budget_rotation_deg"] = self.budget_rotation_deg
        return o

    def reset(self, problem, rng) -> None:
        self._hyp = None
        self._gain_ref = None
        self._tour = None
        self._ptr = 0
        self._budget0 = None
        self._pin._key = None
        self._horizon = self.n_probes or int(getattr(problem, "n_probes", 60) or 60)

    # ------------------------------------------------------------ budgets
    def _left(self, s: StepState) -> tuple[float, float]:
        """Travel (mm) and rotation (deg) left of the episode budgets before this step."""
        tl = float(getattr(s, "travel_left_mm", math.inf))
        rl = float(getattr(s, "rotation_left_deg", math.inf))
        X = s.gp.X
        if (math.isfinite(self.budget_travel_mm) or math.isfinite(self.budget_rotation_deg)) and len(X) > 1:
            used_d = float(np.hypot(*np.diff(X, axis=0).T).sum())
            idx = np.array([_nearest(s, p) for p in X])
            used_r = float(rotation_deg(s.grid_base_deg[idx[:-1]], s.grid_base_deg[idx[1:]]).sum())
        else:
            used_d = used_r = 0.0
        tl = min(tl, self.budget_travel_mm - used_d)
        rl = min(rl, self.budget_rotation_deg - used_r)
        return max(0.0, tl), max(0.0, rl)

    # ----------------------------------------------------------- propose
    def propose(self, s: StepState) -> Proposal:
        t0 = time.perf_counter()
        tl, rl = self._left(s)
        if self._budget0 is None:
            self._budget0 = (tl, rl)
        Ml, Nl = min(s.max_step_mm, tl), min(s.max_base_rotation_deg, rl)
        d, r = s.distance_mm, s.rotation_deg
        feas = (d <= Ml) & (r <= Nl)
        left = max(1, self._horizon - s.t)
        Dbar = tl / left if math.isfinite(tl) else math.inf
        Rbar = rl / left if math.isfinite(rl) else math.inf
        # value of every grid point: open band hypotheses, or lattice's pinning values
        phase, value, forced = self._values(s, tl, rl, left)
        value = np.where(s.probed, 0.0, value)
        reach = (d <= tl) & (r <= rl)
        steps = np.maximum(_ceil(d, s.max_step_mm), _ceil(r, s.max_base_rotation_deg))
        steps = np.maximum(steps, 1.0)
        cost = steps.copy()
        if math.isfinite(Dbar) and Dbar > 0:
            cost += self.w_travel * d / Dbar
        elif Dbar == 0:
            cost += np.where(d > 0, np.inf, 0.0)
        if math.isfinite(Rbar) and Rbar > 0:
            cost += self.w_rotation * r / Rbar
        elif Rbar == 0:
            cost += np.where(r > 0, np.inf, 0.0)
        rate = np.where(reach & (value > 0), value / cost, -np.inf)
        fallback: str | bool = False
        if not np.isfinite(rate).any() or not feas.any():
            i = self._stay_index(s, feas)
            fallback = "stay"
            target = i
        else:
            target = int(np.argmax(rate)) if forced is None else forced
            i = self._step_toward(s, target, feas, value)
        if i is None:
            point = np.asarray(s.prev_mm, dtype=float).copy()
            idx = None
        else:
            point, idx = s.grid[i].copy(), int(i)
        ok = bool(np.hypot(*(point - s.prev_mm)) <= Ml and (idx is None or r[idx] <= Nl))
        return Proposal(point_mm=point, index=idx, objective=float(rate[target]) if idx is not None and
                        np.isfinite(rate[target]) else 0.0, feasible=ok, diagnostics={
                            "time_ms": 1e3 * (time.perf_counter() - t0), "phase": phase,
                            "target_mm": [float(a) for a in s.grid[target]], "fallback": fallback})

    def _values(self, s: StepState, tl: float, rl: float, left: int) -> tuple[str, np.ndarray, int | None]:
        if self._hyp is None:
            self._hyp = Hypotheses(s.grid, s.shape, s.spacing_mm, self.min_band_mm, self.max_angle_deg)
        self._hyp.update(s.gp.X)
        fits = None
        if len(s.gp.X) and (s.gp.y >= s.level).any():
            _, fits = self._pin._estimate(s)
        sds = [_box_sd(s.grid, f[0], f[1]) for f in (fits or ()) if f is not None]
        op = self._hyp.open_now(sds, self.gap_mm)
        if self._gain_ref is None:
            self._gain_ref = max(1.0, float(self._hyp.gain(self._hyp.initial).max()))
        ext = open_sides(s, fits, self.ext_mm, self.max_band_mm, self.min_band_mm) if fits else None
        # open hypotheses may hide a whole band: explore them down to the last pin_share / 2;
        # open sides of found bands only down to pin_share
        if op.any() and self._share_left(tl, rl, left) > 0.5 * self.pin_share:
            gain = self._hyp.gain(op) / self._gain_ref
            if self._tour is None:
                self._tour = self._plan_tour(s, tl, rl)
            while self._ptr < len(self._tour) and gain[self._tour[self._ptr]] <= 0:
                self._ptr += 1
            if self._ptr < len(self._tour):
                return "tour", gain, int(self._tour[self._ptr])
            if ext is not None:
                gain = gain + self.ext_weight * np.minimum(ext, 1.0)
            return "explore", gain, None
        if ext is not None and ext.any() and self._share_left(tl, rl, left) > self.pin_share:
            return "extend", ext, None
        value, _ = self._pin.values(s)
        return "pin", value, None

    def _plan_tour(self, s: StepState, tl: float, rl: float) -> np.ndarray:
        """The cheapest exploration design's tour from here (:func:`.route_design.best_tour`)."""
        T = self._horizon
        w_d = self.w_travel * T / tl if math.isfinite(tl) and tl > 0 else 0.0
        w_r = self.w_rotation * T / rl if math.isfinite(rl) and rl > 0 else 0.0
        start = _nearest(s, s.prev_mm)
        X0 = s.gp.X

        def residual(order: np.ndarray) -> float:
            H = Hypotheses(s.grid, s.shape, s.spacing_mm, self.min_band_mm, self.max_angle_deg)
            pts = list(X0) + list(s.grid[order])
            H.update(np.array(pts))
            extra = 0
            while H.open.any() and extra < 12:
                pts.append(s.grid[int(np.argmax(H.gain(H.open)))])
                H.update(np.array(pts))
                extra += 1
            return 2.0 * extra

        out = best_tour(s.grid, s.shape, s.spacing_mm, s.grid_base_deg, start, s.max_step_mm,
                        s.max_base_rotation_deg, w_d, w_r, self.min_band_mm, self.max_angle_deg, residual)
        self._tour_name = out[0] if out else ""
        return out[1] if out else np.zeros(0, int)

    def _share_left(self, tl: float, rl: float, left: int) -> float:
        """The smallest share left of the probes and of each finite budget (1 at the start)."""
        T0, R0 = self._budget0
        share = left / self._horizon
        if math.isfinite(T0) and T0 > 0:
            share = min(share, tl / T0)
        if math.isfinite(R0) and R0 > 0:
            share = min(share, rl / R0)
        return share

    def _step_toward(self, s: StepState, target: int, feas: np.ndarray, value: np.ndarray) -> int | None:
        """The feasible grid point leaving the fewest steps to ``target``; then the most valuable."""
        F = np.flatnonzero(feas)
        if feas[target]:
            return target
        g = s.grid[target]
        dd = np.hypot(s.grid[F, 0] - g[0], s.grid[F, 1] - g[1])
        rr = rotation_deg(s.grid_base_deg[F], s.grid_base_deg[target])
        rest = np.maximum(_ceil(dd, s.max_step_mm), _ceil(rr, s.max_base_rotation_deg))
        best = rest.min()
        cand = F[rest == best]
        dc = dd[rest == best]
        # most valuable intermediate probe, then the one nearest the target, then the lowest index
        o = np.lexsort((cand, dc, -value[cand]))
        return int(cand[o[0]])

    def _stay_index(self, s: StepState, feas: np.ndarray) -> int | None:
        i = _nearest(s, s.prev_mm)
        if np.allclose(s.grid[i], s.prev_mm, atol=1e-9):
            return i
        return None

    def estimate(self, s: StepState) -> np.ndarray | None:
        return self._pin.estimate(s)


def _ceil(a: np.ndarray, lim: float) -> np.ndarray:
    """Steps of at most ``lim`` to cover ``a`` (one step when there is no limit)."""
    if math.isinf(lim):
        return np.ones_like(a)
    return np.ceil(a / lim - 1e-9)



def open_sides(s: StepState, fits, ext_mm: float, max_band_mm=(35.0, 12.0), min_band_mm=(20.0, 6.0)) -> np.ndarray:
    """Value (N,) of probing half-way into each fitted side's open interval wider than ``ext_mm``.

    For a side of a fitted box, the interval runs from the outermost soft probe
    of the box to the nearest hard probe beyond it in the side's slab, or up
    to the largest band of the family when there is none. Grid points within
    1 mm of the interval's middle line, along the side, are worth the interval's
    area over the smallest band's (units of :class:`~.route_cover.Hypotheses`' gain).
    """
    X, y, h, G = s.gp.X, s.gp.y, s.level, s.grid
    out = np.zeros(len(G))
    if not fits:
        return out
    soft = y >= h
    hard = ~soft
    area0 = min_band_mm[0] * min_band_mm[1]
    for f in fits:
        if f is None:
            continue
        t, box = f[0], f[1]
        ux, vx = _rot(X, np.array([t]))
        ux, vx = ux[0], vx[0]
        ug, vg = _rot(G, np.array([t]))
        ug, vg = ug[0], vg[0]
        e = 1e-6
        mine = soft & (ux >= box[0] - e) & (ux <= box[1] + e) & (vx >= box[2] - e) & (vx <= box[3] + e)
        if not mine.any():
            continue
        us0, us1, vs0, vs1 = ux[mine].min(), ux[mine].max(), vx[mine].min(), vx[mine].max()
        long_u = (us1 - us0) >= (vs1 - vs0)
        Lmax, Wmax = max_band_mm
        room_u = (Lmax if long_u else Wmax) - (us1 - us0)
        room_v = (Wmax if long_u else Lmax) - (vs1 - vs0)
        sides = ((ux, ug, +1.0, us1, vx, vg, vs0, vs1, room_u), (ux, ug, -1.0, us0, vx, vg, vs0, vs1, room_u),
                 (vx, vg, +1.0, vs1, ux, ug, us0, us1, room_v), (vx, vg, -1.0, vs0, ux, ug, us0, us1, room_v))
        for nX, nG, sg, ext, aX, aG, lo, hi, room in sides:
            inslab = hard & (aX >= lo - e) & (aX <= hi + e) & (sg * (nX - ext) > 0)
            w = float((sg * (nX[inslab] - ext)).min()) if inslab.any() else math.inf
            w = min(w, room + 1.0)
            if w <= ext_mm:
                continue
            target = ext + sg * 0.5 * w
            near = (np.abs(nG - target) <= 1.0) & (aG >= lo - 0.5) & (aG <= hi + 0.5)
            val = w * max(hi - lo, 1.0) / area0
            out = np.where(near & ~s.probed, np.maximum(out, val), out)
    return out
