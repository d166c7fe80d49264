"""BandFamily: one validated value for the layout generator and the band models."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from rasec_opt.band_family import RING_FAMILY, BandFamily, FamilyError
from rasec_opt.phantoms import RandomLayout, random_rings
from rasec_opt.problem import ProblemError, problem_from_dict


def test_default_is_any_angle_and_rings_are_within_20_deg():
    assert BandFamily().angle_deg == (-90.0, 90.0) and BandFamily().max_angle_deg == 90.0
    assert RING_FAMILY.angle_deg == (-20.0, 20.0) and RING_FAMILY.max_angle_deg == 20.0
    assert RING_FAMILY.min_band_mm == (20.0, 6.0) and RING_FAMILY.max_band_mm == (35.0, 12.0)
    assert RING_FAMILY.mean_count == 2.0


@pytest.mark.parametrize("kw, key", [
    ({"length_mm": (30.0, 20.0)}, "length_mm"),          # empty range
    ({"width_mm": (-1.0, 6.0)}, "width_mm"),             # negative size
    ({"width_mm": (6.0, math.inf)}, "width_mm"),         # not finite
    ({"length_mm": (math.nan, 30.0)}, "length_mm"),
    ({"angle_deg": (-100.0, 100.0)}, "angle_deg"),       # wider than 180 deg
    ({"angle_deg": (10.0, -10.0)}, "angle_deg"),
    ({"count": (0, 2)}, "count"),
    ({"count": (1.5, 2)}, "count"),
    ({"count": (3, 2)}, "count"),
])
def test_invalid_family_names_the_key(kw, key):
    with pytest.raises(FamilyError, match=rf"^{key}: expected") as e:
        BandFamily(**kw)
    assert e.value.key == key


def test_random_rings_reads_the_family():
    fam = BandFamily(length_mm=(10.0, 10.0), width_mm=(4.0, 4.0), angle_deg=(45.0, 45.0), count=(2, 2))
    regs = random_rings(3, family=fam)
    assert len(regs) == 2
    for r in regs:
        V = r.vertices()
        sides = np.linalg.norm(np.roll(V, -1, 0) - V, axis=1)
        assert np.allclose(sorted(sides), [4, 4, 10, 10], atol=1e-6)
        e = V[1] - V[0] if sides[0] > 5 else V[2] - V[1]
        assert abs(abs(math.degrees(math.atan2(e[1], e[0]))) - 45.0) < 1e-6 or \
            abs(abs(math.degrees(math.atan2(e[1], e[0]))) - 135.0) < 1e-6


def test_layout_keys_build_the_family():
    assert RandomLayout().family == RING_FAMILY
    assert RandomLayout(max_angle_deg=5.0).family.angle_deg == (-5.0, 5.0)
    assert RandomLayout(angle_deg=(30.0, 60.0), count=(1, 1)).family.angle_deg == (30.0, 60.0)


@pytest.mark.parametrize("random, key", [
    ({"length_mm": [30, 20]}, "phantom.random.length_mm"),
    ({"width_mm": [12, 6]}, "phantom.random.width_mm"),
    ({"angle_deg": [-120, 90]}, "phantom.random.angle_deg"),
    ({"angle_deg": [10, -10]}, "phantom.random.angle_deg"),
    ({"angle_deg": [0, 10], "max_angle_deg": 5}, "phantom.random.angle_deg"),
    ({"width_mm": [-1, 6]}, "phantom.random.width_mm"),            # a negative size
    ({"length_mm": [math.nan, 30]}, "phantom.random.length_mm"),   # not finite
    ({"angle_deg": [0, math.inf]}, "phantom.random.angle_deg"),
    ({"max_angle_deg": math.nan}, "phantom.random.max_angle_deg"),
])
def test_problem_file_family_errors_name_file_and_key(random, key):
    with pytest.raises(ProblemError, match="^" + re.escape(f"f.toml: {key}: ")):
        problem_from_dict({"phantom": {"random": random}}, source="f.toml")


def test_any_angle_layout_loads_from_a_file():
    p = problem_from_dict({"phantom": {"random": {"angle_deg": [-90, 90], "count": [1, 2]}}}, source="f.toml")
    assert p.phantom.random.family.angle_deg == (-90.0, 90.0)
