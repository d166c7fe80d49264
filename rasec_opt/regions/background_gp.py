"""A GP level set with a background prior: the shape-agnostic region model.

Why: the planner's GP has its prior mean at the level, so every unexplored
point has P(inside) = 1/2 and the F1-optimal mask of Φ((μ − h)/σ) swallows the
unexplored patch (and the held-out labels cannot tell it); and a disc, an arc
or a T is no band, so the band prior is the wrong one there. This model keeps
the planner's kernel (the tissue's own length scales) but puts the prior mean
at the hard class value (the median hard reading) with the signal variance of
the classes' half contrast squared, so far from every probe P(inside) is
Φ(−1) ≈ 0.16, a background's, and P = Φ((μ − h)/σ) of that GP elsewhere. It
assumes nothing about the shape.

Optionally (``scales_mm``, ``mean_shares``) SE length scales and prior means
are candidates too, chosen by the readings' leave-one-out predictive
log-likelihood of their soft/hard labels, in closed form for a GP
(μ₋ᵢ = yᵢ − [K⁻¹r]ᵢ / [K⁻¹]ᵢᵢ, σ²₋ᵢ = 1 / [K⁻¹]ᵢᵢ). A learned scale lost to the
planner's kernel on most shapes (docs/results.md, "Region models"), so by default the
planner's kernel is the only candidate; without one (no ``data.kernel``) SE scales are.

Cost: a Cholesky of the n readings per candidate and one n x N solve.
Units: mm; softness units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .base import LABEL_FLOOR, RegionData
from .gp_level import level_probability

__all__ = ["BackgroundGP"]

#: the SE length scales tried when there is neither a planner kernel nor ``scales_mm`` (mm)
_FALLBACK_SCALES_MM = (2.0, 3.0, 4.0, 6.0, 8.0, 12.0)


@dataclass(frozen=True)
class BackgroundGP:
    """The background-prior GP level set (module docstring).

    ``scales_mm``: the SE length scales tried (mm); ``mean_shares``: the prior means tried,
    as a share of the way from the hard class value to the level (0: the hard value, 1: the
    level); ``noise_share``: the reading noise's std as a share of the contrast;
    ``planner_kernel``: the planner's own kernel (``data.kernel``) is a candidate too."""

    scales_mm: tuple[float, ...] = ()
    mean_shares: tuple[float, ...] = (0.0,)
    noise_share: float = 0.05
    planner_kernel: bool = True
    name: str = "background gp"

    def _classes(self, data: RegionData) -> tuple[float, float]:
        y, h = data.y, data.level
        soft = y >= h
        lam = float(np.median(y[soft])) if soft.any() else h + 0.5
        gam = float(np.median(y[~soft])) if (~soft).any() else h - 0.5
        return lam, gam

    def _corr(self, kern, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Correlation of points A (m x 2) and B (k x 2): SE of length ``kern`` (mm), or a kernel
        object divided by its variance."""
        if isinstance(kern, float):
            d2 = (A[:, None, 0] - B[None, :, 0]) ** 2 + (A[:, None, 1] - B[None, :, 1]) ** 2
            return np.exp(-0.5 * d2 / kern ** 2)
        return np.asarray(kern(A, B), dtype=float) / float(kern.variance)

    def _K(self, X: np.ndarray, kern, sf2: float, sn: float) -> np.ndarray:
        return sf2 * self._corr(kern, X, X) + (sn ** 2 + 1e-9 * sf2) * np.eye(len(X))

    def _kernels(self, data: RegionData) -> list:
        ks: list = [float(s) for s in self.scales_mm]
        if self.planner_kernel and data.kernel is not None and getattr(data.kernel, "variance", 0) > 0:
            ks.append(data.kernel)
        return ks or [float(s) for s in _FALLBACK_SCALES_MM]

    def choose(self, data: RegionData) -> tuple:
        """(kernel: a length scale in mm or the planner's kernel, prior mean, signal variance,
        noise std) with the best leave-one-out label score."""
        lam, gam = self._classes(data)
        c = max(abs(lam - gam), 1e-6)
        sf2, sn = (0.5 * c) ** 2, max(self.noise_share * c, 1e-3)
        h, y, X = data.level, data.y, data.X
        means = [gam + a * (h - gam) for a in self.mean_shares]
        ks = self._kernels(data)
        if data.gp.n < 3:
            return ks[len(self.scales_mm) // 2], means[0], sf2, sn
        soft = y >= h
        best = None
        from scipy.special import log_ndtr

        for kern in ks:
            Ki = np.linalg.inv(self._K(X, kern, sf2, sn))
            dK = np.diag(Ki)
            for m0 in means:
                mu = y - (Ki @ (y - m0)) / dK
                z = (mu - h) * np.sqrt(dK)
                lp = np.where(soft, log_ndtr(z), log_ndtr(-z))
                score = float(np.maximum(lp, math.log(LABEL_FLOOR)).sum())
                if best is None or score > best[0] + 1e-12:
                    best = (score, kern, m0)
        return best[1], best[2], sf2, sn

    #: the model reads only the readings, not the planner's GP posterior (the evidence need not re-fit it)
    reads_gp: ClassVar[bool] = False

    def posterior(self, data: RegionData, at: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(μ, σ) on the grid (N,) of the GP with the chosen kernel and prior mean (``at``: at those
        grid indices only)."""
        kern, m0, sf2, sn = self.choose(data)
        G = data.grid if at is None else data.grid[np.asarray(at, dtype=int)]
        N = len(G)
        if not data.gp.n:
            return np.full(N, m0), np.full(N, math.sqrt(sf2))
        X, r = data.X, data.y - m0
        L = np.linalg.cholesky(self._K(X, kern, sf2, sn))
        V = np.linalg.solve(L, sf2 * self._corr(kern, X, G))     # (n, N)
        mu = m0 + V.T @ np.linalg.solve(L, r)
        var = np.maximum(sf2 - (V * V).sum(0), 0.0)
        return mu, np.sqrt(var)

    def probability(self, data: RegionData) -> np.ndarray:
        """P(inside) (N,) = Φ((μ − h)/σ) of the background-prior GP."""
        return self.probability_at(data, None)

    def probability_at(self, data: RegionData, at: np.ndarray | None) -> np.ndarray:
        """P(inside) at the grid indices ``at`` (k,) only (None: every point)."""
        mu, sd = self.posterior(data, at)
        return level_probability(mu, sd, data.level)
