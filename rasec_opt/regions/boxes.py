"""Rotated boxes: the geometry shared by the box-model solvers (``bands``, ``lattice``).

Angles in radians inside this module (they come from a degree grid);
points and box extents in mm. A box is ``(u0, u1, v0, v1)`` in the frame
rotated by ``theta``: u along the box, v across it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BoxSettings", "box_sd", "fit_box", "in_box", "pull_back", "rotate"]


@dataclass(frozen=True)
class BoxSettings:
    """How boxes are fitted (:func:`fit_box`, :func:`~rasec_opt.regions.band_fit.band_estimate`): the
    angle search step (deg), the soft-min temperature, open side and margin cap (mm), the compactness
    weight, the soft probes a cluster needs, the merge distance (mm; 0: no merging) and splitting
    (:func:`~rasec_opt.regions.band_fit.split_cluster`). :func:`fit_box` reads the first five."""

    angle_step_deg: float = 0.5
    tau_mm: float = 0.3
    open_mm: float = 1.0
    cap_mm: float = 1.0
    area_weight: float = 0.05
    min_soft: int = 2
    merge_mm: float = 0.0
    split: bool = False


def rotate(P: np.ndarray, th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u, v coordinates (len(th) x n) of points P in frames rotated by th (rad)."""
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    return c * P[:, 0] + s * P[:, 1], -s * P[:, 0] + c * P[:, 1]


def fit_box(S: np.ndarray, H: np.ndarray, settings: BoxSettings = BoxSettings(), max_angle_deg: float = 90.0,
            E: np.ndarray | None = None, max_side_mm: float = 37.0):
    """Max-margin rotated box around soft points ``S`` (k x 2) excluding ``H`` (m x 2).

    ``settings``: the angle step (deg), soft-min temperature, open side and
    margin cap (mm) and compactness weight of the fit; ``max_angle_deg``: the
    box angle's prior (±, mod 90°; 90: any angle).

    Returns ``(theta_rad, (u0, u1, v0, v1), margin_mm)`` or ``None`` when no angle
    keeps every point of H out of the soft bounding box (margin < 0).
    ``E`` (e x 2): points on an edge (readings between the classes). A side with
    points of E in its slab beyond the soft points, nearer than every point of H
    there and within ``max_side_mm`` of the opposite soft extent, goes through the
    nearest of them instead of half-way to H. The angle is chosen with E among the
    constraints (an edge point lies outside the band's soft points), unless no box
    then fits.
    """
    if E is not None and len(E):
        HE = np.vstack([H.reshape(-1, 2), E])
        fit = fit_box(S, HE, settings, max_angle_deg)
        if fit is None:
            fit = fit_box(S, H, settings, max_angle_deg)
        if fit is None:
            return None
        t, box, m = fit
        box = list(box)
        (uS, vS), (ue, ve) = rotate(S, np.array([t])), rotate(E, np.array([t]))
        _edge_sides(box, ue, ve, *(rotate(H, np.array([t])) if len(H) else (None, None)),
                    (uS.min(), uS.max(), vS.min(), vS.max()), max_side_mm)
        return t, tuple(box), m
    angle_step_deg, tau_mm, open_mm = settings.angle_step_deg, settings.tau_mm, settings.open_mm
    cap_mm, area_weight = settings.cap_mm, settings.area_weight
    a = np.arange(-90.0, 90.0, angle_step_deg)
    if max_angle_deg < 90.0:  # the prior: bands rotated at most ±max_angle_deg (mod 90°)
        a = a[(np.abs(a) <= max_angle_deg + 1e-9) | (np.abs(np.abs(a) - 90.0) <= max_angle_deg + 1e-9)]
    th = np.deg2rad(a)
    us, vs = rotate(S, th)
    umin, umax, vmin, vmax = us.min(1), us.max(1), vs.min(1), vs.max(1)
    if len(H):
        uh, vh = rotate(H, th)
        m = np.maximum(np.maximum(np.maximum(uh - umax[:, None], umin[:, None] - uh), vh - vmax[:, None]), vmin[:, None] - vh)
        mmin = m.min(1)
        z = -np.minimum(m, cap_mm) / tau_mm
        zmax = z.max(1, keepdims=True)
        soft = -tau_mm * (zmax[:, 0] + np.log(np.exp(z - zmax).sum(1)))
        # small preference for compact boxes breaks plateaus
        soft = soft - area_weight * (umax - umin) * (vmax - vmin) / 100.0
        ok = mmin > 0
        if not ok.any():
            return None
        soft = np.where(ok, soft, -np.inf)
        j = int(np.argmax(soft))
    else:
        j = int(np.argmin((umax - umin) * (vmax - vmin)))
        mmin = np.full(len(th), np.inf)
    t = float(th[j])
    u0, u1, v0, v1 = float(umin[j]), float(umax[j]), float(vmin[j]), float(vmax[j])
    box = [u0 - open_mm, u1 + open_mm, v0 - open_mm, v1 + open_mm]
    if len(H):
        uh, vh = uh[j], vh[j]
        eps = 1e-6
        inv = (vh >= v0 - eps) & (vh <= v1 + eps)
        inu = (uh >= u0 - eps) & (uh <= u1 + eps)
        if np.any(inv & (uh > u1)):
            box[1] = 0.5 * (u1 + uh[inv & (uh > u1)].min())
        if np.any(inv & (uh < u0)):
            box[0] = 0.5 * (u0 + uh[inv & (uh < u0)].max())
        if np.any(inu & (vh > v1)):
            box[3] = 0.5 * (v1 + vh[inu & (vh > v1)].min())
        if np.any(inu & (vh < v0)):
            box[2] = 0.5 * (v0 + vh[inu & (vh < v0)].max())
        pull_back(box, uh, vh, u0, u1, v0, v1)  # repair: constraints still inside (corners)
    return t, tuple(box), float(mmin[j])


