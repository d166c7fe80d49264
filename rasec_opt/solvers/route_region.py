"""The region model ``route`` maps with, and what it leaves open, read through the protocol only.

``route`` keeps a band model of its own (its family and box settings: the
boxes steer its pinning) and names the region model its map comes from
(:mod:`rasec_opt.regions.registry`: ``"bands"``, ``"evidence"``,
``"background"``, ``"gp"``). :class:`RouteMap` holds that model and answers
two questions at a step: the map (the model's F1-optimal mask,
:func:`~rasec_opt.regions.base.f1_mask`) and what is still open (the entropy
of its P(inside), bits: 1 where P = 1/2, 0 where the model is sure).

Pinning (``open_weight`` > 0): the edge-pinning values are blended with what
the model leaves open, as much as the map believes the models other than the
band model beyond a share (:meth:`RouteMap.pin_values`), the model re-fitted
every ``open_every`` readings, its open field damped near the probes made
since and, optionally, near every probe (a point next to a reading is not
worth probing however unsure the model is there).

Cost. The evidence (a cross-validated score: the models re-fitted once per
fold) is the dear part of the evidence map. It is computed on the first
``every`` · ⌊n / every⌋ readings (all n from the planned last probe on) and
kept until that count moves, so while the readings grow it is re-computed
once every ``every`` probes, and the map is a pure function of the readings
(the same whichever steps asked for it). The models' P is computed once per
distinct readings.

Units: mm; readings in softness units.
"""

from __future__ import annotations

import numpy as np

from ..numerics import nearest_sqdist
from ..regions.base import RegionData, entropy_bits, f1_mask
from ..regions.evidence import EvidenceMap
from ..regions.registry import region_model

__all__ = ["OPEN_DAMP_MM", "STEEP_MARGIN_DEG", "RouteMap"]

#: how far (degrees) a region's axis must lie beyond the exploration family's angles before
#: :meth:`RouteMap.steep_band` says so: about the error of an axis fitted to a few probes' map
STEEP_MARGIN_DEG: float = 5.0

#: how far (mm) a probe made after the model was last fitted damps what is open around it: about
#: the reach of one reading in the planner's GP (its length scale, 3.5-4 mm)
OPEN_DAMP_MM: float = 3.0


def _readings_key(data: RegionData, m: int | None = None) -> tuple:
    X, y = data.X[:m], data.y[:m]
    return (X.shape, X.tobytes(), y.tobytes(), float(data.level))


