"""Region models by name: the map a planner holds, chosen by one option.

A planner that keeps a band model of its own (``route``: its family and fit
settings) names the region model it maps with, and this registry builds it
from that band model:

- ``"bands"``: the band model itself (its exact band posterior);
- ``"background"``: the background-prior GP level set
  (:class:`~.background_gp.BackgroundGP`), shape-agnostic;
- ``"gp"``: the planner's own GP level set (:class:`~.gp_level.GPLevelSet`);
- ``"evidence"``: the evidence-weighted map (:class:`~.evidence.EvidenceMap`)
  of the band model (its family at any angle: :func:`any_angle`) and the
  background GP, so bands are mapped as bands and discs, arcs and unions by
  the GP, as their readings say.

The background GP here tries three prior means (the hard class value, and a
half and a whole level-to-hard gap below it) and keeps the one whose
leave-one-out labels score best: far from every probe its P is then as low
as the readings allow, not a fixed Φ(−1) ≈ 0.16 that, summed over the
unexplored area, outweighs a small zone in the F1-optimal mask.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .background_gp import BackgroundGP
from .base import RegionModel
from .evidence import DEFAULT_TEMPERATURE, EvidenceMap
from .gp_level import GPLevelSet

__all__ = ["BACKGROUND_MEAN_SHARES", "REGION_MODELS", "RegionModelSpec", "any_angle", "region_model", "region_model_names"]

#: the background GP's prior means, as a share of the way from the hard class value to the level
#: (0: the hard value; negative: below it), one chosen per fit by the leave-one-out labels
BACKGROUND_MEAN_SHARES: tuple[float, ...] = (0.0, -0.5, -1.0)


@dataclass(frozen=True)
class RegionModelSpec:
    """A registered region model: its ``name``, one line of ``doc``, and ``build(band)`` that
    makes it from the planner's band model."""

    name: str
    doc: str
    build: Callable[[Any], RegionModel]


def _background() -> BackgroundGP:
    return BackgroundGP(mean_shares=BACKGROUND_MEAN_SHARES)


def any_angle(band: Any) -> Any:
    """The planner's band model with its family at any angle (±45° mod 90°: every orientation),
    its sizes and settings kept, its own cache: the band component of the evidence map, so a band
    tilted outside the planner's angle range is still mapped as a band."""
    from dataclasses import replace

    fam = replace(band.family, angle_deg=(-45.0, 45.0))
    return replace(band, family=fam, name=band.name, _key=None, _fit=None)


REGION_MODELS: dict[str, RegionModelSpec] = {s.name: s for s in (
    RegionModelSpec("bands", "the band family's exact posterior (the planner's band model)", lambda band: band),
    RegionModelSpec("background", "the background-prior GP level set (shape-agnostic)", lambda band: _background()),
    RegionModelSpec("gp", "the planner's own GP level set, Φ((μ − h)/σ)", lambda band: GPLevelSet()),
    RegionModelSpec("evidence", "the band model and the background GP, weighted by their evidence",
                    lambda band: EvidenceMap((any_angle(band), _background()), temperature=DEFAULT_TEMPERATURE)),
)}


def region_model_names() -> tuple[str, ...]:
    """The registered region models' names."""
    return tuple(REGION_MODELS)


def region_model(name: str, band: Any) -> RegionModel:
    """The region model ``name`` built from the planner's band model ``band``; a ValueError naming
    the choices for an unknown name."""
    if name not in REGION_MODELS:
        raise ValueError(f"region model {name!r}: expected one of {list(REGION_MODELS)}")
    return REGION_MODELS[name].build(band)
