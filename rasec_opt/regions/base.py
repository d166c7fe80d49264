"""The region-model protocol: from the readings so far to P(inside) at every grid point.

A region model answers four questions about the soft region, given the probes
(mm), their readings and the level h that separates soft from hard:

- ``p_inside`` (N,): the probability that each grid point lies in the region;
- ``mask`` (N,): the region that maximises the expected F1 given ``p_inside``
  (:func:`f1_mask`, not simply P ≥ 1/2);
- ``log_evidence``: how well the model explains the readings, as a number the
  models can be compared by (:func:`label_evidence`: the cross-validated
  log-likelihood of the readings' soft/hard labels, in nats);
- ``open`` (N,): what is still open for exploration (by default the entropy of
  P in bits: 0 where the model is sure, 1 where P = 1/2).

A model is any object with a ``name`` and a ``probability(data) -> (N,)``
method; :func:`fit_region` turns it into a :class:`RegionFit`. Models live one
per module in :mod:`rasec_opt.regions`; planners (``route``) plan over any of
them through this protocol, and :class:`~rasec_opt.regions.evidence.EvidenceMap`
weighs several by their evidence.

Units: millimetres; readings in softness units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["ProbeSet", "RegionData", "RegionFit", "RegionModel", "entropy_bits", "expected_f1", "f1_mask",
           "fit_region", "label_evidence"]


@dataclass(frozen=True)
class ProbeSet:
    """The readings a region model uses: probe points ``X`` (n x 2, mm), readings ``y`` (n,)
    and, when known, points on an edge (``edge_mm``, e x 2, mm: readings at the level)."""

    X: np.ndarray
    y: np.ndarray
    edge_mm: np.ndarray | None = None

    @property
    def n(self) -> int:
        """The number of readings."""
        return len(self.y)


@dataclass(frozen=True, eq=False)
class RegionData:
    """What a region model reads: the grid, the readings, the level and the GP posterior.

    ``grid`` (N x 2, mm) of ``shape`` (rows, columns), ``spacing_mm`` apart; ``gp`` the
    readings (:class:`ProbeSet`); ``level`` h; ``mu``, ``sigma`` (N,) the GP posterior
    mean and std given these readings (``mu`` sorts the soft probes into clusters);
    ``doubtful`` (n,) the readings an outlier screen cannot vouch for, or None;
    ``kernel`` and ``noise_std`` the GP's, for models that re-fit it on a subset.
    """

    grid: np.ndarray
    shape: tuple[int, int]
    spacing_mm: float
    gp: ProbeSet
    level: float
    mu: np.ndarray
    sigma: np.ndarray
    doubtful: np.ndarray | None = None
    kernel: object | None = None
    noise_std: float = 1e-3
    prior_mean: float | None = None

    @classmethod
    def from_state(cls, s: Any) -> RegionData:
        """The region data of a solver's :class:`~rasec_opt.acquisition.StepState` (or a planner's map)."""
        gp = s.gp
        shape = s.shape if s.shape is not None else (round(math.sqrt(len(s.grid))),) * 2
        return cls(s.grid, tuple(shape), float(s.spacing_mm),
                   ProbeSet(np.asarray(gp.X, float).reshape(-1, 2), np.asarray(gp.y, float),
                            getattr(gp, "edge_mm", None)),
                   float(s.level), s.mu, s.sigma, getattr(s, "doubtful", None),
                   getattr(gp, "kernel", None), math.sqrt(getattr(gp, "noise_var", 1e-6)),
                   getattr(gp, "prior_mean", None))

    @property
    def X(self) -> np.ndarray:
        """The probe points (n x 2, mm)."""
        return self.gp.X

    @property
    def y(self) -> np.ndarray:
        """The readings (n,)."""
        return self.gp.y

    def nearest_index(self, point_mm: np.ndarray) -> int:
        """Grid index nearest ``point_mm``."""
        from ..numerics import nearest_grid_index

        return nearest_grid_index(point_mm, self.grid[0], self.spacing_mm, self.shape)

    def restrict(self, keep: np.ndarray, edge_mm: np.ndarray | None = None) -> RegionData:
        """Only the readings ``keep`` (the GP posterior unchanged); ``edge_mm``: edge points."""
        keep = np.asarray(keep, dtype=bool)
        d = None if self.doubtful is None else np.asarray(self.doubtful, dtype=bool)[keep]
        return replace(self, gp=ProbeSet(self.X[keep], self.y[keep], edge_mm), doubtful=d)

    def without(self, drop: np.ndarray) -> RegionData:
        """The data as if the readings ``drop`` had never been made: the GP posterior is
        re-fitted on the rest (needs ``kernel``; else the posterior is kept)."""
        keep = ~np.asarray(drop, dtype=bool)
        out = self.restrict(keep, self.gp.edge_mm)
        if self.kernel is None:
            return out
        g = _refitted_gp(self, out.X, out.y)
        return replace(out, mu=g.mean, sigma=g.std)


#: the GPs :meth:`RegionData.without` fitted last (at most this many, and at most
#: :data:`_REFITS_BYTES` of stored rows): a later refit whose readings extend one of them
#: continues it, the same bits as a refit from scratch (which adds the readings one by one)
_REFITS_MAX = 12
_REFITS_BYTES = 64 * 2 ** 20
_REFITS: list = []


def _refitted_gp(data: RegionData, X: np.ndarray, y: np.ndarray):
    """The GP of ``data``'s kernel, grid, noise and prior mean conditioned on exactly (X, y), in
    that order: a remembered GP on a prefix of them is continued by the rest (the evidence's folds
    re-fitted on more readings a few probes later), else a fresh one."""
    from ..gp import GridGP

    m0 = data.level if data.prior_mean is None else data.prior_mean
    ctx = (data.kernel, data.grid.shape, float(data.noise_std), float(m0))
    best = None
    for i, (c, grid, Xe, ye, g) in enumerate(_REFITS):
        k = len(ye)
        if (c[0] is ctx[0] and c[1:] == ctx[1:] and k <= len(y) and (best is None or k > len(_REFITS[best][3]))
                and np.array_equal(Xe, X[:k]) and np.array_equal(ye, y[:k])
                and (grid is data.grid or np.array_equal(grid, data.grid))):
            best = i
    if best is not None:
        _, _, Xe, _, g = _REFITS.pop(best)
        for x, v in zip(X[len(Xe):], y[len(Xe):]):
            g.add(x, v)
    else:
        g = GridGP(data.kernel, data.grid, noise_std=data.noise_std, prior_mean=m0)
        g.reset_data(X, y)
    if not g._train_R:  # a kernel fitted to the readings' spread changes as they grow: no continuing
        _REFITS.append((ctx, data.grid, np.array(X, dtype=float), np.array(y, dtype=float), g))
        while len(_REFITS) > _REFITS_MAX or sum(e[4]._r.V.nbytes for e in _REFITS) > _REFITS_BYTES:
            _REFITS.pop(0)
    return g


@dataclass(frozen=True, eq=False)
class RegionFit:
    """A region model's answer (module docstring): P(inside), the F1-optimal mask, the
    evidence (nats; NaN when not computed), what is open, and the model's name."""

    name: str
    p_inside: np.ndarray
    mask: np.ndarray
    log_evidence: float = math.nan
    open: np.ndarray = field(default_factory=lambda: np.zeros(0))
    expected_f1: float = math.nan


