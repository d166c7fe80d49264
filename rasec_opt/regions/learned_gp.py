"""A GP level set whose length scale the readings choose: a shape-agnostic region model.

Why: the planner's GP has the paper's fixed kernel, tuned for 6-12 mm wide
bands; a disc, an arc or a T is no band, but its edges are no sharper. Here an
SE kernel's length scale is chosen from ``scales_mm`` by the readings' own
marginal likelihood (type-II maximum likelihood over a few values; the signal
variance is the readings' spread about the level, the prior mean the level, so
far from every probe P → 1/2, not "outside"), and P(inside) = Φ((μ − h)/σ) of
that GP. It assumes nothing about the shape: it is the real alternative where
no band of the family explains the readings, and it says so through its
evidence (:func:`~.base.label_evidence`).

Cost: a Cholesky of the n readings per scale, and one n x N solve for the
chosen one (n ≤ a few hundred). Units: mm; softness units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import RegionData
from .gp_level import level_probability

__all__ = ["LearnedGP"]


@dataclass(frozen=True)
class LearnedGP:
    """The learned-scale GP level set (module docstring).

    ``scales_mm``: the SE length scales tried (mm); ``noise_share``: the reading noise's
    std as a share of the soft/hard contrast (the readings' range), at least 1e-3."""

    scales_mm: tuple[float, ...] = (1.5, 2.0, 3.0, 4.0, 6.0, 8.0)
    noise_share: float = 0.05
    name: str = "learned gp"

    def _hyper(self, data: RegionData) -> tuple[float, float, float]:
        y = data.y
        span = float(y.max() - y.min()) if len(y) else 1.0
        sn = max(self.noise_share * span, 1e-3)
        sf2 = max(float(np.mean((y - data.level) ** 2)) if len(y) else 1.0, sn ** 2)
        return data.level, sf2, sn

    def log_marginal(self, data: RegionData, scale_mm: float) -> float:
        """log p(y | scale) of the readings (nats)."""
        m0, sf2, sn = self._hyper(data)
        X, r = data.X, data.y - m0
        if not len(r):
            return 0.0
        d2 = ((X[:, None, :] - X[None, :, :]) ** 2).sum(-1)
        K = sf2 * np.exp(-0.5 * d2 / scale_mm ** 2) + (sn ** 2 + 1e-9 * sf2) * np.eye(len(r))
        L = np.linalg.cholesky(K)
        a = np.linalg.solve(L, r)
        return float(-0.5 * a @ a - np.log(np.diag(L)).sum() - 0.5 * len(r) * math.log(2 * math.pi))

    def scale(self, data: RegionData) -> float:
        """The length scale (mm) of ``scales_mm`` the readings favour most."""
        if data.gp.n < 3:
            return float(np.median(self.scales_mm))
        lml = [self.log_marginal(data, s) for s in self.scales_mm]
        return float(self.scales_mm[int(np.argmax(lml))])

    def posterior(self, data: RegionData) -> tuple[np.ndarray, np.ndarray]:
        """(μ, σ) on the grid (N,) of the GP at the chosen scale."""
        m0, sf2, sn = self._hyper(data)
        N = len(data.grid)
        if not data.gp.n:
            return np.full(N, m0), np.full(N, math.sqrt(sf2))
        ell = self.scale(data)
        X, r = data.X, data.y - m0
        d2 = ((X[:, None, :] - X[None, :, :]) ** 2).sum(-1)
        K = sf2 * np.exp(-0.5 * d2 / ell ** 2) + (sn ** 2 + 1e-9 * sf2) * np.eye(len(r))
        L = np.linalg.cholesky(K)
        G = data.grid
        dg = (G[:, None, 0] - X[None, :, 0]) ** 2 + (G[:, None, 1] - X[None, :, 1]) ** 2
        Ks = sf2 * np.exp(-0.5 * dg / ell ** 2)                      # (N, n)
        V = np.linalg.solve(L, Ks.T)                                 # (n, N)
        mu = m0 + V.T @ np.linalg.solve(L, r)
        var = np.maximum(sf2 - (V * V).sum(0), 0.0)
        return mu, np.sqrt(var)

    def probability(self, data: RegionData) -> np.ndarray:
        mu, sd = self.posterior(data)
        return level_probability(mu, sd, data.level)
