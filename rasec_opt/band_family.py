"""The band family: the sizes, angles and count of the soft bands a layout holds.

One value serves both sides of the simulation: the generator of random ring
layouts (:func:`~rasec_opt.phantoms.random_rings`) draws from it, and every
band model (:mod:`rasec_opt.regions`) takes it as its prior, so the family is
written once. The default is the rings' sizes at *any* angle; the shipped
``random_rings`` problem and the band solvers' presets use
:data:`RING_FAMILY`, the paper's rings tilted at most ±20°.

Units: millimetres and degrees. Angles are measured from the x axis; a band
turned by 180° is the same band, so a range wider than 180° means nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .inert import shown

__all__ = ["RING_FAMILY", "BandFamily", "FamilyError"]


class FamilyError(ValueError):
    """An invalid band family; ``key`` names the offending field (a problem-file key)."""

    def __init__(self, key: str, message: str):
        super().__init__(f"{key}: {message}")
        self.key = key
        self.message = message


def _range(key: str, v, positive: bool) -> tuple[float, float]:
    try:
        lo, hi = (float(a) for a in v)
    except (TypeError, ValueError):
        raise FamilyError(key, f"expected [min, max] (two numbers), got {shown(v)}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise FamilyError(key, f"expected two finite numbers, got {shown(v)}")
    if positive and lo <= 0:
        raise FamilyError(key, f"expected positive sizes, got {shown(v)}")
    if lo > hi:
        raise FamilyError(key, f"expected min <= max (an empty range), got {shown(v)}")
    return lo, hi


@dataclass(frozen=True)
class BandFamily:
    """A family of rectangular soft bands: ``length_mm`` x ``width_mm`` (ranges, mm),
    tilted by an angle in ``angle_deg`` (a range of at most 180°, deg), ``count`` of
    them in a layout (integers, at least 1).

    Validated on construction: an empty range (min > max), a non-positive size, a
    non-finite value, a count below 1 or not an integer, or an angle range wider
    than 180° raises :class:`FamilyError`, which names the field.
    """

    length_mm: tuple[float, float] = (20.0, 35.0)
    width_mm: tuple[float, float] = (6.0, 12.0)
    angle_deg: tuple[float, float] = (-90.0, 90.0)
    count: tuple[int, int] = (1, 3)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)
        set_("length_mm", _range("length_mm", self.length_mm, positive=True))
        set_("width_mm", _range("width_mm", self.width_mm, positive=True))
        lo, hi = _range("angle_deg", self.angle_deg, positive=False)
        if hi - lo > 180.0 + 1e-9:
            raise FamilyError("angle_deg", f"expected a range of at most 180 deg (a band turned by 180 deg is "
                                           f"the same band), got {shown(self.angle_deg)}")
        set_("angle_deg", (lo, hi))
        c = self.count
        try:
            c0, c1 = c
            ok = all(float(a) == int(a) for a in (c0, c1)) and 1 <= int(c0) <= int(c1)
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok:
            raise FamilyError("count", f"expected [min, max], integers 1 <= min <= max, got {shown(c)}")
        set_("count", (int(c0), int(c1)))

    @classmethod
    def symmetric(cls, max_angle_deg: float, **sizes) -> BandFamily:
        """The family tilted within ±``max_angle_deg`` (deg), other fields as given."""
        return cls(angle_deg=(-float(max_angle_deg), float(max_angle_deg)), **sizes)

    @property
    def min_band_mm(self) -> tuple[float, float]:
        """(length, width) of the smallest band (mm)."""
        return (self.length_mm[0], self.width_mm[0])

    @property
    def max_band_mm(self) -> tuple[float, float]:
        """(length, width) of the largest band (mm)."""
        return (self.length_mm[1], self.width_mm[1])

    @property
    def max_angle_deg(self) -> float:
        """The half-width (deg, at most 90) of the smallest tilt range ±a about 0 (mod 90°)
        holding the family's angles: the form the band models search. 90 means any angle."""
        lo, hi = self.angle_deg
        if hi - lo >= 90.0 - 1e-9:
            return 90.0
        return min(90.0, max(abs(lo), abs(hi)))

    @property
    def mean_count(self) -> float:
        """The expected number of bands in a layout (count drawn uniformly)."""
        return 0.5 * (self.count[0] + self.count[1])


#: The paper's trachea rings and the shipped ``random_rings`` problem: 1-3 bands of
#: 20-35 x 6-12 mm, tilted within ±20°.
RING_FAMILY = BandFamily(length_mm=(20.0, 35.0), width_mm=(6.0, 12.0), angle_deg=(-20.0, 20.0), count=(1, 3))
