"""The estimated region as JSON: a grid mask anyone can re-check without rerunning.

``rasec-opt run --json`` and every episode of ``bench``'s ``episodes.json``
carry a ``"region"`` record::

    {"source": "gp_mean" | "solver",        # what produced the map the mask is read from
     "level": h, "soft_when": "high" | "low",  # the mask is {map >= h} ("high") or {map <= h} ("low")
     "grid": {"x_mm": [x_min, x_max, nx], "y_mm": [y_min, y_max, ny],
              "order": "row-major: index = iy * nx + ix (x fastest)"},
     "mask_rle": [r0, r1, ...],             # estimated region
     "truth_rle": [...] | null,             # the phantom's region {S >= h}, boundary points inside
     "encoding": "run lengths over the grid index, alternating outside/inside, starting outside"}

The grid points are ``np.linspace(x_min, x_max, nx)`` x ``np.linspace(y_min, y_max, ny)``.
:func:`f1_from_record` recomputes precision, recall and F1 from the record alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .inert import shown
from .metrics import prf1

__all__ = ["ORDER", "RegionRecordError", "f1_from_record", "mask_from_record", "region_record", "rle_decode", "rle_encode"]

class RegionRecordError(ValueError):
    """A malformed region record; the message names the key."""


ORDER = "row-major: index = iy * nx + ix (x fastest)"
ENCODING = "run lengths over the grid index, alternating outside/inside, starting outside"


def rle_encode(mask: np.ndarray) -> list[int]:
    """Run lengths of a flat boolean mask, alternating False/True, the first run False
    (0 when the mask starts inside). The runs sum to ``mask.size``."""
    m = np.asarray(mask, dtype=bool).ravel()
    if m.size == 0:
        return []
    change = np.flatnonzero(m[1:] != m[:-1]) + 1
    bounds = np.concatenate([[0], change, [m.size]])
    runs = np.diff(bounds).tolist()
    return ([0] + runs) if m[0] else runs


def rle_decode(runs: list[int], size: int | None = None, key: str = "mask_rle") -> np.ndarray:
    """The flat boolean mask of :func:`rle_encode` (``size`` checks the total; ``key`` names it in errors)."""
    ints = (isinstance(runs, np.ndarray) and runs.dtype.kind in "iu") or (
        isinstance(runs, (list, tuple)) and all(isinstance(a, (int, np.integer)) and not isinstance(a, bool) for a in runs))
    if not ints:
        raise RegionRecordError(f"{key}: expected a list of run lengths (integers), got {str(runs)[:60]}")
    try:
        r = np.asarray(runs, dtype=np.int64)
    except OverflowError:
        raise RegionRecordError(f"{key}: expected run lengths up to the grid's size, got {str(runs)[:60]}") from None
    if r.ndim != 1 or np.any(r < 0):
        raise RegionRecordError(f"{key}: expected non-negative run lengths")
    if size is not None and int(r.sum()) != size:  # before np.repeat: a huge total would not fit in memory
        raise RegionRecordError(f"{key}: runs cover {int(r.sum())} grid points, expected {size}")
    vals = np.arange(len(r)) % 2 == 1
    return np.repeat(vals, r)


def region_record(mask: np.ndarray, axes: tuple[np.ndarray, np.ndarray], level: float, source: str,
                  truth: np.ndarray | None = None, soft_when: str = "high") -> dict[str, Any]:
    """The JSON record of an estimated region on the grid with ``axes`` (xs, ys) in mm;
    ``level`` in the sensor's units (the mask is {map ≥ h}, or {map ≤ h} when soft is low)."""
    xs, ys = (np.asarray(a, dtype=float) for a in axes)
    return {
        "source": source,
        "level": float(level),
        "soft_when": soft_when,
        "grid": {"x_mm": [float(xs[0]), float(xs[-1]), len(xs)],
                 "y_mm": [float(ys[0]), float(ys[-1]), len(ys)], "order": ORDER},
        "mask_rle": rle_encode(mask),
        "truth_rle": None if truth is None else rle_encode(truth),
        "encoding": ENCODING,
    }


def mask_from_record(rec: dict[str, Any], key: str = "mask_rle") -> np.ndarray:
    """The mask (ny x nx, row = y) of a record's ``mask_rle`` (or ``truth_rle``).

    A malformed record raises :class:`RegionRecordError` (a ValueError) naming the key.
    """
    if not isinstance(rec, dict) or not isinstance(rec.get("grid"), dict):
        raise RegionRecordError(f"grid: expected a region record with a grid table, got {str(rec)[:60]}")
    n = []
    for axis in ("x_mm", "y_mm"):
        a = rec["grid"].get(axis)
        if (not isinstance(a, (list, tuple)) or len(a) != 3 or isinstance(a[2], bool)
                or not isinstance(a[2], (int, np.integer)) or a[2] < 1):
            raise RegionRecordError(f"grid.{axis}: expected [min, max, count] with a positive integer count, got {shown(a)}")
        n.append(int(a[2]))
    if rec.get(key) is None:
        what = "null (no phantom): pass truth" if key == "truth_rle" and key in rec else "missing"
        raise RegionRecordError(f"{key}: {what}")
    return rle_decode(rec[key], n[0] * n[1], key).reshape(n[1], n[0])


def f1_from_record(rec: dict[str, Any], truth: np.ndarray | None = None) -> tuple[float, float, float]:
    """Precision, recall, F1 of the record's mask against ``truth`` (default: its ``truth_rle``)."""
    est = mask_from_record(rec)
    tru = mask_from_record(rec, "truth_rle") if truth is None else np.asarray(truth, dtype=bool).reshape(est.shape)
    return prf1(est, tru)
