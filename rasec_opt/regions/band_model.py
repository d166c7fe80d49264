"""The band-family model: soft regions are rotated bands of a :class:`~rasec_opt.band_family.BandFamily`.

The model behind ``bands``, ``lattice`` and ``route`` (each holds one, with its
own settings): the soft probes are clustered and boxed (:mod:`.band_fit`),
optionally completed to the family's band sizes (:mod:`.band_map`), and
P(inside) is each box's exact band posterior given every probe
(:mod:`.band_posterior`). Readings at the level (edge probes) can be left
out of the fit (``near_level``), and a reading may be wrong (``error_rate``, at least the
readings' wrong-side rate under the noise the GP is told: :mod:`.band_noise`).

Without the posterior (``posterior`` false), P is the fitted boxes' 0/1 region.
Outside the family (a disc, an arc, an L) no box may fit a cluster and the
model falls back to the GP's {μ ≥ h} component there: its evidence then says
how badly it explains the readings (:func:`~.base.label_evidence`).

Reads only the readings, the level and the GP mean. Units: mm, degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ..band_family import RING_FAMILY, BandFamily
from .band_fit import BoxSettings, lattice_estimate
from .band_map import complete_fits
from .band_noise import edge_clear, reading_noise_std, wrong_side_rate
from .band_region import BandPrior, BoxReadings, edge_readings, f1_threshold, posterior_probability
from .band_trust import restrict

if TYPE_CHECKING:
    from ..acquisition import StepState
    from .base import RegionData

__all__ = ["BandModel", "BoxSettings", "without_near_level"]


@dataclass(eq=False)
class BandModel:
    """The band-family region model (module docstring), a :class:`~.base.RegionModel`.

    ``family`` the band prior; ``boxes`` the fit settings; ``complete`` completes every box
    to the family's sizes, at the max-margin angle nearest 0 when ``prior_angle``;
    ``near_level`` leaves out readings within that share of the contrast below the level;
    ``posterior`` makes P the band posterior (else the boxes' 0/1 region); ``prior`` the
    posterior's reading model (its family is ``family``); ``doubt_edges`` doubts a box whose only
    readings are edge readings (with an error rate; the probe cell is the grid spacing);
    ``cache_by_readings``: a solver holding the model may keep its boxes by the readings alone
    (:meth:`fit_boxes`; the route's), not by every input of the fit."""

    family: BandFamily = RING_FAMILY
    boxes: BoxSettings = field(default_factory=BoxSettings)
    complete: bool = False
    prior_angle: bool = False
    near_level: float = 0.0
    posterior: bool = False
    prior: BandPrior = field(default_factory=BandPrior)
    doubt_edges: bool = False
    cache_by_readings: bool = False
    name: str = "bands"
    _key: tuple | None = field(default=None, repr=False)
    _fit: tuple | None = field(default=None, repr=False)

    def fit_boxes(self, s: StepState | RegionData) -> tuple[np.ndarray, list]:
        """(region (N,), fits) of the box model on ``s`` (a StepState or RegionData), the
        readings at the level left out first; computed once per distinct readings."""
        X, y = s.gp.X, s.gp.y
        key = (X.shape, X.tobytes(), y.tobytes(), float(s.level), reading_noise_std(s))
        if key != self._key:
            self._key, self._fit = key, self.fit_boxes_now(s)
        return self._fit

    def fit_boxes_now(self, s: StepState | RegionData) -> tuple[np.ndarray, list]:
        """:meth:`fit_boxes` without the cache (the GP mean of ``s`` may have changed)."""
        s = without_near_level(s, self.near_level, reading_noise_std(s))
        X, y = s.gp.X, s.gp.y
        fit = lattice_estimate(s, self.boxes, self.family)
        if self.complete:
            fit = complete_fits(s.grid, X, y, s.level, fit[0], fit[1], self.family,
                                prior_angle_deg=self.family.max_angle_deg if self.prior_angle else None)
        return fit

    def probability(self, s: StepState | RegionData) -> np.ndarray:
        """P(inside) (N,) on ``s`` (a StepState or :class:`~.base.RegionData`)."""
        return self.probability_at(s, None)

    def probability_at(self, s: StepState | RegionData, at: np.ndarray | None) -> np.ndarray:
        """P(inside) at the grid indices ``at`` (k,) only (None: every point), as :meth:`probability`
        gives it there: what the evidence's held-out readings need, at a fraction of the cost."""
        region, fits = self.fit_boxes(s)
        if not self.posterior:
            return (region if at is None else region[at]).astype(float)
        sigma = reading_noise_std(s)
        edge = edge_readings(s.gp.y, s.level, self.near_level) & edge_clear(s.gp.y, s.level, sigma)
        r = BoxReadings(s.gp.X[~edge], s.gp.y[~edge], s.level, region, fits, s.gp.X[edge])
        rate = max(self.prior.error_rate, wrong_side_rate(s.gp.y, s.level, sigma))
        prior = replace(self.prior, family=self.family, cell_mm=s.spacing_mm if self.doubt_edges else None,
                        error_rate=rate)
        return posterior_probability(s.grid, r, prior, shape=s.shape, at=at)

    def region(self, s: StepState | RegionData) -> np.ndarray:
        """The model's map (N,): {P ≥ τ}, τ from :func:`~.band_region.f1_threshold` (the boxes' region
        without the posterior)."""
        P = self.probability(s)
        return P >= f1_threshold(P) if self.posterior else P > 0.5


def without_near_level(s, share: float, noise_std: float = 0.0):
    """``s`` without the readings at the level or within ``share`` of the soft/hard contrast below it
    (where noise ``noise_std`` still lets them be edge readings: :func:`~.band_noise.edge_clear`).

    A probe on an edge reads the level itself (the truth counts it as soft); with
    noise about half of such readings fall just below it, and as hard probes
    inside a band they stop every box from fitting. The band model leaves them
    out (they are neither soft probes nor constraints: the box sides are then
    placed between the probes on either side of the edge).
    """
    y, h = s.gp.y, s.level
    soft = y >= h
    if share <= 0 or soft.all() or not soft.any():
        return s
    near = (y <= h) & (y >= h - share * (float(np.median(y[soft])) - float(np.median(y[~soft]))))
    near &= edge_clear(y, h, noise_std)
    if not near.any():
        return s
    return restrict(s, ~near)
