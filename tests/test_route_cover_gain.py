"""Hypotheses.gain counts, at every grid point, the open smallest-band placements containing it."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rasec_opt.problem import load_problem
from rasec_opt.solvers.route_cover import Hypotheses

_P = load_problem("paper_two_rings")
_H = Hypotheses(_P.grid, _P.workspace.shape, _P.workspace.spacing_mm, (20.0, 6.0), 20.0)


def _brute(H: Hypotheses, op: np.ndarray) -> np.ndarray:
    """For each grid point: the open (angle, centre) pairs whose rectangle holds it."""
    out = np.zeros(len(H.grid))
    for a, t in enumerate(H.angles):
        for c in np.flatnonzero(op[a]):
            out += H._inside(H.grid[c], t)
    return out


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.002, 0.01, 0.05]))
def test_gain_is_the_exact_count(seed, share):
    rng = np.random.default_rng(seed)
    op = _H.initial & (rng.random(_H.initial.shape) < share)
    assert np.array_equal(_H.gain(op), _brute(_H, op))


def test_gain_of_nothing_open_is_zero():
    assert not _H.gain(np.zeros_like(_H.initial)).any()


def test_hypotheses_at_any_angle_count_a_vertical_band_once():
    """A band turned by 180° is the same band: ±90° (and any range past ±90°) hold each
    orientation once, so no angle weighs double in the gain."""
    import numpy as np

    from rasec_opt.solvers.route_cover import Hypotheses

    x = np.arange(-25, 26.0)
    G = np.array([(a, b) for b in x for a in x])
    for m in (90.0, 135.0):
        deg = np.rad2deg(Hypotheses(G, (51, 51), 1.0, (20.0, 6.0), m).angles)
        assert deg.min() == -90.0 and deg.max() < 90.0 and len(np.unique(np.round(deg % 180.0, 6))) == len(deg)
    deg = np.rad2deg(Hypotheses(G, (51, 51), 1.0, (20.0, 6.0), 20.0).angles)
    assert deg.min() == -20.0 and deg.max() == 20.0
