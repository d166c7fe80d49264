"""The region model ``route`` maps with, and what it leaves open, read through the protocol only.

``route`` keeps a band model of its own (its family and box settings: the
boxes steer its pinning) and names the region model its map comes from
(:mod:`rasec_opt.regions.registry`: ``"bands"``, ``"evidence"``,
``"background"``, ``"gp"``). :class:`RouteMap` holds that model and answers
two questions at a step: the map (the model's F1-optimal mask,
:func:`~rasec_opt.regions.base.f1_mask`) and what is still open (the entropy
of its P(inside), bits: 1 where P = 1/2, 0 where the model is sure).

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

from ..regions.base import RegionData, entropy_bits, f1_mask
from ..regions.evidence import EvidenceMap
from ..regions.registry import region_model

__all__ = ["RouteMap"]


def _readings_key(data: RegionData, m: int | None = None) -> tuple:
    X, y = data.X[:m], data.y[:m]
    return (X.shape, X.tobytes(), y.tobytes(), float(data.level))


class RouteMap:
    """The region model ``name`` built on the route's band model ``band`` (module docstring);
    ``every``: readings between two evidence computations; ``horizon``: the planned probes."""

    def __init__(self, name: str, band, every: int = 10, horizon: int = 60):
        self.name = name
        self.model = region_model(name, band)
        self.every, self.horizon = max(1, int(every)), int(horizon)
        self._ev: tuple[tuple, dict] | None = None
        self._fit: tuple[tuple, np.ndarray, np.ndarray] | None = None

    def evidence_count(self, n: int) -> int:
        """How many of ``n`` readings the evidence is computed on."""
        return n if n >= self.horizon else (n // self.every) * self.every

    def _evidence(self, data: RegionData) -> dict[str, float]:
        m = self.evidence_count(data.gp.n)
        key = (m, _readings_key(data, m))
        if self._ev is None or self._ev[0] != key:
            n = data.gp.n
            prefix = data if m == n else data.without(np.arange(n) >= m)
            self._ev = (key, self.model.evidence_of(prefix))
        return self._ev[1]

    def fit(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(P(inside) (N,), the F1-optimal mask (N,)) on ``s`` (a StepState or RegionData)."""
        data = s if isinstance(s, RegionData) else RegionData.from_state(s)
        key = _readings_key(data)
        if self._fit is None or self._fit[0] != key:
            if isinstance(self.model, EvidenceMap):
                f = self.model.fit(data, evidence=self._evidence(data))
                P, mask = f.p_inside, f.mask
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
