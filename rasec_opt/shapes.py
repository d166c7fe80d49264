"""Seeded random layouts of soft zones outside the band family: the ``[phantom.shapes]`` generator.

:func:`~rasec_opt.phantoms.random_rings` draws bands of one family (20-35 x
6-12 mm, tilted a little). Tissue does not promise that, so this generator
mixes shape *classes* (:data:`SHAPE_CLASSES`), one class per layout:

- ``tilted``: 1-3 ordinary bands at any angle;
- ``thin_long``: 1-3 bands, each thinner than the ordinary ones or longer;
- ``disc``: 1-3 discs or ellipses;
- ``arc``: 1-3 annulus sectors (curved bands);
- ``union``: 1-3 L- or T-shaped unions of two bars;
- ``many``: 4-5 narrow, nearly parallel bands (a stack of rings);
- ``small``: 2-4 small zones (discs, ellipses or squares under 8 mm).

Layout ``seed`` has class ``classes[seed % len(classes)]``, so any run of
consecutive seeds covers the classes evenly; the shapes of the class are
drawn from the seed. Every shape is a :class:`~rasec_opt.phantoms.Polygon`
(curves as 48-gons), inside the patch by ``margin_mm`` and at least ``gap_mm``
from the others. Sizes are in mm, angles in degrees; an angle sets a shape's
axis, and arcs, L and T shapes are also turned by 180° on a coin so that they
open either way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .inert import shown
from .phantoms import Polygon, RandomLayout, Rect, polygon_distance

__all__ = ["SHAPE_CLASSES", "ShapeLayout", "layout_class", "random_shapes"]

#: the shape classes a layout can have, in the order seeds cycle through them
SHAPE_CLASSES = ("tilted", "thin_long", "disc", "arc", "union", "many", "small")
#: vertices of a full circle (discs, ellipses, arcs' outer edges)
CIRCLE_VERTICES = 48


@dataclass(frozen=True)
class ShapeLayout:
    """A ``[phantom.shapes]`` table: the generator of seeded layouts of shape classes (see module doc).

    Ranges are ``(low, high)`` with ``low <= high``; sizes in mm, positive;
    ``angle_deg`` the range of shape axes (at most 180° wide: a band turned
    by 180° is the same band). ``count`` is the number of shapes of the
    classes ``tilted``, ``thin_long``, ``disc``, ``arc`` and ``union``;
    ``many_count`` and ``small_count`` those of ``many`` and ``small``.
    ``seed`` is the layout drawn (its class: :meth:`shape_class`).
    """

    classes: tuple[str, ...] = SHAPE_CLASSES
    angle_deg: tuple[float, float] = (-90.0, 90.0)
    count: tuple[int, int] = (1, 3)
    length_mm: tuple[float, float] = (20.0, 35.0)
    width_mm: tuple[float, float] = (6.0, 12.0)
    thin_width_mm: tuple[float, float] = (2.5, 5.5)
    long_length_mm: tuple[float, float] = (36.0, 46.0)
    diameter_mm: tuple[float, float] = (10.0, 24.0)
    arc_radius_mm: tuple[float, float] = (8.0, 16.0)
    arc_width_mm: tuple[float, float] = (4.0, 9.0)
    arc_span_deg: tuple[float, float] = (90.0, 240.0)
    arm_length_mm: tuple[float, float] = (14.0, 28.0)
    many_count: tuple[int, int] = (4, 5)
    many_width_mm: tuple[float, float] = (3.0, 6.0)
    small_count: tuple[int, int] = (2, 4)
    small_mm: tuple[float, float] = (3.0, 7.5)
    gap_mm: float = 2.0
    margin_mm: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        check_layout(self, "shapes")

    def shape_class(self, seed: int | None = None) -> str:
        """The class of layout ``seed`` (default: this layout's own seed)."""
        s = self.seed if seed is None else int(seed)
        return self.classes[s % len(self.classes)]

    def draw(self, size_mm: tuple[float, float], seed: int | None = None) -> tuple[Polygon, ...]:
        """The regions of layout ``seed`` (default: this layout's own seed) in a patch of ``size_mm``."""
        return random_shapes(self, self.seed if seed is None else int(seed), size_mm)


def layout_class(random: Any) -> str | None:
    """The shape class of a phantom's random layout: its class for a :class:`ShapeLayout`,
    ``"bands"`` for a ring layout (:class:`~rasec_opt.phantoms.RandomLayout`), ``None`` otherwise."""
    if isinstance(random, ShapeLayout):
        return random.shape_class()
    if isinstance(random, RandomLayout):
        return "bands"
    return None


#: the keys of :class:`ShapeLayout` that are (low, high) ranges: name -> (integer?, largest high)
_RANGES = {f.name: (f.name.endswith("count"),
                   6 if f.name.endswith("count") else 360.0 if f.name == "arc_span_deg" else math.inf)
           for f in fields(ShapeLayout) if f.name not in ("classes", "gap_mm", "margin_mm", "seed")}


def check_layout(layout: ShapeLayout, where: str) -> None:
    """Every key of ``layout``: ``ValueError`` naming ``where`` and the key when a range is empty
    (low > high), a size is not positive, a value is not finite, a class is unknown, the
    angle range is wider than 180° or an arc spans more than 360°."""
    cl = layout.classes
    if not isinstance(cl, tuple) or not cl or not all(isinstance(c, str) and c in SHAPE_CLASSES for c in cl):
        raise ValueError(f"{where}.classes: expected a non-empty list of {list(SHAPE_CLASSES)}, got {shown(cl)}")
    for key, (integer, top) in _RANGES.items():
        v = getattr(layout, key)
        if (not isinstance(v, tuple) or len(v) != 2
                or not all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in v)):
            raise ValueError(f"{where}.{key}: expected [low, high] (two finite numbers), got {shown(v)}")
        lo, hi = v
        if lo > hi:
            raise ValueError(f"{where}.{key}: the range is empty (low {lo:g} > high {hi:g}); expected low <= high")
        if key == "angle_deg":
            if hi - lo > 180.0:
                raise ValueError(f"{where}.angle_deg: the range is {hi - lo:g}° wide; expected at most 180° "
                                 "(a shape turned by 180° is the same band)")
            continue
        if integer and (lo != int(lo) or hi != int(hi) or not 1 <= lo <= hi <= top):
            raise ValueError(f"{where}.{key}: expected integers 1 <= low <= high <= {top}, got {shown(list(v))}")
        if not lo > 0:
            raise ValueError(f"{where}.{key}: expected positive sizes, got {shown(list(v))}")
        if hi > top:  # an arc spans at most the whole circle (its outline has one vertex per few degrees)
            raise ValueError(f"{where}.{key}: expected values in (0, {top:g}], got {shown(list(v))}")
    for key in ("gap_mm", "margin_mm"):
        v = getattr(layout, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ValueError(f"{where}.{key}: expected a finite number >= 0, got {shown(v)}")


# --------------------------------------------------------------- shapes (local frame, centred)
def _turn(V: np.ndarray, angle_deg: float) -> np.ndarray:
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    return V @ np.array([[c, s], [-s, c]])


def _ellipse(a_mm: float, b_mm: float) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, CIRCLE_VERTICES, endpoint=False)
    return np.column_stack([a_mm / 2 * np.cos(t), b_mm / 2 * np.sin(t)])


