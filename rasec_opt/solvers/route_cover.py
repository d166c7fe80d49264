"""Band hypotheses for ``route``'s exploration: where could a band still hide?

A band of the family (at least ``min_band_mm`` = L x W, rotated within
±``max_angle_deg``) contains an L x W rectangle at its own angle, so it has
been hit by a probe once every such smallest rectangle holds one. A
hypothesis is a smallest rectangle (centre on the grid, angle from a fixed
list) inside the workspace less ``margin_mm``; it is *open* while no probe
lies in it and it does not overlap a band already found (a fitted box grown
by ``gap_mm``). The gain of probing a grid point is the number of open
hypotheses it lies in (one FFT convolution per angle, summed in the frequency domain).

Everything here depends on the probe positions only, so the map is rebuilt
identically on a resumed session. Units: mm, degrees.
"""

from __future__ import annotations

import math

import numpy as np

from ..band_family import RING_FAMILY

__all__ = ["Hypotheses"]


def _rect_kernel(L: float, W: float, th: float, h: float, k_max: int | None = None) -> np.ndarray:
    """Grid offsets (2k+1 square, spacing h) lying in an L x W rectangle at angle th (rad); at most
    ``k_max`` spacings out (an offset past the grid links no two of its points: a 20 mm band on a
    0.001 mm grid asked for a 20,847² kernel)."""
    c, s = math.cos(th), math.sin(th)
    r = 0.5 * (L * abs(c) + W * abs(s)), 0.5 * (L * abs(s) + W * abs(c))
    k = math.ceil(max(r) / h)
    if k_max is not None:
        k = min(k, k_max)
    o = np.arange(-k, k + 1) * h
    X, Y = np.meshgrid(o, o)  # row = y
    u, v = c * X + s * Y, -s * X + c * Y
    return ((np.abs(u) <= 0.5 * L + 1e-9) & (np.abs(v) <= 0.5 * W + 1e-9)).astype(float)


class Hypotheses:
    """Open smallest-band placements on a regular grid (see the module docstring)."""

    def __init__(self, grid: np.ndarray, shape: tuple[int, int], spacing_mm: float,
                 min_band_mm: tuple[float, float] = RING_FAMILY.min_band_mm, max_angle_deg: float = RING_FAMILY.max_angle_deg,
                 angle_step_deg: float = 5.0, margin_mm: float = 1.0):
        self.grid = grid
        self.shape = shape
        self.h = float(spacing_mm)
        L, W = min_band_mm
        self.L, self.W = float(L), float(W)
        m = min(float(max_angle_deg), 90.0)   # a band turned by 180° is the same band
        n = max(1, round(2 * m / angle_step_deg))
        deg = np.linspace(-m, m, n + 1) if m > 0 else np.zeros(1)
        self.angles = np.deg2rad(deg[:-1] if m >= 90.0 else deg)   # ±90° once
        lo, hi = grid.min(axis=0) + margin_mm, grid.max(axis=0) - margin_mm
        self.kernels = [_rect_kernel(self.L, self.W, t, self.h, max(shape)) for t in self.angles]
        open_ = []
        for t in self.angles:
            c, s = abs(math.cos(t)), abs(math.sin(t))
            hx, hy = 0.5 * (self.L * c + self.W * s), 0.5 * (self.L * s + self.W * c)
            ok = ((grid[:, 0] - hx >= lo[0] - 1e-9) & (grid[:, 0] + hx <= hi[0] + 1e-9)
                  & (grid[:, 1] - hy >= lo[1] - 1e-9) & (grid[:, 1] + hy <= hi[1] + 1e-9))
            open_.append(ok)
        self.initial = np.array(open_)          # (angles, N) hypotheses that exist at all
        self.open = self.initial.copy()
        self._seen = 0
        self._kf: tuple | None = None  # the kernels' spectra, built on the first gain
        self._ref: float | None = None

    @property
    def total(self) -> int:
        return int(self.initial.sum())

    @property
    def reference_gain(self) -> float:
        """The largest gain of a point before any probe (at least 1): the scale gains are divided by."""
        if self._ref is None:
            self._ref = max(1.0, float(self.gain(self.initial).max()))
        return self._ref

    def _inside(self, p: np.ndarray, t: float, grow: float = 0.0, d: tuple | None = None) -> np.ndarray:
        """Centres (N,) whose rectangle at angle t (grown by ``grow``) contains point p (``d``: the
        grid's offsets from p, (x, y), when known)."""
        if d is None:
            g = self.grid - p
            d = (g[:, 0], g[:, 1])
        dx, dy = d
        c, s = math.cos(t), math.sin(t)
        u, v = c * dx + s * dy, -s * dx + c * dy
        return (np.abs(u) <= 0.5 * self.L + grow + 1e-9) & (np.abs(v) <= 0.5 * self.W + grow + 1e-9)

    def update(self, X: np.ndarray) -> None:
        """Close every hypothesis that holds one of the probes ``X`` (only new rows are read)."""
        if len(X) < self._seen:          # a different history: start over
            self.open = self.initial.copy()
            self._seen = 0
        for p in X[self._seen:]:
            d = self.grid - p
            d = (np.ascontiguousarray(d[:, 0]), np.ascontiguousarray(d[:, 1]))
            for a, t in enumerate(self.angles):
                self.open[a] &= ~self._inside(p, t, d=d)
        self._seen = len(X)

    def open_now(self, box_sd: list[np.ndarray] | None = None, gap_mm: float = 2.0) -> np.ndarray:
        """Open hypotheses (angles, N), also closing those that overlap a found band.

        ``box_sd``: signed distances (N,) of the grid to each fitted box. A
        centre closer than W/2 + ``gap_mm`` to a box is overlapped at every angle.
        """
        op = self.open
        if box_sd:
            near = np.zeros(len(self.grid), dtype=bool)
            for sd in box_sd:
                near |= sd < 0.5 * self.W + gap_mm
            op = op & ~near[None, :]
        return op

    def _spectra(self):
        """The kernels, centred in one (2k+1)² frame, as real FFTs of the linear-convolution size."""
        from scipy import fft  # scipy.fft is light; scipy.signal would import scipy.stats (~1.5 s)

        if self._kf is None:
            ny, nx = self.shape
            k = max(K.shape[0] for K in self.kernels) // 2
            size = (fft.next_fast_len(ny + 2 * k, True), fft.next_fast_len(nx + 2 * k, True))
            pads = [np.pad(K, (k - K.shape[0] // 2,) * 2) for K in self.kernels]
            self._kf = (k, size, [fft.rfft2(P, size) for P in pads])
        return self._kf

    def gain(self, op: np.ndarray) -> np.ndarray:
        """Open hypotheses each grid point lies in (N,), from ``open_now``: per angle, the open
        centres correlated with the rectangle (a sum of 0/1 terms, rounded to the exact count)."""
        from scipy import fft

        ny, nx = self.shape
        k, size, kf = self._spectra()
        acc = None
        for a, F in enumerate(kf):
            m = op[a].reshape(ny, nx)
            if m.any():
                term = fft.rfft2(m.astype(float), size) * F
                acc = term if acc is None else acc + term
        if acc is None:
            return np.zeros(ny * nx)
        g = fft.irfft2(acc, size)[k:k + ny, k:k + nx]
        return np.maximum(np.rint(g), 0.0).ravel()