class RouteMap:
    """The region model ``name`` built on the route's band model ``band`` (module docstring);
    ``every``: readings between two evidence computations; ``horizon``: the planned probes."""

    def __init__(self, name: str, band, every: int = 10, horizon: int = 60):
        self.name = name
        self.model = region_model(name, band)
        self._band = band
        self.every, self.horizon = max(1, int(every)), int(horizon)
        self._ev: tuple[tuple, dict, dict] | None = None
        self._fit: tuple[tuple, np.ndarray, np.ndarray] | None = None
        self._open: tuple[tuple, np.ndarray, float] | None = None
        self.band_name = getattr(band, "name", "bands")
        self.weights: dict[str, float] = {}
        #: the models the last evidence map left out of the average, with the reason (e.g. evidence not finite)
        self.dropped: dict[str, str] = {}

    def evidence_count(self, n: int) -> int:
        """How many of ``n`` readings the evidence is computed on."""
        return n if n >= self.horizon else (n // self.every) * self.every

    def _evidence(self, data: RegionData) -> tuple[dict[str, float], dict[str, str]]:
        """(every model's evidence, why a fit failed) on the first :meth:`evidence_count` readings."""
        m = self.evidence_count(data.gp.n)
        key = (m, _readings_key(data, m))
        if self._ev is None or self._ev[0] != key:
            n = data.gp.n
            prefix = data if m == n else data.without(np.arange(n) >= m)
            failures: dict[str, str] = {}
            self._ev = (key, self.model.evidence_of(prefix, failures), failures)
        return self._ev[1], self._ev[2]

    def fit(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(P(inside) (N,), the F1-optimal mask (N,)) on ``s`` (a StepState or RegionData)."""
        data = s if isinstance(s, RegionData) else RegionData.from_state(s)
        key = _readings_key(data)
        if self._fit is None or self._fit[0] != key:
            if isinstance(self.model, EvidenceMap):
                ev, failures = self._evidence(data)
                f = self.model.fit(data, evidence=ev, failures=failures)
                P, mask = f.p_inside, f.mask
                self.weights, self.dropped = f.weights, f.dropped
            else:
                P = np.clip(np.asarray(self.model.probability(data), dtype=float), 0.0, 1.0)
                mask = f1_mask(P)[0]
            self._fit = (key, P, mask)
        return self._fit[1], self._fit[2]

    def mask(self, s) -> np.ndarray:
        """The map (N,): the model's F1-optimal mask."""
        return self.fit(s)[1]

    def open(self, s) -> np.ndarray:
        """What is still open (N,): the entropy of the model's P (bits)."""
        return entropy_bits(self.fit(s)[0])

    def open_now(self, s, every: int = 1) -> np.ndarray:
        """What is open at ``s`` (N,, bits), the model fitted every ``every`` readings only: the
        entropy of P on the first every · ⌊n / every⌋ readings, damped near the probes made
        since (by 1 − exp(−d² / 2ℓ²), d their distance, ℓ :data:`OPEN_DAMP_MM`), so a
        probe just made is not wanted again before the model is re-fitted."""
        data = s if isinstance(s, RegionData) else RegionData.from_state(s)
        n = data.gp.n
        m = (n // max(1, int(every))) * max(1, int(every))
        key = (m, _readings_key(data, m))
        if self._open is None or self._open[0] != key:
            prefix = data if m == n else data.without(np.arange(n) >= m)
            P = self.fit(prefix)[0]
            self._open = (key, entropy_bits(P), self.shape_weight())
        H = self._open[1]
        if m < n:
            new = data.X[m:]
            d2 = nearest_sqdist(data.grid, new)
            H = H * (1.0 - np.exp(-0.5 * d2 / OPEN_DAMP_MM ** 2))
        return H

    def steep_band(self, s, max_angle_deg: float, margin_deg: float = STEEP_MARGIN_DEG) -> bool:
        """Whether the map, while it weighs the band model most, holds an elongated region
        (its axes' lengths at least 2 : 1, at least 40 mm²) whose long axis is tilted beyond
        ±(``max_angle_deg`` + ``margin_deg``) (degrees from the x axis)."""
        from scipy import ndimage  # lazy: keeps `import rasec_opt` light

        mask = self.fit(s)[1]
        if self.shape_weight() >= 0.5 or not mask.any():
            return False
        data = s if isinstance(s, RegionData) else RegionData.from_state(s)
        lab, n = ndimage.label(mask.reshape(data.shape))
        flat = lab.ravel()
        for k in range(1, n + 1):
            pts = data.grid[flat == k]
            if len(pts) < 5 or len(pts) * data.spacing_mm ** 2 < 40.0:   # too few cells to tell an axis
                continue
            w, v = np.linalg.eigh(np.cov(pts.T))
            if not np.isfinite(w).all():
                continue
            if w[1] < 4.0 * max(w[0], 1e-9):
                continue
            ang = float(np.degrees(np.arctan2(v[1, 1], v[0, 1])))
            ang = (ang + 90.0) % 180.0 - 90.0
            if abs(ang) > max_angle_deg + margin_deg:
                return True
        return False

    def shape_weight(self) -> float:
        """The weight the map gives the models other than the band model (1 for a model that is
        not the band model; for the evidence map, one minus the band model's weight)."""
        if self.model is self._band:
            return 0.0
        if isinstance(self.model, EvidenceMap):
            return 1.0 - float(self.weights.get(self.band_name, 0.0))
        return 1.0

    def pin_values(self, s, value: np.ndarray, weight: float, every: int = 1,
                   gate: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """The pinning values (N,) blended with what the model leaves open, as much as the map
        believes the models other than the band model (:meth:`shape_weight` as of the last fit,
        beyond ``gate[0]``: w = max(0, shape weight − a) / (1 − a)): (1 − w) × ``value`` over
        its largest + ``weight`` × w × H², H :meth:`open_now`, the square keeping the boundary
        (P near 1/2) above the background far from every probe (P ≈ 0.02-0.16). With
        ``gate[1]`` = s > 0 (mm), H is damped by 1 − exp(−d² / 2s²) with d the distance to
        the nearest probe. With the band model alone (w = 0) the values are the edge pinning's."""
        above, spread = gate
        if not (0.0 <= above < 1.0 and spread >= 0.0):
            raise ValueError(f"gate: expected (share in [0, 1), spread_mm >= 0), got {gate!r}")
        top = float(np.max(value)) if len(value) else 0.0
        base = value / top if top > 0 else np.zeros_like(value, dtype=float)
        H = self.open_now(s, every)
        w = max(0.0, self._open[2] - above) / (1.0 - above)
        if spread > 0 and len(s.gp.X):
            d2 = nearest_sqdist(s.grid, s.gp.X)
            H = H * (1.0 - np.exp(-0.5 * d2 / spread ** 2))
        return (1.0 - w) * base + weight * w * H * H