def _arc(radius_mm: float, width_mm: float, span_deg: float) -> np.ndarray:
    """An annulus sector about the origin, symmetric about +y, then centred on its bounding box."""
    n = max(math.ceil(CIRCLE_VERTICES * span_deg / 360.0), 4)
    t = np.radians(90.0 + np.linspace(-span_deg / 2, span_deg / 2, n + 1))
    ro, ri = radius_mm + width_mm / 2, max(radius_mm - width_mm / 2, 0.5)
    outer = np.column_stack([ro * np.cos(t), ro * np.sin(t)])
    inner = np.column_stack([ri * np.cos(t[::-1]), ri * np.sin(t[::-1])])
    return np.vstack([outer, inner])


def _union(kind: str, a_mm: float, b_mm: float, w_mm: float) -> np.ndarray:
    """The outline of an L (bars of a and b mm, both w wide, meeting at a corner) or a T (a b-mm stem
    under the middle of an a-mm bar)."""
    if kind == "L":
        return np.array([(0, 0), (a_mm, 0), (a_mm, w_mm), (w_mm, w_mm), (w_mm, b_mm), (0, b_mm)], dtype=float)
    h = w_mm / 2
    return np.array([(-h, 0), (h, 0), (h, b_mm - w_mm), (a_mm / 2, b_mm - w_mm), (a_mm / 2, b_mm),
                     (-a_mm / 2, b_mm), (-a_mm / 2, b_mm - w_mm), (-h, b_mm - w_mm)], dtype=float)


