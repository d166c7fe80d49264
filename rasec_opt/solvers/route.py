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
  overlap a band already found are closed too. After the tour, once the
  map (weighing the band model most) holds an elongated region tilted beyond
  the family's angles, the hypotheses are every smallest band at any angle
  (``explore_any_angle``): the readings say the family is too narrow here.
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
  ``pin_share`` of the probes and budgets are left (without a budget, of a
  virtual one: what the tour needs over ``tour_share``); then lattice's edge
  pinning values (straddling-pair bisection, fitted-box edges, splits),
  switched by the map's model weights towards what the region model leaves
  open: as far as the map believes the models other than the band model
  (beyond ``open_from``), the pinning goes where its P is uncertain and far
  from every probe (:meth:`.route_region.RouteMap.pin_values`), so a disc or
  an arc has its boundary pinned where the GP is unsure, not a box's edges.
* **Hard limits**: every proposal lies within min(M, travel left) and
  min(N, rotation left) of the current pose, through unprobed points; else
  :func:`.grid_exact.fresh_or_stay` (the stay last: always feasible).

The boxes that steer the pinning are lattice's band model (rotated boxes, cluster
merging and splitting, the GP's {μ ≥ h} component where no box fits), fitted from
a single soft probe on at the max-margin angle nearest the family's mean angle and
*completed* to the family's band sizes (:mod:`rasec_opt.regions.band_map`): with few
probes per band a box has a band's expected size, not the soft probes' hull.

The band model is held, not inherited: ``Route.model`` is a
:class:`~rasec_opt.regions.band_model.BandModel` of the options' family
(:attr:`RouteOptions.family`), the region model of :mod:`rasec_opt.regions`
whose protocol (P(inside), the F1-optimal mask, the evidence, what is open)
any planner can read.

The map the estimate returns comes from the region model named by
``region_model`` (:mod:`rasec_opt.regions.registry`, held as ``Route.map``,
:mod:`.route_region`): by default ``"evidence"``, the band model and a
background-prior GP weighed by how well each explains the readings, so
bands are mapped by the band posterior and discs, arcs and unions by the GP;
``"bands"`` is the band posterior alone (each box's posterior given every probe,
:mod:`rasec_opt.regions.band_posterior`, thresholded for the best expected F1). The evidence (a
cross-validated score) is re-computed every ``evidence_every`` readings.

Only the StepState and the solver context (with the planned probe count) are
read — never the phantom. Deterministic. Units: mm and degrees.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..acquisition import StepState
from ..band_family import RING_FAMILY, BandFamily
from ..bounds import GridCost
from ..numerics import nearest_grid_index
from ..problem_model import Problem
from ..regions.band_model import BandModel, BoxSettings
from ..regions.band_region import BandPrior
from ..regions.band_trust import between_readings
from ..regions.boxes import box_sd
from ..regions.registry import REGION_MODELS, region_model_names
from ..robots import rotation_deg
from ..screen import Screen
from .base import Proposal, Solver, register
from .fresh import unprobed
from .grid_exact import fresh_or_stay
from .kit import SolverOptions, option
from .lattice import Lattice, restrict_state
from .route_cover import Hypotheses
from .route_design import TourCost, TourFill, TourGrid, best_tour, budget_cost, move_steps
from .route_region import RouteMap
from .route_sides import open_sides

__all__ = ["DEFAULT_PROBES", "DEFAULT_READING_ERROR", "Route", "RouteOptions", "open_sides"]

#: the episode length planned for when the solver's context gives none: a problem's default ``n_probes``
DEFAULT_PROBES: int = next(f.default for f in fields(Problem) if f.name == "n_probes")

#: the share of wrong readings the band posterior assumes by default where the problem says a
#: contact can fail (``reading_error``'s default there): the bad-contact rate of the shipped
#: sensor studies (docs/sensors.md), at which a lone wrong reading is worth weighing
DEFAULT_READING_ERROR: float = 0.05


