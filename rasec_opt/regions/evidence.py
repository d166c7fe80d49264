"""The evidence chooses the model: a map that weighs region models by how well they explain the readings.

Bayesian model averaging: each model's weight is ∝ exp(E / T), E its
cross-validated label evidence (:func:`~.base.label_evidence`, nats; a
model's own ``evidence(data)`` when it has one) and T the ``temperature``
(1: plain BMA; by default :data:`DEFAULT_TEMPERATURE`, measured); P(inside) is the weighted mean of the models' P, and the map
is the F1-optimal mask of that mean (:func:`~.base.f1_mask`). Bands are then
mapped as bands and a disc as a disc, with nothing set by hand: on band
layouts the band posterior explains the held-out labels best, on discs, arcs
and unions (where no band fits, or the band prior is sure and wrong) a
shape-agnostic model does.

A model whose evidence is NaN or infinite (a failed fit, a degenerate
posterior) is dropped from the average, and the reason recorded
(:attr:`EvidenceFit.dropped`); it is never silently weighted. When every
model is dropped the first model's own P is the map, and that is recorded too.

Planners call :func:`evidence_estimate` with a step (``Planner.state()``), or
:meth:`EvidenceMap.fit` with a :class:`~.base.RegionData`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..inert import shown
from .base import RegionData, RegionModel, entropy_bits, f1_mask, label_evidence
from .gp_level import level_probability

if TYPE_CHECKING:
    from ..acquisition import StepState

__all__ = ["DEFAULT_TEMPERATURE", "EvidenceFit", "EvidenceMap", "default_models", "evidence_estimate"]

#: the weights' temperature by default: the evidence of a few dozen readings is noisy (one
#: held-out label near an edge moves it by several nats), so plain averaging (T = 1) is nearly a
#: hard switch; T = 10 averaged better in the measurements of docs/results.md ("Region models")
DEFAULT_TEMPERATURE: float = 10.0


@dataclass(frozen=True, eq=False)
class EvidenceFit:
    """The evidence-weighted map: P(inside) (N,), its F1-optimal ``mask`` and expected F1, each
    model's ``evidence`` (nats) and ``weights`` (sum 1 over the kept models), the models
    ``dropped`` with the reason, what is ``open`` (entropy of P, bits) and the ``winner``
    (the model with the largest weight)."""

    p_inside: np.ndarray
    mask: np.ndarray
    expected_f1: float
    evidence: dict[str, float]
    weights: dict[str, float]
    dropped: dict[str, str] = field(default_factory=dict)
    open: np.ndarray = field(default_factory=lambda: np.zeros(0))
    winner: str = ""


def default_models() -> tuple[RegionModel, ...]:
    """The models the evidence map weighs by default: the band family at any angle (the route's
    settings) and the background-prior GP. The GP level set of the planner's own GP is left out:
    its P is 1/2 wherever nobody probed (its prior mean is the level), so its held-out labels
    look no worse than a confident model's near misses while its F1-optimal mask swallows the
    unexplored patch; with it in the average the map was worse on discs, arcs and unions
    (docs/results.md, "Region models")."""
    from ..band_family import BandFamily
    from .background_gp import BackgroundGP
    from .band_model import BandModel, BoxSettings
    from .band_region import BandPrior

    band = BandModel(BandFamily.symmetric(45.0), BoxSettings(min_soft=1, merge_mm=6.0, split=True), complete=True,
                     prior_angle=True, near_level=0.25, posterior=True, prior=BandPrior(band_rate=2.0),
                     name="bands")
    return (band, BackgroundGP())


def evidence_estimate(state: StepState | RegionData, models: tuple | None = None, temperature: float = DEFAULT_TEMPERATURE) -> EvidenceFit:
    """The evidence-weighted map of a step (a :class:`~rasec_opt.acquisition.StepState`, e.g.
    ``Planner.state()``): :meth:`EvidenceMap.fit` of its :class:`~.base.RegionData` over
    ``models`` (default :func:`default_models`). The function a planner's estimate calls."""
    m = EvidenceMap(models if models is not None else default_models(), temperature=temperature)
    return m.fit(state if isinstance(state, RegionData) else RegionData.from_state(state))