def _centred(V: np.ndarray) -> np.ndarray:
    return V - 0.5 * (V.min(axis=0) + V.max(axis=0))


def _shape(cls: str, g: ShapeLayout, rng: np.random.Generator) -> np.ndarray:
    """One shape of class ``cls`` in its local frame, centred, turned by its angle (mm)."""
    u = lambda r: float(rng.uniform(*r))
    angle = u(g.angle_deg)
    if cls in ("arc", "union") and rng.random() < 0.5:
        angle += 180.0
    if cls == "tilted":
        V = Rect((0, 0), (u(g.length_mm), u(g.width_mm))).vertices()
    elif cls == "thin_long":
        thin = rng.random() < 0.5
        size = (u(g.length_mm), u(g.thin_width_mm)) if thin else (u(g.long_length_mm), u(g.width_mm))
        V = Rect((0, 0), size).vertices()
    elif cls == "disc":
        a = u(g.diameter_mm)
        V = _ellipse(a, a if rng.random() < 0.5 else u(g.diameter_mm))
    elif cls == "arc":
        V = _arc(u(g.arc_radius_mm), u(g.arc_width_mm), u(g.arc_span_deg))
    elif cls == "union":
        kind = "L" if rng.random() < 0.5 else "T"
        V = _union(kind, u(g.arm_length_mm), u(g.arm_length_mm), u(g.width_mm))
    else:  # small
        a, kind = u(g.small_mm), int(rng.integers(3))
        V = (_ellipse(a, a) if kind == 0 else _ellipse(a, u(g.small_mm)) if kind == 1
             else Rect((0, 0), (a, a)).vertices())
    return _turn(_centred(V), angle)


def _stack(g: ShapeLayout, rng: np.random.Generator, k: int) -> np.ndarray:
    """``k`` narrow bands side by side along a common axis (the ``many`` class), each shifted along it
    and tilted by up to 3°, as one array of k 4-gons (k x 4 x 2), centred."""
    widths = rng.uniform(*g.many_width_mm, size=k)
    gaps = rng.uniform(g.gap_mm + 0.5, g.gap_mm + 4.0, size=k - 1)
    ys = np.concatenate([[0.0], np.cumsum(widths[:-1] / 2 + gaps + widths[1:] / 2)])
    bands = []
    for w, y in zip(widths, ys):
        shift = float(rng.uniform(-4.0, 4.0))
        bands.append(Rect((shift, y), (float(rng.uniform(*g.length_mm)), float(w)), float(rng.uniform(-3, 3))).vertices())
    S = np.array(bands)
    centre = 0.5 * (S.reshape(-1, 2).min(axis=0) + S.reshape(-1, 2).max(axis=0))
    return _turn((S - centre).reshape(-1, 2), float(rng.uniform(*g.angle_deg))).reshape(k, 4, 2)


def _place(V: np.ndarray, half: np.ndarray, margin: float, rng: np.random.Generator) -> np.ndarray | None:
    """``V`` moved to a uniform position where its bounding box keeps ``margin`` inside the patch."""
    lo, hi = V.reshape(-1, 2).min(axis=0), V.reshape(-1, 2).max(axis=0)
    room_lo, room_hi = -half + margin - lo, half - margin - hi
    if np.any(room_lo > room_hi):
        return None
    return V + rng.uniform(room_lo, room_hi)


def _apart(a: Polygon, b: Polygon, gap_mm: float) -> bool:
    """``a`` and ``b`` keep ``gap_mm`` apart (bounding boxes first: most pairs are far apart)."""
    (alo, ahi), (blo, bhi) = a.bounds(), b.bounds()
    if np.any(alo - bhi >= gap_mm) or np.any(blo - ahi >= gap_mm):
        return True
    return polygon_distance(a, b) >= gap_mm


