"""Named kernel parameter sets for the kernel table (paper Table II).

``PAPER``: the paper's parameters, σ_f = 1, l = 4 mm for SE and OU (Fig. 2),
l₁ = 4 mm, l₂ = 3.5 mm and α = β = 1 for SE-OU (Eq. 5; the paper gives no α,
β), TP with R from the training set.

``TUNED``: every kernel's lengths chosen by one procedure (highest mean RASEC
F1 over a grid of lengths, on random ring layouts 1000-1029 that no fixed
problem uses), separately for each prior mean. The values are those written by
``python benchmarks/kernel_tuning.py --layouts 30 -j 2`` to
``benchmarks/results/kernel_tuning.json`` (a test checks they match).
"""

from __future__ import annotations

from typing import Any

from ..inert import shown

__all__ = ["PAPER", "PRIOR_MEANS", "TUNED", "kernel_params"]

#: prior means compared: the paper's (Section III: "set to be zero") and ours (the level h)
PRIOR_MEANS: tuple[tuple[str, float | str], ...] = (("paper: m₀ = 0", 0.0), ("ours: m₀ = h", "level"))

PAPER: dict[str, dict[str, Any]] = {
    "SE": {"sigma_f": 1.0, "l_mm": 4.0},
    "OU": {"sigma_f": 1.0, "l_mm": 4.0},
    "TP": {"R_mm": "training"},
    "SE-OU": {"sigma_f": 1.0, "l1_mm": 4.0, "l2_mm": 3.5, "alpha": 1.0, "beta": 1.0},
}

#: by prior mean ("0.0" or "level"), then kernel
TUNED: dict[str, dict[str, dict[str, Any]]] = {
    "0.0": {"SE": {"l_mm": 4.0}, "OU": {"l_mm": 28.0}, "TP": {"R_mm": "training"},
            "SE-OU": {"alpha": 0.5, "beta": 0.1}},
    "level": {"SE": {"l_mm": 4.0}, "OU": {"l_mm": 4.0}, "TP": {"R_mm": 35.0},
              "SE-OU": {"alpha": 0.5, "beta": 0.25}},
}


def kernel_params(param_set: str, kernel: str, prior_mean: float | str) -> dict[str, Any]:
    """The parameters of ``kernel`` in ``param_set`` ("paper" or "tuned") under ``prior_mean``."""
    if param_set == "paper":
        return dict(PAPER[kernel])
    if param_set == "tuned":
        return dict(TUNED[str(prior_mean)][kernel])
    raise ValueError(f"param_set: expected 'paper' or 'tuned', got {shown(param_set)}")
