"""The GP level-set model: P(inside) = Φ((μ − h) / σ) of the planner's own GP.

The map every scoring solver returns is {μ ≥ h}; this model gives it a
probability: under the GP posterior the softness at x is N(μ(x), σ(x)²), so
P(S(x) ≥ h) = Φ((μ − h)/σ). It makes no assumption about the shape, but it is
only as good as the kernel's length scale: with the paper's SE-OU kernel
(4 mm / 3.5 mm) μ crosses h a few mm inside an edge a hard probe pins, and σ
is small next to every probe, so P is overconfident there.

Units: mm; softness units for μ, σ and h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import RegionData

__all__ = ["GPLevelSet", "level_probability"]


def level_probability(mu: np.ndarray, sigma: np.ndarray, h: float, noise_std: float = 0.0) -> np.ndarray:
    """Φ((μ − h) / sqrt(σ² + noise²)) (N,); where the std is 0, 1 for μ ≥ h and 0 below."""
    from scipy.special import ndtr  # lazy: keeps `import rasec_opt` light

    sd = np.sqrt(np.asarray(sigma, dtype=float) ** 2 + noise_std ** 2)
    z = np.asarray(mu, dtype=float) - h
    with np.errstate(divide="ignore", invalid="ignore"):
        P = ndtr(np.where(sd > 0, z / np.where(sd > 0, sd, 1.0), np.where(z >= 0, math.inf, -math.inf)))
    return P


@dataclass(frozen=True)
class GPLevelSet:
    """The GP level-set region model (module docstring): P = Φ((μ − h)/σ) of ``data.mu``, ``data.sigma``."""

    name: str = "gp"

    def probability(self, data: RegionData) -> np.ndarray:
        """P(inside) (N,) = Φ((μ − h)/σ) of the data's GP posterior."""
        return level_probability(data.mu, data.sigma, data.level)