@dataclass(frozen=True)
class RouteOptions(SolverOptions):
    """``route``'s options (one configuration for every problem and robot)."""

    min_length_mm: float = option(RING_FAMILY.length_mm[0], "length of the smallest band of the family (mm)", gt=0,
                                  at_most="max_length_mm")
    min_width_mm: float = option(RING_FAMILY.width_mm[0], "width of the smallest band of the family (mm)", gt=0,
                                 at_most="max_width_mm")
    max_length_mm: float = option(RING_FAMILY.length_mm[1], "length of the largest band of the family (mm)", gt=0,
                                  le=1000)
    max_width_mm: float = option(RING_FAMILY.width_mm[1], "width of the largest band of the family (mm)", gt=0, le=1000)
    max_angle_deg: float = option(RING_FAMILY.max_angle_deg, "bands are rotated within ± this (mod 90°) (deg)", ge=0, le=45)
    pin_share: float = option(0.45, "extend found bands while more than this share of the probes and "
                              "budgets is left; explore down to half of it", ge=0, lt=1)
    w_travel: float = option(0.3, "weight of a move's travel, per travel left per probe, in its cost", ge=0)
    w_rotation: float = option(0.3, "weight of a move's rotation, per rotation left per probe, in its cost", ge=0)
    gap_mm: float = option(2.0, "bands are at least this far apart: no hypothesis this close to a found band (mm)",
                           ge=0)
    ext_mm: float = option(4.5, "an open interval beyond a found band's side wider than this is explored (mm)",
                           ge=0)
    ext_weight: float = option(0.5, "weight of open sides against open hypotheses while exploring", ge=0)
    merge_mm: float = option(6.0, "the band model merges clusters whose soft probes are this close, if one box "
                             "fits them (mm)", ge=0)
    tour_share: float = option(0.5, "the exploration tour: the complete design with the most lines that "
                               "fits in this share of the probes and budgets", gt=0, le=1)
    complete: bool = option(True, "the map completes each fitted box to the family's band sizes "
                            "(expected sides given the probes)")
    min_soft: int = option(1, "soft probes a cluster needs for a box", ge=1)
    prior_angle: bool = option(True, "a box's angle: of the max-margin angles the one nearest 0 (the family's "
                               "mean), not the most compact box")
    near_level: float = option(0.25, "the band model leaves out readings at the level or up to this share of "
                               "the soft/hard contrast below it (edge probes read the level)", ge=0, lt=1)
    pin_weight: float = option(4.0, "weight of a fitted box edge point's distance to its nearest probe "
                               "while pinning (lattice's value)", ge=0)
    posterior_map: bool = option(True, "the map: each fitted band's posterior given every probe and the family's "
                                 "sizes, thresholded for the best expected F1 (false: the completed boxes)")
    reading_error: float | None = option(None, "probability that a reading is wrong (a slipped or lost contact): "
                                         "where no band agrees with every reading, the posterior map weighs the "
                                         "bands with one wrong reading, and a lone soft reading competes with 'no "
                                         "band' (0: every reading is right; default: 0.05 where the problem says "
                                         "contacts can fail, outliers = 'reprobe', else 0; with noise told to the "
                                         "GP, at least the share of readings its noise puts beyond the level)", ge=0, lt=1)
    doubt_edges: bool = option(True, "with a reading error, a box whose only readings are in-between ones (near the "
                               "level) weighs its band against 'they are wrong and there is no band' (a genuine "
                               "one lies on an edge, likely only where a band puts its edge next to it)")
    expected_bands: float = option(RING_FAMILY.mean_count, "bands expected in the workspace (the family's mean count): the prior a lone "
                                   "soft reading's band is weighed with", gt=0)
    residual_probes: int = option(12, "a candidate tour's residual: the extra probes a greedy cover needs after "
                                  "it, counted up to this many (a tour leaving more is as bad)", ge=0)
    residual_weight: float = option(2.0, "a candidate tour's cost per extra probe its residual needs (an extra probe "
                                    "off the tour costs about two on it: the way there and back)", ge=0)
    region_model: str = option("evidence", "the region model the map comes from: " + ", ".join(
        f"{k} ({v.doc})" for k, v in REGION_MODELS.items()) + "; bands maps as the band posterior thresholded "
        "for the best expected F1, the others by their F1-optimal mask", choices=region_model_names())
    evidence_every: int = option(20, "the evidence map's evidence (a cross-validated score) is re-computed "
                                 "every this many readings, and on all of them from the last planned probe on",
                                 ge=1)
    open_weight: float = option(1.0, "while pinning, weight of what the region model leaves open (its P's "
                                "entropy squared) against the edge-pinning values (scaled to [0, 1]), blended by "
                                "the map's weight on the models other than the band model (0: edge pinning only)",
                                ge=0)
    open_from: float = option(0.5, "the blend of open_weight counts the map's weight on the models other than "
                              "the band model only above this share, rescaled to [0, 1] (0: all of it)", ge=0, lt=1)
    open_spread_mm: float = option(5.0, "what is open is damped near every probe by 1 - exp(-d² / 2 s²), s this "
                                   "(mm; 0: only near the probes made since the last fit)", ge=0, le=1000)
    open_every: int = option(4, "what the region model leaves open is re-computed every this many readings "
                             "(damped near the probes made since)", ge=1)
    explore_any_angle: bool = option(True, "after the tour, explore for bands at any angle once the map, "
                                     "weighing the band model most, holds an elongated region tilted beyond "
                                     "max_angle_deg (the readings say the family's angles are too narrow here)")
    tour_yield: float = option(2.0, "when the tour needs more probes than exploration may use, leave it for a "
                               "point worth this many times the next tour point's rate (0: never)", ge=0)

    @property
    def family(self) -> BandFamily:
        """The band family the options describe (the rings' count)."""
        return BandFamily.symmetric(self.max_angle_deg, length_mm=(self.min_length_mm, self.max_length_mm),
                                    width_mm=(self.min_width_mm, self.max_width_mm), count=RING_FAMILY.count)

    @property
    def min_band_mm(self) -> tuple[float, float]:
        return (self.min_length_mm, self.min_width_mm)

    @property
    def max_band_mm(self) -> tuple[float, float]:
        return (self.max_length_mm, self.max_width_mm)


