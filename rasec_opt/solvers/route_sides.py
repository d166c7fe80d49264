"""The open sides of the bands ``route`` has found: where a found band may still extend.

``route`` explores a found band's sides before it pins them: a side whose open
interval (from the band's outermost soft probe to the nearest probe that bounds
it, or the family's largest band) is wider than a threshold is worth a probe
half-way into it. Units: mm.
"""

from __future__ import annotations

import math

import numpy as np

from ..acquisition import StepState
from ..band_family import RING_FAMILY
from ..regions.boxes import rotate

__all__ = ["open_sides"]


def open_sides(s: StepState, fits, ext_mm: float, max_band_mm=RING_FAMILY.max_band_mm, min_band_mm=RING_FAMILY.min_band_mm) -> np.ndarray:
    """Value (N,) of probing half-way into each fitted side's open interval wider than ``ext_mm``.

    For a side of a fitted box, the interval runs from the outermost soft probe
    of the box to the nearest hard probe beyond it in the side's slab, or up
    to the largest band of the family when there is none; a probe already on
    the interval's middle line that is not the box's own (a soft probe fitted to
    a box of its own, an in-between reading) halves it, so a side is bisected and
    its middle line never walked probe by probe. Grid points within
    1 mm of the interval's middle line, along the side, are worth the interval's
    area over the smallest band's (the units of the hypotheses' gain).
    """
    X, y, h, G = s.gp.X, s.gp.y, s.level, s.grid
    out = np.zeros(len(G))
    if not fits:
        return out
    soft = y >= h
    hard = ~soft
    area0 = min_band_mm[0] * min_band_mm[1]
    e = 1e-6
    for f in fits:
        if f is None:
            continue
        t, box = f[0], f[1]
        ux, vx = (a[0] for a in rotate(X, np.array([t])))
        ug, vg = (a[0] for a in rotate(G, np.array([t])))
        mine = soft & (ux >= box[0] - e) & (ux <= box[1] + e) & (vx >= box[2] - e) & (vx <= box[3] + e)
        if not mine.any():
            continue
        us0, us1, vs0, vs1 = ux[mine].min(), ux[mine].max(), vx[mine].min(), vx[mine].max()
        long_u = (us1 - us0) >= (vs1 - vs0)
        Lmax, Wmax = max_band_mm
        room_u = (Lmax if long_u else Wmax) - (us1 - us0)
        room_v = (Wmax if long_u else Lmax) - (vs1 - vs0)
        sides = ((ux, ug, +1.0, us1, vx, vg, vs0, vs1, room_u), (ux, ug, -1.0, us0, vx, vg, vs0, vs1, room_u),
                 (vx, vg, +1.0, vs1, ux, ug, us0, us1, room_v), (vx, vg, -1.0, vs0, ux, ug, us0, us1, room_v))
        for nX, nG, sg, ext, aX, aG, lo, hi, room in sides:
            beyond = (aX >= lo - e) & (aX <= hi + e) & (sg * (nX - ext) > 0)
            inslab = hard & beyond
            w = float((sg * (nX[inslab] - ext)).min()) if inslab.any() else math.inf
            w = min(w, room + 1.0)
            # a probe already made on the middle line that is not the box's own (another box's soft
            # probe, an in-between reading) bounds the interval too: bisect it, never walk the line
            others = beyond & ~mine
            while w > ext_mm:
                on = others & (np.abs(nX - (ext + sg * 0.5 * w)) <= 1.0 + e)
                nearer = float((sg * (nX[on] - ext)).min()) if on.any() else math.inf
                if nearer >= w:
                    break
                w = nearer
            if w <= ext_mm:
                continue
            target = ext + sg * 0.5 * w
            near = (np.abs(nG - target) <= 1.0) & (aG >= lo - 0.5) & (aG <= hi + 0.5)
            val = w * max(hi - lo, 1.0) / area0
            out = np.where(near & ~s.probed, np.maximum(out, val), out)
    return out