def _polygon(V: np.ndarray) -> Polygon:
    return Polygon(tuple((round(float(x), 12), round(float(y), 12)) for x, y in V))


def _least_area(cls: str, g: ShapeLayout) -> float:
    """The area (mm²) of the smallest draw of class ``cls``: its fewest shapes at their smallest sizes."""
    lo = {f.name: getattr(g, f.name)[0] for f in fields(g) if f.name in _RANGES}
    one = {"tilted": lo["length_mm"] * lo["width_mm"],
           "thin_long": min(lo["length_mm"] * lo["thin_width_mm"], lo["long_length_mm"] * lo["width_mm"]),
           "disc": math.pi / 4 * lo["diameter_mm"] ** 2,
           "arc": math.radians(lo["arc_span_deg"]) * lo["arc_radius_mm"] * lo["arc_width_mm"],
           "union": lo["width_mm"] * (2 * lo["arm_length_mm"] - lo["width_mm"]),
           "many": lo["length_mm"] * lo["many_width_mm"],
           "small": math.pi / 4 * lo["small_mm"] ** 2}[cls]
    k = lo["many_count"] if cls == "many" else lo["small_count"] if cls == "small" else lo["count"]
    return k * one


def check_fits(layout: ShapeLayout, size_mm: tuple[float, float], where: str) -> None:
    """Refuse at once a generator whose draws cannot fit: for some class, its fewest shapes at their
    smallest sizes cover more than the patch inside the margins (a necessary condition; a draw that
    still cannot be placed fails after a bounded search, see :func:`random_shapes`)."""
    room = max(size_mm[0] - 2 * layout.margin_mm, 0.0) * max(size_mm[1] - 2 * layout.margin_mm, 0.0)
    for cls in layout.classes:
        need = _least_area(cls, layout)
        if need > room:
            raise ValueError(f"{where}: the smallest {cls!r} layout covers {need:.0f} mm², more than the "
                             f"{room:.0f} mm² inside the margins; expected smaller sizes or counts")


#: shape placements tried per layout before giving up (the default settings need at most ~1500)
MAX_ATTEMPTS = 6000


def random_shapes(layout: ShapeLayout, seed: int, size_mm: tuple[float, float] = (50.0, 50.0)
                  ) -> tuple[Polygon, ...]:
    """Layout ``seed`` of ``layout``'s generator in a patch of ``size_mm`` (deterministic for a seed).

    Shapes are placed by rejection sampling (inside the margins, ``gap_mm``
    apart by polygon distance), a whole layout again when one shape finds no
    place in 100 tries; ``RuntimeError`` after :data:`MAX_ATTEMPTS` placements.
    """
    g, cls = layout, layout.shape_class(seed)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 4099]))
    half = np.asarray(size_mm, dtype=float) / 2.0
    rnge = g.many_count if cls == "many" else g.small_count if cls == "small" else g.count
    k = int(rng.integers(rnge[0], rnge[1] + 1))
    attempts = 0
    while attempts < MAX_ATTEMPTS:
        if cls == "many":
            attempts += 1
            S = _place(_stack(g, rng, k), half, g.margin_mm, rng)
            if S is None:
                continue
            placed = [_polygon(B) for B in S]
            if all(_apart(a, b, g.gap_mm) for i, a in enumerate(placed) for b in placed[i + 1:]):
                return tuple(placed)
            continue
        placed: list[Polygon] = []
        for _i in range(k):
            for _t in range(100):
                attempts += 1
                V = _place(_shape(cls, g, rng), half, g.margin_mm, rng)
                if V is None:
                    continue
                poly = _polygon(V)
                if all(_apart(poly, q, g.gap_mm) for q in placed):
                    placed.append(poly)
                    break
            else:
                break
        if len(placed) == k:
            return tuple(placed)
    raise RuntimeError(f"random_shapes: could not place {k} {cls!r} shapes in {MAX_ATTEMPTS} tries (seed {seed}); "
                       "expected smaller sizes, a smaller gap_mm or fewer shapes")
