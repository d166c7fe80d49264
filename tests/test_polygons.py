"""Polygons: inside by matplotlib's point-in-polygon, the boundary and the distances exact."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rasec_opt.phantoms import Polygon, Rect, point_segments_distance, polygon_distance


def _crossing_rule(V: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The even-odd ray-crossing test, written out: the oracle for points off the boundary."""
    inside = np.zeros(len(P), dtype=bool)
    for (x1, y1), (x2, y2) in zip(V, np.roll(V, -1, axis=0)):
        crosses = (y1 > P[:, 1]) != (y2 > P[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = x1 + (P[:, 1] - y1) * (x2 - x1) / (y2 - y1)
        inside ^= crosses & (P[:, 0] < xint)
    return inside


def _dense(V: np.ndarray, step: float = 0.1) -> np.ndarray:
    pts = []
    for a, b in zip(V, np.roll(V, -1, axis=0)):
        m = max(math.ceil(np.linalg.norm(b - a) / step), 1)
        pts.append(a + (np.arange(m)[:, None] / m) * (b - a))
    return np.vstack(pts)


def test_classify_inside_boundary_outside():
    r = Rect((0, 0), (10, 4))
    P = np.array([[0, 0], [5, 0], [5, 2], [0, 2], [6, 0], [0, 3], [4.9, 1.9]], dtype=float)
    assert r.classify(P).tolist() == [1, 0, 0, 0, -1, -1, 1]
    tri = Polygon(((-5, 5), (5, 5), (0, 12)))
    assert tri.classify(np.array([[0.0, 8.0], [0.0, 5.0], [0.0, 13.0], [-5.0, 5.0]])).tolist() == [1, 0, -1, 0]
    # either orientation
    cw = Polygon(tuple(reversed(tri.vertices_mm)))
    assert cw.classify(np.array([[0.0, 8.0], [0.0, 13.0]])).tolist() == [1, -1]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_classify_agrees_with_the_crossing_rule_off_the_boundary(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(3, 9))
    ang = np.sort(rng.uniform(0, 2 * np.pi, k))
    V = np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(3, 20, (k, 1)) + rng.uniform(-5, 5, 2)  # star-shaped
    poly = Polygon(tuple(map(tuple, V)))
    P = rng.uniform(-25, 25, (2000, 2))
    c = poly.classify(P)
    off = point_segments_distance(P, V) > 1e-6
    assert np.array_equal(c[off] == 1, _crossing_rule(V, P[off]))
    assert np.all(c[~off] == 0)


def test_point_segments_distance_is_exact():
    V = Rect((0, 0), (10, 4)).vertices()
    P = np.array([[0, 0], [8, 0], [5, 5], [-7, -5]], dtype=float)
    np.testing.assert_allclose(point_segments_distance(P, V), [2.0, 3.0, 3.0, math.hypot(2, 3)], atol=1e-12)


def test_polygon_distance_exact_cases():
    a = Rect((0, 0), (10, 4))
    assert polygon_distance(a, Rect((13, 0), (10, 4))) == 3.0
    assert polygon_distance(a, Rect((0, 0), (2, 2))) == 0.0      # one holds the other
    assert polygon_distance(a, Rect((0, 0), (2, 20))) == 0.0     # crossing, no vertex inside
    assert polygon_distance(a, Rect((10, 0), (10, 4))) == 0.0    # touching
    # corner to corner, diagonal
    assert math.isclose(polygon_distance(a, Rect((5 + 3 + 1, 2 + 4 + 1), (2, 2))), 5.0)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_polygon_distance_is_the_least_distance_between_the_boundaries(seed):
    rng = np.random.default_rng(seed)
    a = Rect(rng.uniform(-10, 10, 2), rng.uniform(2, 20, 2), rng.uniform(-90, 90))
    b = Rect(rng.uniform(-10, 10, 2) + [25, 0], rng.uniform(2, 20, 2), rng.uniform(-90, 90))
    d = polygon_distance(a, b)
    Pa, Pb = _dense(a.vertices()), _dense(b.vertices())
    if d == 0.0:
        return
    sampled = min(point_segments_distance(Pa, b.vertices()).min(), point_segments_distance(Pb, a.vertices()).min())
    assert d <= sampled + 1e-12 and sampled - d < 1e-9  # a vertex attains it, so the sample holds it
    brute = np.sqrt(((Pa[:, None, :] - Pb[None, :, :]) ** 2).sum(-1)).min()
    assert d <= brute + 1e-12 and brute - d < 0.1