def _edge_sides(box: list, ue, ve, uh, vh, extent, max_side_mm) -> None:
    """Move each side of ``box`` (in place) onto the nearest edge point beyond it (see fit_box);
    ``extent``: the soft points' ``(u0, u1, v0, v1)`` (mm)."""
    u0, u1, v0, v1 = extent
    ue, ve = ue[0], ve[0]
    uh = np.zeros(0) if uh is None else uh[0]
    vh = np.zeros(0) if vh is None else vh[0]
    eps = 1e-6
    for side, (pe, qe, ph, qh, lo, hi, inner, sign) in enumerate((
            (ue, ve, uh, vh, v0, v1, u0, -1), (ue, ve, uh, vh, v0, v1, u1, 1),
            (ve, ue, vh, uh, u0, u1, v0, -1), (ve, ue, vh, uh, u0, u1, v1, 1))):
        e = sign * (pe - inner)
        ok = (qe >= lo - eps) & (qe <= hi + eps) & (e > 0)
        if not ok.any():
            continue
        far = inner - sign * (u1 - u0 if side < 2 else v1 - v0)
        ok &= sign * (pe - far) <= max_side_mm
        hh = (qh >= lo - eps) & (qh <= hi + eps) & (sign * (ph - inner) > 0)
        if hh.any():
            ok &= e < (sign * (ph[hh] - inner)).min()
        if ok.any():
            box[side] = inner + sign * float(e[ok].min())


def pull_back(box: list, u: np.ndarray, v: np.ndarray, u0: float, u1: float, v0: float, v1: float) -> None:
    """Move sides of ``box`` (u-, u+, v-, v+; mm, in place) so no constraint point (u, v) stays inside.

    A point inside pulls the side it is furthest beyond the soft probes' extent
    (``u0..u1`` x ``v0..v1``) half-way back to it; four rounds at most, so a
    point on no side beyond the extent is left where it is.
    """
    for _ in range(4):
        inside = (u > box[0]) & (u < box[1]) & (v > box[2]) & (v < box[3])
        if not inside.any():
            break
        for q in np.flatnonzero(inside):
            cand = [(u[q] - u1, 1), (u0 - u[q], 0), (v[q] - v1, 3), (v0 - v[q], 2)]
            d, side = max(cand)
            if d <= 0:
                continue
            if side == 1:
                box[1] = min(box[1], 0.5 * (u1 + u[q]))
            elif side == 0:
                box[0] = max(box[0], 0.5 * (u0 + u[q]))
            elif side == 3:
                box[3] = min(box[3], 0.5 * (v1 + v[q]))
            else:
                box[2] = max(box[2], 0.5 * (v0 + v[q]))


def box_sd(G: np.ndarray, t: float, box) -> np.ndarray:
    """Signed distance (mm) of grid points to the rotated box (negative inside)."""
    u, v = rotate(G, np.array([t]))
    u, v = u[0], v[0]
    cu, cv = 0.5 * (box[0] + box[1]), 0.5 * (box[2] + box[3])
    hu, hv = 0.5 * (box[1] - box[0]), 0.5 * (box[3] - box[2])
    qu, qv = np.abs(u - cu) - hu, np.abs(v - cv) - hv
    out = np.hypot(np.maximum(qu, 0), np.maximum(qv, 0))
    return out + np.minimum(np.maximum(qu, qv), 0.0)


def in_box(G: np.ndarray, t: float, box, tol_mm: float = 1e-9) -> np.ndarray:
    u, v = rotate(G, np.array([t]))
    u, v = u[0], v[0]
    e = tol_mm
    return (u >= box[0] - e) & (u <= box[1] + e) & (v >= box[2] - e) & (v <= box[3] + e)
