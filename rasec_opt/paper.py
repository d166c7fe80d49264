"""The numbers the RASEC paper reports (Yue et al.), in one place.

The studies print them beside ours and the figures mark them. The paper gives
F1 for its own samples, whose layout, noise and F1 convention it does not
state, and energy only as reductions relative to RAS (no absolute travel).
"""

from __future__ import annotations

__all__ = ["PAPER_ENERGY", "PAPER_TABLE2", "PAPER_TABLE3", "reported_f1"]

#: Table II: RASEC's F1 on the single ring, by kernel
PAPER_TABLE2 = {"SE": 0.943, "TP": 0.923, "OU": 0.910, "SE-OU": 0.951}
#: Table III by solver. The paper's row "EVR" is the strategy its text calls UNC
#: (uncertainty sampling), so it is printed beside both readings, ``unc`` and ``evr``;
#: its row "IE" is the text's EI.
PAPER_TABLE3 = {
    "random": ("Random Sampling-Baseline", 0.766, 0.397, 0.523),
    "unc": ("EVR (text: UNC)", 0.791, 0.813, 0.802),
    "evr": ("EVR (row label)", 0.791, 0.813, 0.802),
    "ei": ("IE (text: EI)", 0.780, 0.786, 0.783),
    "lse": ("LSE", 0.867, 0.918, 0.892),
    "ils-ucb": ("ILS-UCB", 0.911, 0.432, 0.586),
    "rasec": ("RASEC-Ours", 0.932, 0.973, 0.952),
}
#: Fig. 4: what the energy terms save, RASEC against RAS (percent)
PAPER_ENERGY = {"travel_reduction_pct": 50.0, "rotation_reduction_pct": 71.4}

_REPORTED = {"paper_two_rings": PAPER_TABLE3["rasec"][3], "paper_single_ring": PAPER_TABLE2["SE-OU"]}


def reported_f1(problem: str) -> float | None:
    """The F1 the paper reports for RASEC on the sample our problem stands for (None: not reported)."""
    return _REPORTED.get(problem.split("[", 1)[0])
