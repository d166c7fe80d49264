"""Truth softness fields (phantoms) and the simulated probe.

A phantom is a set of regions (trachea rings) with reading λ inside, γ
outside and (λ + γ)/2 on the boundary (paper §V-A). With a softness sensor
λ > γ; with a hardness sensor (``soft_when = "low"``) the soft regions read
lower, λ < γ. Regions are rectangles (optionally rotated) or polygons, in mm
in the workspace frame. A phantom also carries how its simulated probe reads
(:class:`PhantomReadings`: noise and bad contacts) and, for a random layout,
the generator its regions were drawn from (:class:`RandomLayout`), so that it
holds exactly the keys of a problem file's ``[phantom]`` table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .band_family import RING_FAMILY, BandFamily, FamilyError
from .inert import shown

__all__ = ["OUTLIER_KINDS", "Phantom", "PhantomReadings", "Polygon", "Probe", "RandomLayout", "Rect", "point_segments_distance",
           "polygon_distance", "random_rings"]

#: how a simulated bad contact reads (see :class:`Probe`)
OUTLIER_KINDS = ("uniform", "zero", "stuck", "spike", "mixed")

#: points within this distance (mm) of a region's edge count as on the boundary
BOUNDARY_TOL_MM = 1e-9


@dataclass(frozen=True)
class Polygon:
    """A simple polygon given by its vertices (k x 2, mm), in either orientation."""

    vertices_mm: tuple[tuple[float, float], ...]

    def vertices(self) -> np.ndarray:
        """The polygon's vertices (K x 2, mm)."""
        return np.asarray(self.vertices_mm, dtype=float)

    def classify(self, P: np.ndarray) -> np.ndarray:
        """+1 inside, 0 on the boundary (within BOUNDARY_TOL_MM), -1 outside.

        Inside is matplotlib's point-in-polygon test; the boundary is decided by the
        exact distance to the edges, so a point on an edge is 0 whatever that test says.
        """
        from matplotlib.path import Path

        P = np.asarray(P, dtype=float).reshape(-1, 2)
        V = self.vertices()
        out = np.where(Path(V).contains_points(P), 1, -1)
        out[point_segments_distance(P, V) <= BOUNDARY_TOL_MM] = 0
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box as (lower-left, upper-right) corners, each (x, y) in mm."""
        V = self.vertices()
        return V.min(axis=0), V.max(axis=0)


def Rect(center_mm: tuple[float, float], size_mm: tuple[float, float], angle_deg: float = 0.0) -> Polygon:
    """A rectangular soft region of a phantom (a problem file's ``shape = "rect"``), as the
    :class:`Polygon` every region is: centred at ``center_mm`` (x, y in mm), ``size_mm`` =
    (width along x, height along y) in mm, rotated counter-clockwise by ``angle_deg`` (deg)."""
    cx, cy = map(float, center_mm)
    w, h = map(float, size_mm)
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    verts = []
    for u, v in corners:
        x, y = cx + c * u - s * v, cy + s * u + c * v
        # snap float noise so axis-aligned grid points land exactly on the edges
        verts.append((round(x, 12), round(y, 12)))
    return Polygon(tuple(verts))


@dataclass(frozen=True)
class RandomLayout:
    """A ``[phantom.random]`` table: the generator of seeded random band layouts (:func:`random_rings`).

    ``None`` leaves a key at the rings' value (:data:`~rasec_opt.band_family.RING_FAMILY`,
    ``gap_mm`` 2, ``margin_mm`` 1); ``seed`` is the seed the phantom's regions were drawn
    with. ``max_angle_deg`` (a tilt within ±a) and ``angle_deg`` (a range [min, max]) are
    two spellings of the family's angles; give one.
    """

    count: tuple[int, int] | None = None
    length_mm: tuple[float, float] | None = None
    width_mm: tuple[float, float] | None = None
    max_angle_deg: float | None = None
    gap_mm: float | None = None
    margin_mm: float | None = None
    seed: int = 0
    angle_deg: tuple[float, float] | None = None

    def given(self) -> dict[str, object]:
        """The keys set (not ``None``), without ``seed``."""
        return {k: v for k, v in vars(self).items() if k != "seed" and v is not None}

    @property
    def family(self) -> BandFamily:
        """The band family drawn from: the rings' with the keys given (raises
        :class:`~rasec_opt.band_family.FamilyError` naming the key when invalid)."""
        g = self.given()
        f = {k: g[k] for k in ("count", "length_mm", "width_mm", "angle_deg") if k in g}
        if "max_angle_deg" in g:
            a = float(g["max_angle_deg"])
            try:
                f["angle_deg"] = (-a, a)
                return replace(RING_FAMILY, **f)
            except FamilyError as exc:
                raise FamilyError("max_angle_deg", exc.message) from None
        return replace(RING_FAMILY, **f)

    def draw(self, size_mm: tuple[float, float], seed: int | None = None) -> tuple[Polygon, ...]:
        """The regions for ``seed`` (default: this layout's own seed) in a patch of ``size_mm``."""
        extra = {k: v for k, v in self.given().items() if k in ("gap_mm", "margin_mm")}
        return random_rings(self.seed if seed is None else int(seed), size_mm, self.family, **extra)


@dataclass(frozen=True, eq=False, kw_only=True)
class PhantomReadings:
    """How a phantom's simulated probe reads: Gaussian noise and bad contacts (see :class:`Probe`).

    ``noise_std`` is in sensor units; ``outlier_rate`` the chance that a
    reading is a bad contact, of ``outlier_kind`` (:data:`OUTLIER_KINDS`).
    Shared by drawn and image phantoms (their ``[phantom]`` keys).
    """

    noise_std: float = 0.0
    outlier_rate: float = 0.0
    outlier_kind: str = "uniform"

    def probe(self, seed: int | None = 0, grid_lookup: tuple[object, np.ndarray] | None = None) -> Probe:
        """The seeded simulated :class:`Probe` on this phantom, with its noise and outliers."""
        return Probe(self, self.noise_std, seed=seed, grid_lookup=grid_lookup,  # type: ignore[arg-type]
                     outlier_rate=self.outlier_rate, outlier_kind=self.outlier_kind)


@dataclass(frozen=True)
class Phantom(PhantomReadings):
    """Reading field S(x): λ inside any region, γ outside, (λ+γ)/2 on a boundary (λ ≠ γ).

    ``random`` is the layout generator the regions were drawn from (``None``
    for regions given one by one).
    """

    regions: tuple[Polygon, ...]
    softness_inside: float = 1.0
    softness_outside: float = 0.0
    random: RandomLayout | None = None

    def __post_init__(self):
        if not self.softness_inside != self.softness_outside:
            raise ValueError(
                "phantom: softness_inside (λ) must differ from softness_outside (γ), got "
                f"{self.softness_inside} and {self.softness_outside}"
            )

    @property
    def level(self) -> float:
        """(λ + γ)/2: the softness that separates region from background."""
        return 0.5 * (self.softness_inside + self.softness_outside)

    def classify(self, points_mm: np.ndarray) -> np.ndarray:
        """+1 inside some region, 0 on a boundary (and inside none), -1 outside all."""
        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        best = np.full(len(P), -1)
        for region in self.regions:
            best = np.maximum(best, region.classify(P))
        return best

    def softness(self, points_mm: np.ndarray) -> np.ndarray:
        """True softness S(x) at points (N x 2, mm): λ inside, γ outside, (λ+γ)/2 on a boundary."""
        c = self.classify(points_mm)
        lam, gam = self.softness_inside, self.softness_outside
        return np.where(c > 0, lam, np.where(c < 0, gam, 0.5 * (lam + gam)))


@dataclass
class Probe:
    """Simulated tactile probe: y = S(x) + ε, ε ~ N(0, noise_std²), seeded.

    Bad contacts (a slip, a lost contact): each reading is, independently with
    probability ``outlier_rate``, replaced by an outlier of ``outlier_kind``
    (λ, γ the phantom's readings, C = |λ − γ|):

    - ``"uniform"``: a value drawn uniformly in [min(λ, γ), max(λ, γ)];
    - ``"zero"``: 0 (the contact was lost);
    - ``"stuck"``: the previous reading again (the first reading is clean);
    - ``"spike"``: the clean reading ± U(2, 6)·C, either sign;
    - ``"mixed"``: one of the four above, drawn uniformly for each outlier.

    The outliers have their own random stream (from ``seed``), so the noise
    of the clean readings is the same with and without them.
    """

    phantom: Phantom
    noise_std: float = 0.0
    seed: int | None = 0
    #: optional (workspace, softness on its grid (N,)) to look grid points up fast
    grid_lookup: tuple[object, np.ndarray] | None = None
    outlier_rate: float = 0.0
    outlier_kind: str = "uniform"
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        self._rng = np.random.default_rng(self.seed)
        if not 0.0 <= self.outlier_rate < 1.0:
            raise ValueError(f"outlier_rate: expected a number in [0, 1), got {self.outlier_rate}")
        if self.outlier_kind not in OUTLIER_KINDS:
            raise ValueError(f"outlier_kind: expected one of {list(OUTLIER_KINDS)}, got {shown(self.outlier_kind)}")
        self._out_rng = np.random.default_rng(np.random.SeedSequence([0 if self.seed is None else int(self.seed), 1871]))
        self._last: float | None = None
        #: True for each reading that was replaced by an outlier (for benchmarks)
        self.outliers: list[bool] = []

    def __call__(self, point_mm) -> float:
        p = np.asarray(point_mm, dtype=float).reshape(2)
        s = None
        if self.grid_lookup is not None:
            ws, S = self.grid_lookup
            i = ws.nearest_index(p)
            g = ws.grid[i]
            if g[0] == p[0] and g[1] == p[1]:
                s = float(S[i])
        if s is None:
            s = float(self.phantom.softness(p[None, :])[0])
        if self.noise_std > 0:
            s += float(self._rng.normal(0.0, self.noise_std))
        bad = self.outlier_rate > 0 and float(self._out_rng.random()) < self.outlier_rate
        if bad:
            s = self._outlier(s)
        self.outliers.append(bad)
        self._last = s
        return s

    def _outlier(self, clean: float) -> float:
        rng = self._out_rng
        lam, gam = self.phantom.softness_inside, self.phantom.softness_outside
        kind = self.outlier_kind
        if kind == "mixed":
            kind = OUTLIER_KINDS[int(rng.integers(4))]
        if kind == "uniform":
            return float(rng.uniform(min(lam, gam), max(lam, gam)))
        if kind == "zero":
            return 0.0
        if kind == "stuck":
            return clean if self._last is None else self._last
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return clean + sign * float(rng.uniform(2.0, 6.0)) * abs(lam - gam)


def _may_fit(center_mm: np.ndarray, size_mm: tuple[float, float], angle_deg: float, room_mm: np.ndarray) -> bool:
    """False when the band's bounding box (computed, with a slack for rounding) certainly leaves
    ``±room_mm``: rejecting such draws before building them keeps hopeless size ranges
    (``length_mm = [20, 1e308]``) from taking minutes, and accepts or rejects exactly as before."""
    a = math.radians(angle_deg)
    c, s = abs(math.cos(a)), abs(math.sin(a))
    L, W = size_mm
    ext = 0.5 * np.array([c * L + s * W, s * L + c * W])
    slack = 1e-6 + 1e-9 * (L + W)
    return bool(np.all(np.abs(center_mm) + ext <= room_mm + slack))


def random_rings(
    seed: int,
    size_mm: tuple[float, float] = (50.0, 50.0),
    family: BandFamily = RING_FAMILY,
    gap_mm: float = 2.0,
    margin_mm: float = 1.0,
    max_tries: int = 2000,
) -> tuple[Polygon, ...]:
    """A seeded random layout of bands drawn from ``family`` (default: the rings, 1-3 bands of
    20-35 x 6-12 mm tilted within ±20°), not touching.

    Bands are placed by rejection sampling: each must lie inside the workspace
    (with ``margin_mm``) and keep ``gap_mm`` from the others (checked by
    exact polygon distance). Deterministic for a seed.
    """
    rng = np.random.default_rng(seed)
    half = np.asarray(size_mm, dtype=float) / 2.0
    count, length_mm, width_mm, angle_deg = family.count, family.length_mm, family.width_mm, family.angle_deg
    k = int(rng.integers(count[0], count[1] + 1))
    for _ in range(max_tries):
        placed: list[Polygon] = []
        for _i in range(k):
            for _t in range(200):
                L = rng.uniform(*length_mm)
                W = rng.uniform(*width_mm)
                ang = rng.uniform(*angle_deg)
                c = rng.uniform(-half, half)
                if not _may_fit(c, (L, W), ang, half - margin_mm):
                    continue  # the same draw as the exact test below rejects, without building the band
                poly = Rect(c, (L, W), ang)
                lo, hi = poly.bounds()
                if np.any(lo < -half + margin_mm) or np.any(hi > half - margin_mm):
                    continue
                if all(polygon_distance(poly, q) >= gap_mm for q in placed):
                    placed.append(poly)
                    break
            else:
                break
        if len(placed) == k:
            return tuple(placed)
    raise RuntimeError(f"random_rings: could not place {k} bands in {max_tries} tries (seed {seed})")


def point_segments_distance(P: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Exact distance (mm) from each point of ``P`` (n x 2) to the closed polygon ``V``'s edges."""
    P = np.asarray(P, dtype=float).reshape(-1, 2)
    A = np.asarray(V, dtype=float)
    E = np.roll(A, -1, axis=0) - A
    L2 = (E * E).sum(axis=1)
    d = np.full(len(P), np.inf)
    for a, e, l2 in zip(A, E, L2):  # one edge at a time: memory stays n, not n x k
        t = np.clip(((P - a) @ e) / l2, 0.0, 1.0) if l2 > 0 else np.zeros(len(P))
        d = np.minimum(d, np.hypot(*(P - (a + t[:, None] * e)).T))
    return d


def _crossing(V: np.ndarray, W: np.ndarray) -> bool:
    """Some edge of V properly crosses some edge of W (touching is caught by distance 0)."""
    a, b = V[:, None, :], np.roll(V, -1, axis=0)[:, None, :]
    c, d = W[None], np.roll(W, -1, axis=0)[None]

    def cross(o, p, q):
        return (p[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (p[..., 1] - o[..., 1]) * (q[..., 0] - o[..., 0])

    return bool(np.any((cross(a, b, c) * cross(a, b, d) < 0) & (cross(c, d, a) * cross(c, d, b) < 0)))


def polygon_distance(a: Polygon, b: Polygon) -> float:
    """Exact distance between two polygons (mm): 0 when they overlap, touch or one holds the other.

    Apart, the closest pair of points has a vertex of one of them, so the distance is the
    smallest vertex-to-edge distance either way.
    """
    V, W = a.vertices(), b.vertices()
    if np.any(b.classify(V) >= 0) or np.any(a.classify(W) >= 0) or _crossing(V, W):
        return 0.0
    return float(min(point_segments_distance(V, W).min(), point_segments_distance(W, V).min()))