@runtime_checkable
class RegionModel(Protocol):
    """A region model: ``name`` and ``probability(data) -> P(inside) (N,)`` in [0, 1].

    Optional: ``open_weight(data, P) -> (N,)`` (what is still open; default
    :func:`entropy_bits`), ``evidence(data) -> float`` (default
    :func:`label_evidence`), ``probability_at(data, indices) -> (k,)`` (P at some grid
    points only, for the evidence's held-out readings) and ``reads_gp`` (False: P reads
    the readings only, not ``data.mu``/``data.sigma``)."""

    name: str

    def probability(self, data: RegionData) -> np.ndarray:
        """P(inside) (N,) in [0, 1] at every grid point of ``data``."""
        ...


def f1_mask(P: np.ndarray) -> tuple[np.ndarray, float]:
    """The mask of the top-k points by P that maximises the expected F1 ≈ 2 Σ_top P / (k + Σ P),
    and that expected F1. Exact over k for that approximation (sort once, one cumulative sum);
    ties are broken by the lower grid index. All-zero P gives the empty mask (F1 0)."""
    P = np.clip(np.asarray(P, dtype=float), 0.0, 1.0)
    tot = float(P.sum())
    if not tot > 0:
        return np.zeros(len(P), dtype=bool), 0.0
    o = np.argsort(-P, kind="stable")
    c = np.cumsum(P[o])
    k = np.arange(1, len(P) + 1)
    f = 2.0 * c / (k + tot)
    best = int(np.argmax(f))
    mask = np.zeros(len(P), dtype=bool)
    mask[o[: best + 1]] = True
    return mask, float(f[best])