def _vouched(s: StepState) -> StepState:
    """``s`` without the in-between readings the planner's screen does not vouch for
    (:attr:`~rasec_opt.acquisition.StepState.doubtful`), unless an edge explains one: it lies
    between a soft and a hard reading and at the classes' midpoint, the value a probe centred
    on an edge gives (:meth:`~rasec_opt.screen.Screen.at_an_edge`,
    :meth:`~rasec_opt.screen.Screen.off_midpoint`). The band model takes an in-between
    reading for a point its band's boundary passes through, so a wrong one would move a side;
    left out, the side lies between the readings around it."""
    d = getattr(s, "doubtful", None)
    if d is None or not np.any(d):
        return s
    X, y, h = s.gp.X, s.gp.y, s.level
    drop = np.asarray(d, dtype=bool) & between_readings(y, h)
    sc = Screen()
    for i in np.flatnonzero(drop):
        if sc.at_an_edge(s.gp, X[i], h) and not sc.off_midpoint(float(y[i]), y, h):
            drop[i] = False
    return restrict_state(s, ~drop) if drop.any() else s


@register("route")
class Route(Solver):
    """Band-hypothesis exploration and edge pinning, routed under limits and budgets."""

    grid_cost = GridCost(bytes_per_point=1000, us_per_point=90)  # per grid point (rasec_opt.bounds)

    @classmethod
    def grid_cost_for(cls, workspace: Any, limits: Any, options: dict[str, Any]) -> GridCost:
        """Route's work per point grows with the grid (a step on 10,201 points: 0.6 s, on 40,401:
        7.5 s, measured): ``us_per_point`` × (N / 10,201)^0.9 beyond 10,201 points."""
        n = len(workspace.grid)
        return GridCost(cls.grid_cost.bytes_per_point, cls.grid_cost.us_per_point * max(1.0, n / 10_201) ** 0.9)

    constrained = True
    Options = RouteOptions

    def __init__(self, **options):
        super().__init__(**options)
        self.min_band_mm, self.max_band_mm = self.opts.min_band_mm, self.opts.max_band_mm
        # lattice's pinning values (its lattice empty: route explores by itself) over this route's model
        self._pin = Lattice(angle_prior_deg=self.max_angle_deg, merge_mm=self.merge_mm, pin_weight=self.pin_weight)
        self._pin._lat = np.zeros((0, 2))
        self._horizon = DEFAULT_PROBES
        self._hold(error_rate=0.0)
        self._clear()

    def _clear(self) -> None:
        self._hyp: Hypotheses | None = None
        self._wide: Hypotheses | None = None
        self._tour: np.ndarray | None = None
        self._ptr = 0
        self._tight = False
        self._budget0: tuple[float, float] | None = None
        self._virtual: tuple[float, float] | None = None
        self._used = [0.0, 0.0]
        self._last: tuple[np.ndarray, float] | None = None
        self._hold(self.model.prior.error_rate)

    def reset(self, context, rng) -> None:
        self._clear()
        self._horizon = int(getattr(context, "n_probes", None) or DEFAULT_PROBES)
        # by default a reading may be wrong only where the problem says the sensor's contacts can
        # fail: on clean readings the exact map is better (the band model adds the noise's wrong-side share)
        faulty = context.contacts_can_fail
        err = self.reading_error if self.reading_error is not None else DEFAULT_READING_ERROR * faulty
        self._hold(err)

    def _hold(self, error_rate: float) -> None:
        """A fresh band model (shared with the pinning values) and the map built on it."""
        self.model = self._pin.model = self._band_model(error_rate)
        self.map = RouteMap(self.region_model, self.model, self.evidence_every, self._horizon)

    def _band_model(self, error_rate: float) -> BandModel:
        """The band model this route holds (its family and settings from the options)."""
        p = self._pin
        return BandModel(self.opts.family,
                         BoxSettings(p.angle_step_deg, p.tau_mm, p.open_mm, p.cap_mm, p.area_weight, self.min_soft,
                                     self.merge_mm, p.split),
                         complete=self.complete, prior_angle=self.prior_angle, near_level=self.near_level,
                         posterior=self.posterior_map and self.complete,
                         prior=BandPrior(error_rate=error_rate, band_rate=self.expected_bands),
                         doubt_edges=self.doubt_edges, cache_by_readings=True, name="route bands")

    # ----------------------------------------------------------- propose
    def propose(self, s: StepState) -> Proposal:
        t0 = time.perf_counter()
        tl, rl = max(0.0, s.travel_left_mm), max(0.0, s.rotation_left_deg)
        if self._budget0 is None:
            self._budget0 = (tl, rl)
        if self._last is not None:
            self._used[0] += float(np.hypot(*(s.prev_mm - self._last[0])))
            self._used[1] += float(rotation_deg(np.array([s.prev_base_deg]), self._last[1])[0])
        self._last = (np.asarray(s.prev_mm, float).copy(), float(s.prev_base_deg))
        Ml, Nl = s.step_limit_mm, s.rotation_limit_deg
        d, r = s.distance_mm, s.rotation_deg
        feas = (d <= Ml) & (r <= Nl)
        left = max(1, self._horizon - s.t)
        phase, value, forced = self._values(s, tl, rl, left)
        value = np.where(s.probed, 0.0, value)
        steps = np.maximum(np.maximum(move_steps(d, s.max_step_mm), move_steps(r, s.max_base_rotation_deg)), 1.0)
        cost = steps + budget_cost(d, tl / left, self.w_travel) + budget_cost(r, rl / left, self.w_rotation)
        rate = np.where((d <= tl) & (r <= rl) & (value > 0), value / cost, -np.inf)
        ms = lambda: 1e3 * (time.perf_counter() - t0)
        if not feas.any() or (forced is None and not np.isfinite(rate).any()):
            return fresh_or_stay(s, lambda at: value[at] + s.sigma[at] * 1e-9, time_ms=ms(), phase=phase)
        target = int(np.argmax(rate))
        if forced is not None and not (self._tight and self.tour_yield > 0
                                       and rate[target] > self.tour_yield * max(rate[forced], 0.0)):
            target = forced
        i = self._step_toward(s, target, feas, value)
        if i is None:
            return fresh_or_stay(s, lambda at: value[at] + s.sigma[at] * 1e-9, time_ms=ms(), phase=phase)
        return Proposal(point_mm=s.grid[i].copy(), index=i,
                        objective=float(rate[target]) if np.isfinite(rate[target]) else 0.0,
                        feasible=bool(feas[i]),
                        diagnostics={"time_ms": ms(), "phase": phase,
                                     "target_mm": [float(a) for a in s.grid[target]]})

    def _values(self, s: StepState, tl: float, rl: float, left: int) -> tuple[str, np.ndarray, int | None]:
        """The phase, the value of every grid point, and the tour point to head for (or None)."""
        share = self._share_left(tl, rl, left)
        fits = None
        probed_mm = s.gp.X
        s = _vouched(s)
        if len(s.gp.X) and (s.gp.y >= s.level).any():
            _, fits = self._pin._estimate(s)
        if share > 0.5 * self.pin_share:
            if self._hyp is None:
                self._hyp = Hypotheses(s.grid, s.shape, s.spacing_mm, self.min_band_mm, self.max_angle_deg)
            self._hyp.update(probed_mm)
            sds = [box_sd(s.grid, f[0], f[1]) for f in (fits or ()) if f is not None]
            hyp = self._exploring(s, probed_mm)
            op = hyp.open_now(sds, self.gap_mm)
            ext = open_sides(s, fits, self.ext_mm, self.max_band_mm, self.min_band_mm) if fits else None
            # open hypotheses may hide a whole band: explore them down to half of pin_share;
            # open sides of found bands only down to pin_share
            if op.any():
                gain = hyp.gain(op) / hyp.reference_gain
                if self._tour is None:
                    self._tour = self._plan_tour(s, tl, rl)
                while self._ptr < len(self._tour) and gain[self._tour[self._ptr]] <= 0:
                    self._ptr += 1
                if ext is not None:
                    gain = gain + self.ext_weight * np.minimum(ext, 1.0)
                if self._ptr < len(self._tour):
                    return "tour", gain, int(self._tour[self._ptr])
                return "explore", gain, None
            if ext is not None and ext.any() and share > self.pin_share:
                return "extend", ext, None
        value, _ = self._pin.values(s)
        if self.open_weight > 0:
            value = self.map.pin_values(s, value, self.open_weight, self.open_every, (self.open_from,
                                                                                         self.open_spread_mm))
        return "pin", value, None

    def _exploring(self, s: StepState, probed_mm: np.ndarray) -> Hypotheses:
        """The band hypotheses explored now: the family's; after the tour, once the map holds a
        band beyond the family's angles (:meth:`.route_region.RouteMap.steep_band`), every smallest
        band at any angle (``explore_any_angle``)."""
        if (self._wide is None and self.explore_any_angle and self._tour is not None
                and self._ptr >= len(self._tour) and self.map.steep_band(s, self.max_angle_deg)):
            self._wide = Hypotheses(s.grid, s.shape, s.spacing_mm, self.min_band_mm, 90.0)
        if self._wide is None:
            return self._hyp
        self._wide.update(probed_mm)
        return self._wide

    def _share_left(self, tl: float, rl: float, left: int) -> float:
        """The smallest share left of the probes and of each budget (1 at the start).

        Without a budget, its share is of a virtual one: what the exploration tour needs over
        ``tour_share`` (the share of a real budget a tour may fill), so that more freedom does
        not stretch exploration to the probes alone and leave fewer probes to pin the edges."""
        T0, R0 = self._budget0
        share = left / self._horizon
        if math.isfinite(T0) and T0 > 0:
            share = min(share, tl / T0)
        elif self._virtual is not None and self._virtual[0] > 0:
            share = min(share, 1.0 - self._used[0] / self._virtual[0])
        if math.isfinite(R0) and R0 > 0:
            share = min(share, rl / R0)
        elif self._virtual is not None and self._virtual[1] > 0:
            share = min(share, 1.0 - self._used[1] / self._virtual[1])
        return share

    def _plan_tour(self, s: StepState, tl: float, rl: float) -> np.ndarray:
        """The exploration tour from here (:func:`.route_design.best_tour`)."""
        T = self._horizon
        w_d = self.w_travel * T / tl if math.isfinite(tl) and tl > 0 else 0.0
        w_r = self.w_rotation * T / rl if math.isfinite(rl) and rl > 0 else 0.0
        start = nearest_grid_index(s.prev_mm, s.grid[0], s.spacing_mm, s.shape)
        X0 = s.gp.X

        def closed_after(order: np.ndarray) -> Hypotheses:
            H = Hypotheses(s.grid, s.shape, s.spacing_mm, self.min_band_mm, self.max_angle_deg)
            H.update(np.vstack([X0, s.grid[order]]) if len(X0) else s.grid[order])
            return H

        def residual(order: np.ndarray) -> float:
            """``residual_weight`` probes for each extra probe a greedy cover needs after the tour
            (counted up to ``residual_probes``)."""
            H = closed_after(order)
            pts = list(X0) + list(s.grid[order])
            extra = 0
            while H.open.any() and extra < self.residual_probes:
                pts.append(s.grid[int(np.argmax(H.gain(H.open)))])
                H.update(np.array(pts))
                extra += 1
            return self.residual_weight * extra

        left = max(1, T - s.t)
        out = best_tour(TourGrid(s.grid, s.shape, s.spacing_mm, s.grid_base_deg), start,
                        TourCost(s.max_step_mm, s.max_base_rotation_deg, w_d, w_r), self.opts.family,
                        covers=lambda order: not closed_after(order).open.any(), residual=residual,
                        fill=TourFill(self.tour_share * left, self.tour_share * tl, self.tour_share * rl))
        if not out:
            return np.zeros(0, int)
        if self._virtual is None:
            path = np.vstack([s.prev_mm, s.grid[out[1]]])
            base = np.concatenate([[s.prev_base_deg], s.grid_base_deg[out[1]]])
            need_mm = float(np.hypot(*np.diff(path, axis=0).T).sum())
            need_deg = float(rotation_deg(base[1:], base[:-1]).sum())
            self._virtual = (self._used[0] + need_mm / self.tour_share, self._used[1] + need_deg / self.tour_share)
        self._tight = out[2] > (1.0 - 0.5 * self.pin_share) * left
        return out[1]

    def _step_toward(self, s: StepState, target: int, feas: np.ndarray, value: np.ndarray) -> int | None:
        """The feasible unprobed grid point leaving the fewest steps to ``target``; then the most
        valuable (None: every feasible point repeats a probe)."""
        F = unprobed(s, np.flatnonzero(feas))
        if not len(F):
            return None
        if target in F:
            return target
        g = s.grid[target]
        dd = np.hypot(s.grid[F, 0] - g[0], s.grid[F, 1] - g[1])
        rr = rotation_deg(s.grid_base_deg[F], s.grid_base_deg[target])
        rest = np.maximum(move_steps(dd, s.max_step_mm), move_steps(rr, s.max_base_rotation_deg))
        best = rest == rest.min()
        cand, dc = F[best], dd[best]
        # the most valuable intermediate probe, then the one nearest the target, then the lowest index
        o = np.lexsort((cand, dc, -value[cand]))
        return int(cand[o[0]])

    def estimate(self, s: StepState) -> np.ndarray | None:
        s = _vouched(s)
        if self.region_model != "bands":
            region = self.map.mask(s)
        elif not self.model.posterior:
            return self._pin.estimate(s)
        else:
            region = self.model.region(s)
        return np.where(region, np.maximum(s.mu, s.level), np.minimum(s.mu, s.level - 1e-6))

