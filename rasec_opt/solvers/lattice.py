"""``lattice``: a fixed staggered exploration lattice, then edge pinning of rotated boxes.

Why: ``bands``' estimator (one max-margin rotated rectangle per
cluster of soft probes) is good, but its greedy farthest-point exploration
spends ~34 of 60 probes and still leaves bands unfound or merged. The random
family (and the paper's rings) are bands >= 20 mm long, >= 6 mm wide, rotated
<= ±20°, so a *fixed* lattice finds every one: rows 6 mm apart (y), points
15 mm apart along a row (x), odd rows shifted 7.5 mm — 24 grid points
(:func:`staggered_lattice`). A band's vertical chord is >= 6/cos 20° = 6.4 mm
over a stretch >= 20 cos 20° − 12 sin 20° = 14.7 mm of x, and checked on
20 000 sampled bands: the 24-point lattice misses 0.06 % (every band of
layouts 1000..1099 is hit; a test). The lattice is probed first, nearest
point first; a lattice point is skipped when a probe lies within
``cover_mm`` or it lies ``skip_inside_mm`` inside a fitted box (already
explained). The remaining ~36-40 probes pin edges, as in ``bands``:
straddling soft/hard Gabriel pairs bisected (``edge``), points on the fitted
box edges far from every probe (``pin_weight``), and the interior of a box
wider than ``split_width_mm`` in both directions (two merged bands).

Estimator (:func:`lattice_estimate`): ``bands``' rotated boxes with two priors
of the problem family (``max_angle_deg`` and ``merge_mm`` of
:func:`~rasec_opt.regions.band_fit.band_estimate`): the box angle is searched only
within ±``angle_prior_deg`` (mod 90°), and clusters — components of {μ ≥ h},
which fragment along a pinned edge — are merged when their soft probes are
within ``merge_mm`` and their union still fits one box no probe falls in, of
at most 35 x 12 mm (+2 mm). Splitting (``split``) repairs the opposite
failure — the GP mean joins two or three bands across gaps that hard lattice
probes already show, no box fits, and the cluster fell back to its μ-blob, so
no box edges were pinned at all (three rings, seed 1: 7 probes bisected
soft-soft interiors). :func:`split_cluster` cuts such a cluster along the
widest gap of its soft probes' projections (angles within the prior, both
axes) that leaves the fewest hard probes inside the halves' boxes,
recursively; the split is kept when every part fits a box.

Acquisition (``inside_mm``): a straddling soft/hard pair whose
midpoint lies more than ``inside_mm`` inside a fitted box is not bisected —
the box model already places that side between the box's outermost soft probe
and the hard end, so a probe there only confirms the interior (these pairs
were the lattice rows' long vertical soft-hard pairs, 12 mm apart).

Energy: K_d, K_β in the penalty form (as ``edge``); in the lattice phase only
lattice points have value (1, nearest first), so K < 1 orders the tour
without pulling probes off the lattice. Hard limits: only ``feasible_window``
points — within M, N and what is left of the episode budgets — are candidates
(``constrained``, as ``edge``), and under finite M or N the lattice phase steps
towards the nearest remaining lattice point.

Wary (``wary``; on where the problem says contacts can fail, ``outliers =
"reprobe"``): a wrong reading inside the readings' range would make a false
soft cluster or stop a band's box. The box model then uses only the readings
:func:`~rasec_opt.regions.band_trust.trusted_readings` finds consistent with
the band family; in-between readings on a straight box side are edge points
the side goes through, and the acquisition checks them from the box's side.

A step's trusted readings and box fits are computed once: the acquisition
(:meth:`Lattice.values`) and the map (:meth:`Lattice.estimate`) of the same
readings share them, keyed by the bytes of the readings, the level, the GP mean
and the grid (so a GP re-fit in place — the outlier screen leaving a reading
out or putting it back — is a new key).

Only the StepState is read — never the phantom. Deterministic.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from ..acquisition import StepState, normalize
from ..band_family import RING_FAMILY, BandFamily
from ..bounds import GridCost
from ..numerics import sqdist
from ..regions.band_model import BandModel
from ..regions.band_trust import restrict, trusted_readings
from ..regions.base import ProbeSet
from ..regions.boxes import box_sd
from .bands import BandsOptions, box_map, box_settings, ellipse_gap_mm, pin_values
from .base import register
from .edge import Edge
from .kit import option

__all__ = ["Lattice", "LatticeOptions", "restrict_state", "staggered_lattice"]


def restrict_state(s: StepState, keep: np.ndarray, y: np.ndarray | None = None) -> StepState:
    """A shallow copy of the StepState whose readings are only ``keep`` (values ``y`` instead,
    when given), for an acquisition that must not see the others. Its ``gp`` is then the
    typed :class:`~rasec_opt.regions.base.ProbeSet` of those readings (the GP posterior
    fields ``mu``, ``sigma`` are unchanged; ``s`` is not changed)."""
    out = copy.copy(s)
    keep = np.asarray(keep, dtype=bool)
    out.gp = ProbeSet(s.gp.X[keep], s.gp.y[keep] if y is None else np.asarray(y, dtype=float))
    d = getattr(s, "doubtful", None)
    out.doubtful = None if d is None else np.asarray(d, dtype=bool)[keep]
    return out


def _state_key(s: StepState) -> tuple:
    """The data a box fit and the trusted readings of ``s`` are a function of, as bytes: the
    readings (and edge points), the level, the GP mean, the grid and its shape and spacing."""
    def b(a):
        a = np.asarray(a)
        return a.dtype.str, a.shape, a.tobytes()

    e = getattr(s.gp, "edge_mm", None)
    d = getattr(s, "doubtful", None)
    return (b(s.gp.X), b(s.gp.y), None if e is None else b(e), None if d is None else b(d), b(np.float64(s.level)),
            b(s.mu), b(s.grid), s.shape, b(np.float64(s.spacing_mm)))


class _Memo:
    """The last ``size`` results of a deterministic function of a step's data, by an exact key
    (a step's acquisition and map ask for the same ones)."""

    def __init__(self, size: int = 4):
        self.size = size
        self.items: list[tuple[tuple, object]] = []

    def get(self, key: tuple, compute):
        for k, v in self.items:
            if k == key:
                return v
        v = compute()    # an exception is raised, nothing kept
        self.items = [(key, v)] + self.items[: self.size - 1]
        return v


def _steps(start: float, stop: float, step: float) -> np.ndarray:
    """``start``, ``start + step``, ... up to ``stop`` (mm); none when ``start`` lies beyond it."""
    return np.arange(start, stop + 1e-9, step) if start <= stop + 1e-9 else np.zeros(0)


def staggered_lattice(half_mm: tuple[float, float] = (25.0, 25.0), dx_mm: float = 15.0, dy_mm: float = 6.0,
                      ox_mm: float = 7.5, oy_mm: float = 3.0, spacing_mm: float = 1.0) -> np.ndarray:
    """Points (k x 2, mm, on the grid) of a staggered lattice: rows ``dy_mm`` apart, points
    ``dx_mm`` apart along a row, odd rows shifted by ``dx_mm / 2``; first row/column at
    ``-half + oy_mm`` / ``-half + ox_mm`` (none past the far edge). A step below ``spacing_mm``
    is taken as ``spacing_mm``."""
    hx, hy = half_mm
    # points snap to the grid, so a step below its spacing adds nothing but work (0.01 mm ran for minutes)
    dx_mm, dy_mm = max(dx_mm, spacing_mm), max(dy_mm, spacing_mm)
    pts = set()
    for k, yy in enumerate(_steps(-hy + oy_mm, hy, dy_mm)):
        off = 0.5 * dx_mm * (k % 2)
        for xx in _steps(-hx + ox_mm + off, hx, dx_mm):
            if -hx <= xx <= hx:
                pts.add((spacing_mm * round(xx / spacing_mm), spacing_mm * round(yy / spacing_mm)))
    P = np.array(sorted(pts), dtype=float).reshape(-1, 2)
    return P[(np.abs(P[:, 0]) <= hx) & (np.abs(P[:, 1]) <= hy)]


@dataclass(frozen=True)
class LatticeOptions(BandsOptions):
    w_explore: float = option(0.3, "weight of the empty-circle radius (mm) against a pair's uncertainty (mm)", ge=0)
    explore_mm: float = option(100.0, "bands' ellipse exploration threshold (mm; >= 50: off, the lattice explores)",
                               ge=0)
    dx_mm: float = option(15.0, "lattice: spacing of the points along a row (mm)", gt=0)
    dy_mm: float = option(6.0, "lattice: spacing of the rows (mm)", gt=0)
    ox_mm: float = option(7.5, "lattice: first column, from the left edge (mm)", ge=0)
    oy_mm: float = option(3.0, "lattice: first row, from the bottom edge (mm)", ge=0)
    skip_inside_mm: float = option(2.0, "skip a lattice point this deep inside a fitted box (mm)", ge=0)
    cover_mm: float = option(3.5, "skip a lattice point with a probe this close (mm)", ge=0)
    split_width_mm: float = option(13.0, "probe the interior of a box wider than this both ways (mm; 0: off)", ge=0)
    split_mm: float = option(3.0, "... at interior points this far from every probe (mm)", ge=0)
    angle_prior_deg: float = option(RING_FAMILY.max_angle_deg, "box angles searched within ± this (mod 90°) (deg)", ge=0, le=90)
    merge_mm: float = option(6.0, "merge clusters whose soft probes are this close, if one box fits (mm)", ge=0)
    split: bool = option(True, "split a cluster no box fits along the widest gap of its soft probes")
    inside_mm: float = option(1.0, "no bisection of a pair whose midpoint is this deep inside a box (mm; >= 50: off)",
                              ge=0)
    wary: bool | None = option(None, "a reading may be wrong: the box model uses only readings consistent with the "
                               "band family (None: where the problem says contacts can fail, outliers = 'reprobe')")


@register("lattice")
class Lattice(Edge):
    """Staggered-lattice exploration, then ``bands``' edge pinning.

    How: the module docstring. ``edge``'s straddling-pair acquisition, ``bands``' box pinning values (functions of
    :mod:`.bands`, not its class) and a band model of its own (:attr:`model`)."""

    grid_cost = GridCost(bytes_per_point=2600, us_per_point=20)  # per grid point (rasec_opt.bounds)

    Options = LatticeOptions

    def __init__(self, **options):
        super().__init__(**options)
        self._lat: np.ndarray | None = None
        self._fits, self._trust = _Memo(), _Memo()

    def reset(self, context, rng) -> None:
        self._lat = None
        self._fits, self._trust = _Memo(), _Memo()
        self._wary = self.wary if self.wary is not None else context.contacts_can_fail

    def trusted(self, s: StepState) -> tuple[StepState, StepState]:
        """(for the acquisition, for the box fit): ``s`` without the readings the box model
        does not trust. Readings on a box's edge are edge points for the fit and read as
        just below the level for the acquisition, so the pair they form with the box's
        soft probes is bisected (it checks them) and nothing beyond them is. Unless wary,
        ``(s, s)``."""
        if not getattr(self, "_wary", False) or not len(s.gp.X):
            return s, s
        key = (_state_key(s), self._options_key())
        keep, edge, mid = self._trust.get(
            key, lambda: trusted_readings(s, self._estimate, self.model.family))
        acq = s if keep.all() and not edge.any() else restrict_state(s, keep)
        if edge.any():   # the acquisition checks an edge point from the box's side, not beyond it
            acq = restrict_state(s, keep, np.where(edge[keep], np.nextafter(s.level, -np.inf), s.gp.y[keep]))
        if mid.any():   # the fit: confident readings and edge points; a lone in-between one waits
            return acq, restrict(s, keep & ~mid, edge_mm=s.gp.X[edge])
        return acq, acq

    def _lattice(self, s: StepState) -> np.ndarray:
        lo, hi = s.grid.min(axis=0), s.grid.max(axis=0)
        c = 0.5 * (lo + hi)
        P = staggered_lattice(tuple(0.5 * (hi - lo)), self.dx_mm, self.dy_mm, self.ox_mm, self.oy_mm,
                              s.spacing_mm)
        return P + c

    def remaining(self, s: StepState, fits=None) -> np.ndarray:
        """Lattice points still to probe: no probe within ``cover_mm``, not deep inside a fitted box."""
        if self._lat is None:
            self._lat = self._lattice(s)
        P = self._lat
        X = s.gp.X
        if len(X):
            keep = np.sqrt(sqdist(P, X).min(axis=1)) > self.cover_mm
        else:
            keep = np.ones(len(P), dtype=bool)
        if fits:
            for f in fits:
                if f is not None and keep.any():
                    keep &= box_sd(P, f[0], f[1]) > -self.skip_inside_mm
        return P[keep]

    def values(self, s: StepState) -> tuple[np.ndarray, np.ndarray]:
        full, (s, sf) = s, self.trusted(s)
        X = s.gp.X
        N = len(s.grid)
        fits = None
        if len(X) and (s.gp.y >= s.level).any():
            _, fits = self._estimate(sf)
        R = self.remaining(full, fits)
        if len(R):
            # go to (towards, under hard limits) the nearest remaining lattice point
            d = np.sqrt(sqdist(s.grid, R).min(axis=1))
            if math.isfinite(s.max_step_mm) or math.isfinite(s.max_base_rotation_deg):
                # under hard limits: step towards the nearest remaining lattice point
                value = 1.0 - d / max(float(d.max()), 1e-9) + 1e-3 * (d < 0.5)
            else:
                # lattice points only (value 1, nearest first); 0 elsewhere, so K_d, K_beta < 1
                # order the tour but never pull the probe off the lattice
                value = np.where(d < 0.5, 1.0 - 1e-4 * normalize(s.distance_mm), 0.0)
            return value, np.zeros(N, dtype=int)
        value, kind = self.pair_values(s)   # straddling-pair bisection + empty-circle baseline
        if fits and self.inside_mm < 50.0:
            # a pair's midpoint deep inside a fitted box is explained by the box model (the side
            # lies between the box's outermost soft probe and the hard end): no bisection there
            deep = np.zeros(N, dtype=bool)
            for f in fits:
                if f is None:
                    continue
                deep |= box_sd(s.grid, f[0], f[1]) < -self.inside_mm
            deep &= kind == 1
            if deep.any():
                base = self.w_explore * np.sqrt(sqdist(s.grid, X).min(axis=1))
                value = np.where(deep, base, value)
                kind = np.where(deep, 0, kind)
        if self.explore_mm < 50.0:           # bands' ellipse exploration (off by default)
            d = ellipse_gap_mm(s, self.y_scale)
            if (d > self.explore_mm).any():
                return np.where(d > self.explore_mm, 1e3 + d, 0.0), np.zeros(N, dtype=int)
        if self.pin_weight > 0 and fits:     # bands' pinning of the fitted box edges
            value, kind = pin_values(s, fits, (value, kind), self.pin_weight, self.band_mm, self.done_mm)
        if fits and self.split_width_mm > 0 and len(X):
            dn = np.sqrt(sqdist(s.grid, X).min(axis=1))
            for f in fits:
                if f is None:
                    continue
                u0, u1, v0, v1 = f[1]
                if min(u1 - u0, v1 - v0) > self.split_width_mm:
                    inside = box_sd(s.grid, f[0], f[1]) < 0
                    sp = np.where(inside & (dn > self.split_mm), 10.0 * dn, 0.0)
                    kind = np.where(sp > value, 1, kind)
                    value = np.maximum(value, sp)
        return value, kind

    def estimate(self, s: StepState) -> np.ndarray | None:
        try:
            s = self.trusted(s)[1]
        except (ValueError, np.linalg.LinAlgError):  # a degenerate fit: the GP mean is the fallback
            return None
        return box_map(self._estimate, s)

    def _options_key(self) -> tuple:
        return (self.angle_step_deg, self.tau_mm, self.open_mm, self.cap_mm, self.area_weight,
                self.angle_prior_deg, self.merge_mm, self.split)

    def _estimate(self, s: StepState):
        """The box model's (region, fits) of ``s``, computed once per distinct step data."""
        if self.model.cache_by_readings:
            return self.model.fit_boxes(s)
        key = (_state_key(s), self._options_key())
        return self._fits.get(key, lambda: self.model.fit_boxes_now(s))

    @property
    def model(self) -> BandModel:
        """The band model this solver holds: the rings' sizes tilted within ±``angle_prior_deg``,
        clusters merged within ``merge_mm`` and split when ``split``."""
        m = self.__dict__.get("_model")
        if m is None:
            fam = BandFamily.symmetric(self.angle_prior_deg, length_mm=RING_FAMILY.length_mm,
                                       width_mm=RING_FAMILY.width_mm, count=RING_FAMILY.count)
            m = self.__dict__["_model"] = BandModel(fam, box_settings(self, self.merge_mm, self.split),
                                                    name="lattice bands")
        return m

    @model.setter
    def model(self, m: BandModel) -> None:
        self.__dict__["_model"] = m
        self._fits = _Memo()
