"""A recorded session, offline: the map and the incision from probes already made.

``rasec-opt estimate READINGS.csv`` and :meth:`Planner.from_readings
<rasec_opt.planner.Planner.from_readings>` tell a planner the recorded probes
(in order, no asks); this module turns that planner into the same result,
summary and JSON that ``rasec-opt run`` gives at the end of an episode. With
a phantom in the problem, precision / recall / F1 are reported against it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .episode import EpisodeResult
from .incision import Incision
from .metrics import prf1
from .planner import Planner

__all__ = ["estimate_json", "incision_summary", "recorded_result", "summary_lines"]


def recorded_result(planner: Planner) -> EpisodeResult:
    """An :class:`EpisodeResult` of the probes a planner was told (metrics only at the end)."""
    p = planner.problem
    steps = planner.steps
    T = len(steps)
    nan = np.full(T, np.nan)
    P, R, F, FI = nan.copy(), nan.copy(), nan.copy(), nan.copy()
    if p.phantom is not None and T:
        mask = planner.region_mask()
        P[-1], R[-1], F[-1] = prf1(mask, p.truth_mask)
        FI[-1] = prf1(mask, p.truth_mask, where=p.interior_mask)[2]
    d = np.array([s.travel_mm for s in steps])
    r = np.array([s.rotation_deg for s in steps])
    est = planner.estimate()
    joints = np.array([s.joints_deg for s in steps]) if steps and steps[0].joints_deg is not None else None
    return EpisodeResult(
        problem=p.name, solver=planner.solver_name, seed=planner.seed, probes=planner.probes,
        precision=P, recall=R, f1=F, f1_interior=FI,
        travel_mm=np.cumsum(d), rotation_deg=np.cumsum(r), step_travel_mm=d, step_rotation_deg=r,
        step_ms=nan.copy(), feasible=np.ones(T, dtype=bool), fallback=np.zeros(T, dtype=bool),
        violations=planner.violations(), level=est.level, estimate=est, planner=planner,
        joints_deg=joints, diagnostics=[s.proposal for s in steps],
    )


def incision_summary(incision: Incision) -> str:
    """The one-line incision recommendation printed by ``run`` and ``estimate``."""
    best = incision.best
    if best is None:
        return f"incision: none recommended ({incision.reason})"
    return (f"incision: cut at ({best.cut_mm[0]:.1f}, {best.cut_mm[1]:.1f}) mm in zone {best.rank} "
            f"(area {best.area_mm2:.0f} mm², {best.length_mm:.0f} x {best.width_mm:.0f} mm, "
            f"P(soft) {best.cut_confidence:.2f}); {len(incision.zones)} zone(s)")


def summary_lines(res: EpisodeResult, source: str) -> list[str]:
    """What ``rasec-opt estimate`` prints (the end-of-episode part of ``run``'s summary)."""
    planner = res.planner
    p = planner.problem
    f = res.final
    v = res.violations
    lines = [(f"{p.name} · estimate from {len(res.probes)} recorded probes ({source}) · estimator "
              f"{planner.solver_name} · soft reads {planner.soft_when}")]
    if p.phantom is not None:
        lines.append(f"  precision {f['precision']:.3f}  recall {f['recall']:.3f}  F1 {f['f1']:.3f}  "
                     f"(interior F1 {f['f1_interior']:.3f})")
    lines.append(f"  travel {f['travel_mm']:.1f} mm  base rotation {f['rotation_deg']:.2f} deg (in the recorded order)")
    lim = f"M = {p.constraints.max_step_mm:g} mm, N = {p.constraints.max_base_rotation_deg:g} deg"
    lines.append(f"  limits {lim}: {v['steps']} violating steps (worst +{v['worst_step_excess_mm']:.2f} mm, "
                 f"+{v['worst_rotation_excess_deg']:.2f} deg)")
    out = planner.left_out
    if len(out):
        lines.append(f"  readings left out of the map (outlier screen): {len(out)} (probes "
                     + ", ".join(str(int(i) + 1) for i in out[:12]) + (" …)" if len(out) > 12 else ")"))
    lines.append(f"  level {res.level:.4g}  " + incision_summary(res.estimate.incision))
    return lines


def model_json(planner: Planner, level: float) -> dict[str, Any]:
    """The ``"model"`` block of the run and estimate JSON: kernel, parameters, noise, prior mean, level, polarity."""
    p = planner.problem
    return {
        "kernel": p.model.kernel,
        "params": p.kernel().params(),
        "noise_std": p.model.noise_std,
        "prior_mean": planner.prior_mean,
        "level": float(level),
        "soft_when": planner.soft_when,
        "level_mode": p.model.level if isinstance(p.model.level, str) else "number",
        "outliers": p.model.outliers,
    }


def estimate_json(res: EpisodeResult, readings: str) -> dict[str, Any]:
    """The JSON of ``rasec-opt estimate``: ``run``'s end-of-episode keys, and the map itself."""
    planner = res.planner
    p = planner.problem
    est = res.estimate
    xs, ys = p.workspace.axes
    fin = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in res.final.items()}
    return {
        "problem": p.name,
        "readings": readings,
        "solver": planner.solver_name,
        **fin,
        "probes": [[s.point_mm[0], s.point_mm[1], s.value] for s in planner.steps],
        "left_out": [int(i) for i in planner.left_out],
        "model": model_json(planner, est.level),
        "robot": p.robot_config.model,
        **p.constraints.to_json(),
        "violations": res.violations,
        "incision": est.incision.to_dict(),
        "map": {
            "x_mm": [float(a) for a in xs],
            "y_mm": [float(a) for a in ys],
            "mu": est.image().tolist(),
            "sigma": est.image(est.sigma).tolist(),
            "p_soft": est.image(est.p_soft).tolist(),
            "soft": est.image(est.mask).astype(bool).tolist(),
        },
    }