@dataclass(frozen=True)
class EvidenceMap:
    """Bayesian model averaging over ``models`` (module docstring); ``temperature`` T > 0
    tempers the weights (∝ exp(E / T)); ``folds`` the evidence's cross-validation folds."""

    models: tuple = field(default_factory=default_models)
    temperature: float = DEFAULT_TEMPERATURE
    folds: int = 10
    name: str = "evidence"

    def __post_init__(self):
        if not (self.temperature > 0 and math.isfinite(self.temperature)):
            raise ValueError(f"temperature: expected a finite number > 0, got {shown(self.temperature)}")
        if not self.models:
            raise ValueError("models: expected at least one region model")

    def evidence(self, model: RegionModel, data: RegionData) -> float:
        """``model``'s evidence on ``data`` (nats): its own ``evidence`` method, else the
        cross-validated label evidence over :attr:`folds` folds."""
        if hasattr(model, "evidence"):
            return float(model.evidence(data))
        return label_evidence(model, data, self.folds)

    def fit(self, data: RegionData, evidence: dict[str, float] | None = None,
            failures: dict[str, str] | None = None) -> EvidenceFit:
        """Every model's P and evidence on ``data``, and their weighted map. ``evidence``: the
        models' evidence (nats, by name) computed before, e.g. on fewer readings
        (:meth:`evidence_of`), instead of on ``data``; a model missing from it is dropped;
        ``failures``: why a model's evidence there is missing or NaN (:meth:`evidence_of`),
        the reason recorded for dropping it."""
        Ps, ev, dropped = {}, {}, {}
        failures = failures or {}
        for m in self.models:
            try:
                P = np.clip(np.asarray(m.probability(data), dtype=float), 0.0, 1.0)
                e = self.evidence(m, data) if evidence is None else float(evidence.get(m.name, math.nan))
            except _FIT_ERRORS as exc:
                dropped[m.name] = _failed(exc)
                continue
            ev[m.name] = e
            if m.name in failures and not math.isfinite(e):
                dropped[m.name] = failures[m.name]
            elif evidence is not None and m.name not in evidence:
                dropped[m.name] = "no evidence given for it"
            elif not math.isfinite(e):
                dropped[m.name] = f"evidence is {e!r} (not finite)"
            elif not np.isfinite(P).all():
                dropped[m.name] = "P(inside) is not finite everywhere"
            else:
                Ps[m.name] = P
        if not Ps:
            P = _fallback_probability(self.models[0], data)
            dropped.setdefault(self.models[0].name, "every model dropped")
            mask, f1 = f1_mask(P)
            return EvidenceFit(P, mask, f1, ev, {}, dropped, entropy_bits(P), "")
        names = list(Ps)
        E = np.array([ev[n] for n in names]) / self.temperature
        w = np.exp(E - E.max())
        w /= w.sum()
        P = sum(wi * Ps[n] for wi, n in zip(w, names))
        mask, f1 = f1_mask(P)
        weights = {n: float(wi) for n, wi in zip(names, w)}
        return EvidenceFit(P, mask, f1, ev, weights, dropped, entropy_bits(P), names[int(np.argmax(w))])

    def evidence_of(self, data: RegionData, failures: dict[str, str] | None = None) -> dict[str, float]:
        """Every model's evidence on ``data`` (nats, by name; NaN where the fit failed): what
        :meth:`fit` weighs by, to compute once and reuse while the readings grow. ``failures``:
        a dict that is given, for every failed fit, the reason (the error's type and text)."""
        out = {}
        for m in self.models:
            try:
                out[m.name] = self.evidence(m, data)
            except _FIT_ERRORS as exc:
                out[m.name] = math.nan
                if failures is not None:
                    failures[m.name] = _failed(exc)
        return out

    def probability(self, data: RegionData) -> np.ndarray:
        """The weighted P(inside) (so the map is itself a region model)."""
        return self.fit(data).p_inside


#: the errors a model's fit may fail with on readings it cannot explain (it is then dropped, with the reason)
_FIT_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError)


def _failed(exc: BaseException) -> str:
    """The reason a model whose fit raised ``exc`` is dropped."""
    return f"fit failed: {type(exc).__name__}: {exc}"


def _fallback_probability(model: RegionModel, data: RegionData) -> np.ndarray:
    """P(inside) (N,) when every model was dropped: ``model``'s P where it is finite, else the
    planner's own GP level set (``data.mu``, ``data.sigma``), which needs no fit."""
    try:
        P = np.asarray(model.probability(data), dtype=float)
    except _FIT_ERRORS:
        P = np.full(len(data.grid), math.nan)
    if P.shape != (len(data.grid),):
        P = np.full(len(data.grid), math.nan)
    gp = level_probability(data.mu, data.sigma, data.level)
    return np.clip(np.where(np.isfinite(P), P, gp), 0.0, 1.0)
