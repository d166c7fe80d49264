"""``lattice``: a fixed staggered exploration lattice, then edge pinning of ``bands``' boxes.

(Docstring evidence is filled in below the idea once measured.)
"""

from __future__ import annotations

import math

import numpy as np

from ..acquisition import StepState
from ..kernels import _sqdist
from .bands import Bands, _box_sd, band_estimate
from .base import register
from .scoring import _check_nonneg

__all__ = ["Lattice", "staggered_lattice"]


def staggered_lattice(half_mm: tuple[float, float] = (25.0, 25.0), dx_mm: float = 15.0, dy_mm: float = 6.0,
                      ox_mm: float = 7.5, oy_mm: float = 3.0, spacing_mm: float = 1.0) -> np.ndarray:
    """Points (k x 2, mm, on the grid) of a staggered lattice: rows ``dy_mm`` apart, points
    ``dx_mm`` apart along a row, odd rows shifted by ``dx_mm / 2``; first row/column at
    ``-half + oy_mm`` / ``-half + ox_mm``."""
    hx, hy = half_mm
    pts = set()
    for k, yy in enumerate(np.arange(-hy + oy_mm, hy + 1e-9, dy_mm)):
        off = 0.5 * dx_mm * (k % 2)
        for xx in np.arange(-hx + ox_mm + off - dx_mm, hx + 1e-9, dx_mm):
            if -hx <= xx <= hx:
                pts.add((spacing_mm * round(xx / spacing_mm), spacing_mm * round(yy / spacing_mm)))
    P = np.array(sorted(pts), dtype=float).reshape(-1, 2)
    return P[(np.abs(P[:, 0]) <= hx) & (np.abs(P[:, 1]) <= hy)]


@register("lattice")
class Lattice(Bands):
    """Staggered-lattice exploration, then ``bands``' edge pinning (module docstring)."""

    def __init__(self, dx_mm: float = 15.0, dy_mm: float = 6.0, ox_mm: float = 7.5, oy_mm: float = 3.0,
                 skip_inside_mm: float = 2.0, cover_mm: float = 2.5, split_width_mm: float = 13.0,
                 split_mm: float = 3.0,
                 along_weight: float = 0.5, w_explore: float = 0.7, done_mm: float = 1.5,
                 K_d: float = 0.0, K_beta: float = 0.0, explore_mm: float = 100.0, y_scale: float = 2.0,
                 pin_weight: float = 2.0, band_mm: float = 0.75, angle_step_deg: float = 0.5,
                 tau_mm: float = 0.3, open_mm: float = 1.0, cap_mm: float = 1.0, area_weight: float = 0.05):
        super().__init__(along_weight, w_explore, done_mm, 0, K_d, K_beta, angle_step_deg, tau_mm, open_mm,
                         explore_mm, y_scale, cap_mm, area_weight, pin_weight, band_mm)
        self.dx_mm = float(dx_mm)
        self.dy_mm = float(dy_mm)
        if not (self.dx_mm > 0 and self.dy_mm > 0):
            raise ValueError(f"dx_mm, dy_mm: expected numbers > 0, got {dx_mm}, {dy_mm}")
        self.ox_mm = float(ox_mm)
        self.oy_mm = float(oy_mm)
        self.skip_inside_mm = _check_nonneg("skip_inside_mm", skip_inside_mm)
        self.cover_mm = _check_nonneg("cover_mm", cover_mm)
        self.split_width_mm = _check_nonneg("split_width_mm", split_width_mm)
        self.split_mm = _check_nonneg("split_mm", split_mm)
        self._lat: np.ndarray | None = None

    def options(self):
        o = super().options()
        o.pop("ras_probes", None)
        o.update(dx_mm=self.dx_mm, dy_mm=self.dy_mm, ox_mm=self.ox_mm, oy_mm=self.oy_mm,
                 skip_inside_mm=self.skip_inside_mm, cover_mm=self.cover_mm,
                 split_width_mm=self.split_width_mm, split_mm=self.split_mm)
        return o

    def reset(self, problem, rng) -> None:
        self._lat = None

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
            keep = np.sqrt(_sqdist(P, X).min(axis=1)) > self.cover_mm
        else:
            keep = np.ones(len(P), dtype=bool)
        if fits:
            for f in fits:
                if f is not None and keep.any():
                    keep &= _box_sd(P, f[0], f[1]) > -self.skip_inside_mm
        return P[keep]

    def values(self, s: StepState) -> tuple[np.ndarray, np.ndarray]:
        X = s.gp.X
        N = len(s.grid)
        fits = None
        if len(X) and (s.gp.y >= s.level).any():
            _, fits = band_estimate(s, self.angle_step_deg, self.tau_mm, self.open_mm, 2, self.cap_mm,
                                    self.area_weight)
        R = self.remaining(s, fits)
        if len(R):
            # go to (towards, under hard limits) the nearest remaining lattice point
            d = np.sqrt(_sqdist(s.grid, R).min(axis=1))
            value = 1e3 - d - 1e-3 * s.distance_mm
            return value, np.zeros(N, dtype=int)
        value, kind = super().values(s)
        if fits and self.split_width_mm > 0 and len(X):
            dn = np.sqrt(_sqdist(s.grid, X).min(axis=1))
            for f in fits:
                if f is None:
                    continue
                u0, u1, v0, v1 = f[1]
                if min(u1 - u0, v1 - v0) > self.split_width_mm:
                    inside = _box_sd(s.grid, f[0], f[1]) < 0
                    sp = np.where(inside & (dn > self.split_mm), 10.0 * dn, 0.0)
                    kind = np.where(sp > value, 1, kind)
                    value = np.maximum(value, sp)
        return value, kind
