"""Exact expected variance reduction of one probe, for every grid point at once.

A probe at grid point x (noise σ_n²) lowers the grid's total variance by

    EVR(x) = Σᵢ Cov(xᵢ, x)² / (Var(x) + σ_n²),

with Cov the posterior covariance. With ``V = L⁻¹ K(X, G)`` (the GP's grid
rows) the posterior covariance is ``K(G, G) − VᵀV``, so the numerator is the
diagonal of its square,

    S(x) = Σᵢ k(xᵢ, x)² − 2 Σⱼ Vⱼ(x) (K Vⱼ)(x) + Σⱼ Vⱼ(x) (V Vᵀ V)ⱼ(x).

On a regular grid (every problem's workspace grid) ``K`` is a convolution
with the kernel's image on the grid offsets, so ``K Vⱼ`` and ``Σᵢ k²`` are
FFT convolutions: O(n·N log N) per step for all N points, no N x N matrix.
Any other grid falls back to the dense formula in blocks of columns,
O(N²·n). Both are exact up to rounding (checked against the brute-force
posterior covariance in the tests); nothing is left unscored.
"""

from __future__ import annotations

import numpy as np
from scipy import fft

__all__ = ["covariance_row_norms", "regular_grid_shape"]

_BLOCK = 512


def regular_grid_shape(grid_mm: np.ndarray, rtol: float = 1e-9) -> tuple[int, int, float, float] | None:
    """``(ny, nx, dy_mm, dx_mm)`` when the (N, 2) grid is a full row-major lattice
    (index = iy·nx + ix, x fastest, uniform spacing per axis), else ``None``."""
    g = np.asarray(grid_mm, dtype=float)
    N = len(g)
    if N < 2:
        return None
    nx = int(np.argmax(g[:, 1] != g[0, 1])) if np.any(g[:, 1] != g[0, 1]) else N
    if nx < 1 or N % nx:
        return None
    ny = N // nx
    xs, ys = g[:nx, 0], g[::nx, 1]
    dx = float(xs[1] - xs[0]) if nx > 1 else 1.0
    dy = float(ys[1] - ys[0]) if ny > 1 else 1.0
    if dx <= 0 or dy <= 0:
        return None
    X, Y = np.meshgrid(xs[0] + dx * np.arange(nx), ys[0] + dy * np.arange(ny))
    tol = rtol * max(1.0, float(np.abs(g).max()))
    if not (np.allclose(g[:, 0], X.ravel(), rtol=0, atol=tol) and np.allclose(g[:, 1], Y.ravel(), rtol=0, atol=tol)):
        return None
    return ny, nx, dy, dx


def _conv_same(img: np.ndarray, kimg_f: np.ndarray, shape_f: tuple[int, int], ny: int, nx: int) -> np.ndarray:
    """``Σ_j img[..., j] k(x − x_j)`` on the grid: linear convolution, central part."""
    out = fft.irfft2(fft.rfft2(img, s=shape_f) * kimg_f, s=shape_f)
    return out[..., ny - 1: 2 * ny - 1, nx - 1: 2 * nx - 1]


def covariance_row_norms(kernel, grid_mm: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``S(x) = Σᵢ Cov(xᵢ, x)²`` for every grid point x (N,), exact.

    ``kernel`` is the GP's (isotropic) kernel, ``V`` its grid rows ``L⁻¹ K(X, G)`` (n x N).
    """
    G = np.asarray(grid_mm, dtype=float)
    V = np.asarray(V, dtype=np.float64)
    reg = regular_grid_shape(G)
    if reg is None:
        return _dense(kernel, G, V)
    ny, nx, dy, dx = reg
    oy = dy * np.arange(-(ny - 1), ny)
    ox = dx * np.arange(-(nx - 1), nx)
    kimg = np.asarray(kernel.of_sqdist((oy[:, None] ** 2 + ox[None, :] ** 2).ravel()), dtype=float)
    kimg = kimg.reshape(2 * ny - 1, 2 * nx - 1)
    shape_f = (fft.next_fast_len(3 * ny - 2, real=True), fft.next_fast_len(3 * nx - 2, real=True))
    S = _conv_same(np.ones((ny, nx)), fft.rfft2(kimg * kimg, s=shape_f), shape_f, ny, nx).ravel()
    if len(V):
        Vimg = V.reshape(len(V), ny, nx)
        KV = _conv_same(Vimg, fft.rfft2(kimg, s=shape_f), shape_f, ny, nx).reshape(len(V), -1)
        S = S - 2.0 * np.einsum("jk,jk->k", V, KV) + np.einsum("jk,jk->k", V, (V @ V.T) @ V)
    return np.maximum(S, 0.0)


def _dense(kernel, G: np.ndarray, V: np.ndarray) -> np.ndarray:
    """The same by the dense formula, a block of columns at a time (any grid)."""
    N = len(G)
    S = np.empty(N)
    for a in range(0, N, _BLOCK):
        b = min(N, a + _BLOCK)
        C = kernel(G, G[a:b])
        if len(V):
            C = C - V.T @ V[:, a:b]
        S[a:b] = np.einsum("ij,ij->j", C, C)
    return S
