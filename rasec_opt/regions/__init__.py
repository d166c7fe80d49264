"""Region models: from the readings so far to P(inside) at every grid point.

Each model is one module and answers the protocol of :mod:`.base`
(:class:`~.base.RegionModel`: ``name`` and ``probability(data)``;
:func:`~.base.fit_region` adds the F1-optimal mask, the evidence and what is
still open):

- :class:`~.gp_level.GPLevelSet`: Φ((μ − h)/σ) of the planner's GP;
- :class:`~.band_model.BandModel`: the exact band-family posterior (rotated
  bands of a :class:`~rasec_opt.band_family.BandFamily`), the model ``bands``,
  ``lattice`` and ``route`` hold;
- :class:`~.background_gp.BackgroundGP`: a GP level set with the planner's
  kernel and a background prior (P ≈ 0.16 far from every probe, not 1/2): the
  shape-agnostic alternative for discs, arcs and unions;

and :class:`~.evidence.EvidenceMap` weighs several by how well they explain
the readings (Bayesian model averaging over their cross-validated label
evidence), so bands are mapped as bands and a disc as a disc.

:mod:`.registry` names them (``"bands"``, ``"background"``, ``"gp"``,
``"evidence"``) for a planner that holds one by an option (``route``'s
``region_model``).

A planner reads a model through the protocol only: build a
:class:`~.base.RegionData` from a step (:meth:`~.base.RegionData.from_state`)
and ask ``model.probability(data)`` for P(inside) (N,), or
:func:`~.base.fit_region` for the mask, evidence and open weight.
"""

from __future__ import annotations

from .base import (
           ProbeSet,
           RegionData,
           RegionFit,
           RegionModel,
           entropy_bits,
           expected_f1,
           f1_mask,
           fit_region,
           label_evidence,
)

__all__ = ["ProbeSet", "RegionData", "RegionFit", "RegionModel", "entropy_bits", "expected_f1", "f1_mask",
           "fit_region", "label_evidence"]
