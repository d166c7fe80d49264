"""Quality metrics of an estimated region against the truth.

Precision, recall and F1 compare the estimated region {μ ≥ h} with the true
region {S ≥ h} on the grid. The incision recommendation lives in
:mod:`rasec_opt.incision` (below the planner); its names are re-exported here.
"""

from __future__ import annotations

import numpy as np

from .incision import Incision, Zone, incision_zones, soft_probability

__all__ = ["Incision", "Zone", "incision_zones", "prf1", "soft_probability"]


def prf1(estimated: np.ndarray, truth: np.ndarray, where: np.ndarray | None = None) -> tuple[float, float, float]:
    """Precision, recall, F1 of boolean masks (optionally restricted to ``where``).

    An empty estimate has precision 0; an empty truth recall 0; F1 is 0 when
    precision + recall is 0 (no division by zero).
    """
    est = np.asarray(estimated, dtype=bool)
    tru = np.asarray(truth, dtype=bool)
    if where is not None:
        est, tru = est[where], tru[where]
    tp = float(np.sum(est & tru))
    n_est, n_true = float(np.sum(est)), float(np.sum(tru))
    p = tp / n_est if n_est else 0.0
    r = tp / n_true if n_true else 0.0
    f = 2 * p * r / (p + r) if p + r > 0 else 0.0
    return p, r, f
