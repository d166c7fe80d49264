"""``bands``: a rotated-rectangle estimator of the soft bands, with edge-pinning probes.

Why: the planner's map is {μ ≥ h} of a GP with an isotropic kernel;
a hard probe ~1 mm outside an edge pulls μ below h several mm inside, so
pinning edges point by point never yields a straight estimated edge. Ring
edges are long and straight (the paper's own prior: an incision region is a
30 x 10 mm rectangle), so this solver holds the band model's estimator:
one rotated rectangle per cluster of soft probes, as
:mod:`rasec_opt.regions.band_fit` describes (clusters, max-margin orientation,
edges half-way to the nearest constraint, repair and fallback).

Acquisition (inherited from :class:`~rasec_opt.solvers.edge.Edge`):
exploration of the largest empty circle against bisection of straddling
soft/hard Gabriel pairs, until pairs are ``done_mm`` apart; energy penalties
K_d, K_β; hard limits (M, N, the budgets' remainder) via ``feasible_window``
(``constrained``, as ``edge``).

Exploration comes first: while an empty *ellipse* (y distances scaled by
``y_scale``; bands run roughly along x) has a semi-axis above ``explore_mm``,
its centre is probed. Then probes go to points on the fitted box edges (within
``band_mm``) whose nearest probe is farthest (``pin_weight`` x that distance,
while > ``done_mm``), against the inherited straddling-pair bisection.

Only the StepState is read — never the phantom. Deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..acquisition import StepState
from ..band_family import BandFamily
from ..bounds import GridCost
from ..numerics import sqdist
from ..regions.band_model import BandModel, BoxSettings
from ..regions.boxes import box_sd
from .base import register
from .edge import Edge, EdgeOptions
from .kit import option

__all__ = ["Bands", "BandsOptions", "box_map", "box_settings", "ellipse_gap_mm", "pin_values"]


@dataclass(frozen=True)
class BandsOptions(EdgeOptions):
    angle_step_deg: float = option(0.5, "step of the box-angle search (deg)", ge=0.01, le=10)
    tau_mm: float = option(0.3, "temperature of the soft-min box margin (mm)", gt=0)
    open_mm: float = option(1.0, "a side with no probe beyond it lies this far past the outermost soft probe (mm)", ge=0)
    explore_mm: float = option(13.0, "explore while an empty ellipse has a semi-axis above this (mm)", ge=0)
    y_scale: float = option(2.0, "scale of y distances in the exploration ellipse (bands run along x)", gt=0)
    cap_mm: float = option(1.0, "margin cap of the soft-min box score (mm)", ge=0)
    area_weight: float = option(0.05, "preference for compact boxes (breaks plateaus of the margin)", ge=0)
    pin_weight: float = option(2.0, "weight of a box-edge point's distance to its nearest probe", ge=0)
    band_mm: float = option(0.75, "points within this of a fitted box edge are pinning candidates (mm)", ge=0)


@register("bands")
class Bands(Edge):
    """Edge-pinning acquisition with a rotated-rectangle estimator.

    How: the module docstring."""

    grid_cost = GridCost(bytes_per_point=100, us_per_point=11)  # per grid point (rasec_opt.bounds)

    Options = BandsOptions

    def values(self, s: StepState) -> tuple[np.ndarray, np.ndarray]:
        """Edge's values, with exploration first while an empty circle exceeds ``explore_mm``."""
        value, kind = super().values(s)
        if len(s.gp.X) == 0:
            return value, kind
        d = self.ellipse_gap_mm(s)
        big = d > self.explore_mm
        if big.any():
            value = np.where(big, 1e3 + d, 0.0)
            kind = np.zeros_like(kind)
            return value, kind
        if self.pin_weight > 0:
            _, fits = self.model.fit_boxes_now(s)
            value, kind = self.pin_values(s, fits, value, kind)
        return value, kind

    def ellipse_gap_mm(self, s: StepState) -> np.ndarray:
        """:func:`ellipse_gap_mm` with this solver's ``y_scale``."""
        return ellipse_gap_mm(s, self.y_scale)

    def pin_values(self, s: StepState, fits: list, value: np.ndarray, kind: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """:func:`pin_values` with this solver's ``pin_weight``, ``band_mm`` and ``done_mm``."""
        return pin_values(s, fits, (value, kind), self.pin_weight, self.band_mm, self.done_mm)

    @property
    def model(self) -> BandModel:
        """The band model this solver holds: boxes at any angle, no merging or splitting."""
        m = self.__dict__.get("_model")
        if m is None:
            m = self.__dict__["_model"] = BandModel(BandFamily(), self._box_settings(merge_mm=0.0, split=False))
        return m

    @model.setter
    def model(self, m: BandModel) -> None:
        self.__dict__["_model"] = m

    def _box_settings(self, merge_mm: float, split: bool) -> BoxSettings:
        return box_settings(self, merge_mm, split)

    def _estimate(self, s: StepState):
        """The region model: (region (N,), fitted boxes)."""
        return self.model.fit_boxes_now(s)

    def estimate(self, s: StepState) -> np.ndarray | None:
        return box_map(self._estimate, s)


def ellipse_gap_mm(s: StepState, y_scale: float) -> np.ndarray:
    """Distance (mm) from every grid point to the nearest probe, y distances scaled by ``y_scale``."""
    sc = np.array([1.0, y_scale])
    return np.sqrt(sqdist(s.grid * sc, s.gp.X * sc).min(axis=1))


def pin_values(s: StepState, fits: list, values: tuple[np.ndarray, np.ndarray], pin_weight: float, band_mm: float,
               done_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (value, kind) raised at points within ``band_mm`` of a fitted box edge, by
    ``pin_weight`` x their distance to the nearest probe (while it exceeds ``done_mm``)."""
    value, kind = values
    X, N = s.gp.X, len(s.grid)
    soft = s.gp.y >= s.level
    ds = np.sqrt(sqdist(s.grid, X[soft]).min(axis=1)) if soft.any() else np.full(N, 50.0)
    dh = np.sqrt(sqdist(s.grid, X[~soft]).min(axis=1)) if (~soft).any() else np.full(N, 50.0)
    loc = np.minimum(ds, dh)
    for f in fits:
        if f is None:
            continue
        edge = np.abs(box_sd(s.grid, f[0], f[1])) <= band_mm
        pin = np.where(edge & (loc > done_mm), pin_weight * loc, 0.0)
        kind = np.where(pin > value, 1, kind)
        value = np.maximum(value, pin)
    return value, kind


def box_settings(opts, merge_mm: float, split: bool) -> BoxSettings:
    """The box fit's settings from a solver's band options (``angle_step_deg``, ``tau_mm``, ...)."""
    return BoxSettings(opts.angle_step_deg, opts.tau_mm, opts.open_mm, opts.cap_mm, opts.area_weight, 2,
                       merge_mm, split)


def box_map(fit, s: StepState) -> np.ndarray | None:
    """The solver's map from a box model ``fit(s) -> (region, fits)``: μ pushed to at least the
    level inside the region and below it outside (None when the fit is degenerate: the GP mean
    is the fallback)."""
    try:
        region, _ = fit(s)
    except (ValueError, np.linalg.LinAlgError):
        return None
    h = s.level
    return np.where(region, np.maximum(s.mu, h), np.minimum(s.mu, h - 1e-6))
