"""Which readings the box model may trust when a sensor's contacts can fail.

Why: the box model classifies a probe as soft iff y ≥ h. A wrong reading
*inside* the readings' range (a slipped or half contact) then either makes a
false soft cluster in hard tissue or, read as hard inside a real band, stops
the band's box fit. A genuine reading between the two class values is edge
evidence: a probe reads in between only where an edge passes within about a
grid cell of it (a partial contact; on a phantom whose edges lie on the grid
lines, the edge points themselves). So an in-between reading is judged
against the box model fitted to the *confident* readings (nearer a class value):

- *deep*: more than ``near_mm`` inside the extent of a box's confident soft
  probes, where no edge can be: dropped;
- *edge point*: the box's soft probes and it still fit one band-sized box with
  no confident hard probe inside, and a second such reading lies on the same
  side line (within ``line_mm`` in the box's frame: a straight edge) at another
  place (a point pressed twice, a re-probe, makes no line). The box's
  side then goes through it (:func:`~rasec_opt.regions.boxes.fit_box` with
  ``E``), where the plain model put it half-way to the next probe;
- otherwise it is dropped when the confident hard probes around it leave no
  room for a band of the family (``length_mm`` x ``width_mm`` at least, rotated
  within ±``max_angle_deg``, within ``near_mm`` of it, every confident hard
  probe ``clear_mm`` outside: :func:`band_room`). Kept, it is read by the level
  within ``lone_mm`` of a box, as before; farther (*lone*), or when the
  planner's outlier screen cannot vouch for it (``StepState.doubtful``: a wrong
  value there would stretch a box or pull a side in), it is kept out of the box
  fit — not evidence of a band — while the acquisition still checks it.

A lone confident soft probe (near no fitted box) is dropped when no band of the
family can hold it without a confident hard probe inside. Dropped readings are
used by neither the box fit, the map nor the edge pinning.

Reads only the StepState (probes, values, level). Units: mm, degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..acquisition import StepState
from ..band_family import RING_FAMILY, BandFamily
from ..screen import class_values
from .base import RegionData
from .boxes import BoxSettings, box_sd, fit_box, rotate

__all__ = ["TrustTolerances", "band_room", "between_readings", "restrict", "trusted_readings"]


def between_readings(y: np.ndarray, h: float, k_sigma: float = 3.0, min_class: int = 5) -> np.ndarray:
    """Readings more than ``k_sigma`` noise-σ from both class values and between them
    (the robust class values and σ of :func:`~rasec_opt.screen.class_values`, σ at least
    5 % of the contrast); none while a class has fewer than ``min_class`` readings."""
    y = np.asarray(y, dtype=float)
    cv = class_values(y, h, min_class)
    if cv is None:
        return np.zeros(len(y), dtype=bool)
    lam, gam, sig = cv
    sig = max(sig, 0.05 * abs(lam - gam))
    lo, hi = min(lam, gam), max(lam, gam)
    return (y > lo + k_sigma * sig) & (y < hi - k_sigma * sig)


def band_room(z: np.ndarray, H: np.ndarray, family: BandFamily = RING_FAMILY, near_mm: float = 1.0,
              clear_mm: float = 0.3, search: tuple[float, float] = (2.0, 0.5)) -> bool:
    """Whether some box of the smallest band of ``family`` (``length_mm`` x ``width_mm``),
    rotated within ±``max_angle_deg``, lies within ``near_mm`` of point ``z`` (inside it when
    ``near_mm`` < 0: at least that deep) with no point of ``H`` (m x 2, mm) closer than
    ``clear_mm`` to it (``clear_mm`` < 0: no point deeper than that inside it). Placements
    (``search``: ``angle_step_deg``, ``step_mm``): angles on an ``angle_step_deg`` grid, sides on
    a ``step_mm`` grid relative to z (exact for axis-aligned edges on a 1 mm grid)."""
    (length_mm, width_mm), max_angle_deg = family.min_band_mm, family.max_angle_deg
    angle_step_deg, step_mm = search
    z = np.asarray(z, dtype=float)
    H = np.asarray(H, dtype=float).reshape(-1, 2)
    reach = length_mm + width_mm + abs(near_mm) + abs(clear_mm)
    H = H[np.hypot(*(H - z).T) < reach]
    if not len(H):
        return True
    th = np.deg2rad(np.arange(-max_angle_deg, max_angle_deg + 1e-9, angle_step_deg))
    u, v = rotate(H - z, th)                                        # (angles, m)
    a = np.arange(-length_mm - near_mm, near_mm + 1e-9, step_mm)   # lower u side, z at u = 0
    b = np.arange(-width_mm - near_mm, near_mm + 1e-9, step_mm)    # lower v side, z at v = 0
    e = clear_mm
    # hard points inside box (a, a+L) x (b, b+W), grown by e, for every angle and placement
    in_u = (u[:, None, :] > a[None, :, None] - e) & (u[:, None, :] < a[None, :, None] + length_mm + e)
    in_v = (v[:, None, :] > b[None, :, None] - e) & (v[:, None, :] < b[None, :, None] + width_mm + e)
    hit = np.einsum("kam,kbm->kab", in_u.astype(np.uint8), in_v.astype(np.uint8))
    return bool((hit == 0).any())


def restrict(s, keep: np.ndarray, edge_mm: np.ndarray | None = None) -> RegionData:
    """The band model's view of ``s`` (a :class:`~rasec_opt.acquisition.StepState` or
    :class:`~.base.RegionData`) with only the readings ``keep`` (the GP mean and all else
    unchanged; ``s`` is not changed); ``edge_mm``, when given, are points on an edge for the
    box fit. The result is a typed :class:`~.base.RegionData`, never a patched StepState."""
    d = s if isinstance(s, RegionData) else RegionData.from_state(s)
    return d.restrict(np.asarray(keep, dtype=bool), edge_mm)


@dataclass(frozen=True)
class TrustTolerances:
    """How :func:`trusted_readings` judges: ``near_mm`` (deep inside / near a box), ``clear_mm``
    (a band's room clears the hard probes by it), ``k_sigma`` (in-between readings are this many
    noise-σ from both class values), ``lone_mm`` (farther from every box: a lone reading) and
    ``line_mm`` (two edge points on one side line). Millimetres."""

    near_mm: float = 1.0
    clear_mm: float = 0.3
    k_sigma: float = 3.0
    lone_mm: float = 3.0
    line_mm: float = 0.5


def trusted_readings(s: StepState, fit, family: BandFamily = RING_FAMILY,
                     tol: TrustTolerances = TrustTolerances()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(keep, edge, aside) over ``s.gp``'s readings: which the box model may use, which of
    them are edge points of a fitted box (in-between readings a box's side may pin through),
    and which the box fit sets aside: the edge points and the in-between readings farther
    than ``lone_mm`` from every box (a lone one; the acquisition still checks it, by the
    level). Module docstring.

    ``fit(state) -> (region, fits)`` is the box model (fits: ``(theta, box, margin) | None``);
    ``family`` the band family it assumes.
    """
    near_mm, clear_mm, k_sigma, lone_mm, line_mm = tol.near_mm, tol.clear_mm, tol.k_sigma, tol.lone_mm, tol.line_mm
    max_angle_deg, max_band_mm = family.max_angle_deg, family.max_band_mm
    X, y, h = s.gp.X, s.gp.y, s.level
    keep = np.ones(len(y), dtype=bool)
    mid = between_readings(y, h, k_sigma)
    if not len(y):
        return keep, mid, mid
    conf = ~mid
    _, fits = fit(restrict(s, conf))
    fits = [f for f in fits if f is not None]
    soft_c = conf & (y >= h)
    hard_c = X[conf & (y < h)]
    S = X[soft_c]
    edge = np.zeros(len(y), dtype=bool)
    deep = np.zeros(len(y), dtype=bool)
    near_box = np.zeros(len(y), dtype=bool)
    L, W = max_band_mm
    for t, box, _ in fits:
        near_box |= box_sd(X, t, box) <= near_mm
        mine = S[box_sd(S, t, box) <= 0]
        if len(mine) < 2:
            continue
        (us, vs), (uz, vz) = rotate(mine, np.array([t])), rotate(X, np.array([t]))
        us, vs, uz, vz = us[0], vs[0], uz[0], vz[0]
        deep |= mid & ((uz > us.min() + near_mm) & (uz < us.max() - near_mm)
                       & (vz > vs.min() + near_mm) & (vz < vs.max() - near_mm))
        cand = np.zeros(len(y), dtype=bool)
        for i in np.flatnonzero(mid & ~deep & ~edge):
            g = fit_box(np.vstack([mine, X[i]]), hard_c, BoxSettings(1.0, open_mm=0.0), max_angle_deg)
            if g is not None:
                u0, u1, v0, v1 = g[1]
                cand[i] = max(u1 - u0, v1 - v0) <= L + 2.0 and min(u1 - u0, v1 - v0) <= W + 2.0
        if cand.any():   # a straight edge: another candidate on the same side line, at another place
            c = np.flatnonzero(cand)
            du = np.abs(uz[c][:, None] - uz[c][None, :]) <= line_mm
            dv = np.abs(vz[c][:, None] - vz[c][None, :]) <= line_mm
            cand[c] = (du ^ dv).any(1)   # both: one place (a point pressed again), no line
        edge |= cand
    keep[deep] = False
    for i in np.flatnonzero(mid & ~deep & ~edge):
        keep[i] = band_room(X[i], hard_c, family, near_mm, clear_mm)
    for i in np.flatnonzero(soft_c & ~near_box):   # a lone confident soft probe
        keep[i] = band_room(X[i], hard_c, family, -0.0, -0.5)
    by_box = np.zeros(len(y), dtype=bool)    # near a box but not its edge: read by the level
    for t, box, _ in fits:
        by_box |= box_sd(X, t, box) <= lone_mm
    aside = ~by_box | edge
    doubt = getattr(s, "doubtful", None)
    if doubt is not None:   # a reading the planner's screen cannot vouch for is no class, near a box too
        aside |= np.asarray(doubt, dtype=bool)
    mid &= aside
    return keep, edge, mid