def expected_f1(P: np.ndarray, mask: np.ndarray) -> float:
    """The expected F1 (≈ 2 Σ_mask P / (|mask| + Σ P)) of ``mask`` under P."""
    P = np.asarray(P, dtype=float)
    den = float(mask.sum()) + float(P.sum())
    return 2.0 * float(P[mask].sum()) / den if den > 0 else 1.0


def entropy_bits(P: np.ndarray) -> np.ndarray:
    """Bernoulli entropy of P (bits, in [0, 1])."""
    p = np.clip(np.asarray(P, dtype=float), 1e-12, 1 - 1e-12)
    return -(p * np.log2(p) + (1 - p) * np.log2(1 - p))


#: a label's probability is kept within [LABEL_FLOOR, 1 - LABEL_FLOOR] in the evidence, so a
#: model that is sure and wrong about one reading pays log(0.02) ≈ -3.9 nats, not -inf
LABEL_FLOOR = 0.02


def label_evidence(model: RegionModel, data: RegionData, folds: int = 10) -> float:
    """The cross-validated log-likelihood (nats) of the readings' soft/hard labels under ``model``.

    The readings are dealt into ``folds`` folds (reading i to fold i mod folds: no
    randomness); each fold's labels are scored by P(inside) at their grid points from
    the model fitted without them (:meth:`RegionData.without`; a model with ``reads_gp``
    false reads only the readings, and the GP is not re-fitted for it), floored at
    :data:`LABEL_FLOOR`; with a noisy sensor (:func:`label_odds`) a label is scored by
    q P + (1 − q)(1 − P), q the odds the reading's noise-free value is soft. A model with ``probability_at(data, indices)`` is asked for P at
    the held-out points only. Models are compared on the same readings by this number: it
    rewards calibrated P, not only a good mask. Fewer than 2 readings: 0.
    """
    n = data.gp.n
    if n < 2:
        return 0.0
    soft = data.y >= data.level
    q_soft = label_odds(data)
    idx = np.array([data.nearest_index(x) for x in data.X], dtype=int)
    total = 0.0
    k = min(folds, n)
    at = getattr(model, "probability_at", None)
    for f in range(k):
        drop = (np.arange(n) % k) == f
        d = data.without(drop) if getattr(model, "reads_gp", True) else data.restrict(~drop)
        P = np.asarray(at(d, idx[drop]) if at is not None else model.probability(d)[idx[drop]], dtype=float)
        q = soft[drop] if q_soft is None else q_soft[drop]
        p = q * P + (1.0 - q) * (1.0 - P)
        total += float(np.log(np.clip(p, LABEL_FLOOR, 1.0)).sum())
    return total


#: below this share of the soft/hard contrast the readings' noise is taken as none: each label is
#: what the reading says (a noise-free reading on an edge reads the level itself, and is soft)
NOISY_SHARE: float = 0.02


def label_odds(data: RegionData) -> np.ndarray | None:
    """P(a reading's noise-free value is at or above the level) (n,), Φ((y − h) / σ) with σ the
    readings' noise (``data.noise_std``), when that noise is at least :data:`NOISY_SHARE` of the
    contrast between the classes (median soft and median hard reading); else None (the labels
    are the readings' own). With noise a reading near the level may be of either class, and
    scoring it as sure would make the evidence punish a sharp, right model for the noise."""
    y, h = data.y, data.level
    soft = y >= h
    if not soft.any() or soft.all():
        return None
    c = float(np.median(y[soft]) - np.median(y[~soft]))
    sn = float(data.noise_std)
    if not (c > 0 and sn >= NOISY_SHARE * c):
        return None
    from scipy.special import ndtr

    return ndtr((y - h) / sn)


def fit_region(model: RegionModel, data: RegionData, evidence: bool = False) -> RegionFit:
    """``model``'s :class:`RegionFit` on ``data`` (the evidence only when asked: it re-fits the
    model once per fold)."""
    P = np.clip(np.asarray(model.probability(data), dtype=float), 0.0, 1.0)
    mask, ef1 = f1_mask(P)
    op = model.open_weight(data, P) if hasattr(model, "open_weight") else entropy_bits(P)
    ev = math.nan
    if evidence:
        ev = float(model.evidence(data)) if hasattr(model, "evidence") else label_evidence(model, data)
    return RegionFit(model.name, P, mask, ev, op, ef1)
