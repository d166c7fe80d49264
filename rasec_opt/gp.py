"""Gaussian-process posterior over a fixed candidate grid, updated one probe at a time.

The planner scores every grid point at every step, so the posterior is kept
*on the grid*: with ``L`` the Cholesky factor of ``K(X, X) + σ_n² I`` and
``V = L⁻¹ K(X, G)`` (n x N), a new probe adds one row to ``L`` and one row to
``V`` — O(n·N) work, no refit. The grid variance is ``k(0) − Σᵢ Vᵢ²`` and the
grid mean, for any constant prior mean m₀,

    μ = m₀ + Vᵀ L⁻¹ (y − m₀ 1) = m₀ (1 − Vᵀ L⁻¹ 1) + Vᵀ L⁻¹ y,

so both ``Vᵀ L⁻¹ y`` and ``Vᵀ L⁻¹ 1`` are kept and m₀ may change at any time
(a prior mean that follows an adaptive level costs nothing).

Numerics: a new diagonal entry that is not safely positive (a duplicate probe
with tiny noise) gets jitter, escalated in decades up to 1e-4·k(0); that is the
same as a slightly noisier observation of that probe, so the factor stays a
valid Cholesky factor. Past the last decade :class:`GPNumericalError` is raised
and the GP is left unchanged. Fantasised probes (:meth:`GridGP.variance_after`)
follow the same rule. Variances are clipped at 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

from .inert import shown
from .kernels import TP, Kernel
from .numerics import sqdist

__all__ = ["GPNumericalError", "GridGP"]

_JITTERS = (0.0, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4)


class GPNumericalError(RuntimeError):
    """The Cholesky update failed even after jitter escalation."""


@dataclass
class _Rows:
    """Preallocated storage for the factor and its solves (grown by doubling)."""

    X: np.ndarray
    y: np.ndarray
    L: np.ndarray
    V: np.ndarray
    a_y: np.ndarray
    a_1: np.ndarray
    jitter: np.ndarray
    extra: np.ndarray


class GridGP:
    """GP posterior over the grid ``G`` (N x 2, mm) with incremental updates.

    Parameters
    ----------
    kernel : Kernel
        Covariance function of points in mm. ``TP(R_mm=None)`` (the paper's
        training-set R) makes the GP refit whenever R grows.
    grid_mm : (N, 2) array
        Candidate points.
    noise_std : float
        Observation noise σ_n of the model (softness units), > 0 recommended.
    prior_mean : float
        Constant prior mean m₀; may be changed later with :meth:`set_prior_mean`.
    storage : "float64" or "float32"
        Precision of the stored rows V (n x N). The update reads all of V once
        per probe, so on large grids it is memory-bound; float32 halves that
        (201 x 201 grid, 300 probes: see ``benchmarks/bench_gp.py``) at a
        variance error of about 1e-7·k(0). Everything else stays float64.
    """

    def __init__(
        self,
        kernel: Kernel,
        grid_mm: np.ndarray,
        noise_std: float = 1e-3,
        prior_mean: float = 0.0,
        capacity: int = 64,
        storage: str = "float64",
    ):
        self.grid = np.ascontiguousarray(grid_mm, dtype=float)
        if self.grid.ndim != 2 or self.grid.shape[1] != 2:
            raise ValueError(f"grid_mm: expected an (N, 2) array, got shape {self.grid.shape}")
        if not noise_std >= 0:
            raise ValueError(f"noise_std: expected >= 0, got {noise_std}")
        self._base_kernel = kernel
        self._train_R = isinstance(kernel, TP) and kernel.R_mm is None
        self.kernel = kernel.with_R(1.0) if self._train_R else kernel
        self.noise_var = float(noise_std) ** 2
        self.prior_mean = float(prior_mean)
        if storage not in ("float64", "float32"):
            raise ValueError(f"storage: expected 'float64' or 'float32', got {shown(storage)}")
        self._vdtype = np.dtype(storage)
        self._gx = np.ascontiguousarray(self.grid[:, 0])
        self._gy = np.ascontiguousarray(self.grid[:, 1])
        self.n = 0
        self._alloc(max(int(capacity), 1))
        self._reset_grid_state()

    # ---------------------------------------------------------------- storage
    def _alloc(self, cap: int) -> None:
        N = self.grid.shape[0]
        self._r = _Rows(
            X=np.zeros((cap, 2)),
            y=np.zeros(cap),
            L=np.zeros((cap, cap)),
            V=np.zeros((cap, N), dtype=self._vdtype),
            a_y=np.zeros(cap),
            a_1=np.zeros(cap),
            jitter=np.zeros(cap),
            extra=np.zeros(cap),
        )

    def _grow(self) -> None:
        old, n = self._r, self.n
        self._alloc(2 * old.X.shape[0])
        r = self._r
        r.X[:n], r.y[:n], r.L[:n, :n], r.V[:n] = old.X[:n], old.y[:n], old.L[:n, :n], old.V[:n]
        r.a_y[:n], r.a_1[:n], r.jitter[:n] = old.a_y[:n], old.a_1[:n], old.jitter[:n]
        r.extra[:n] = old.extra[:n]

    def _reset_grid_state(self) -> None:
        N = self.grid.shape[0]
        self.k0 = self.kernel.variance
        self._var = np.full(N, self.k0)
        self._w_y = np.zeros(N)
        self._w_1 = np.zeros(N)

    # ------------------------------------------------------------- properties
    @property
    def X(self) -> np.ndarray:
        """Probed points (n x 2, mm)."""
        return self._r.X[: self.n]

    @property
    def y(self) -> np.ndarray:
        """Measured values (n,)."""
        return self._r.y[: self.n]

    @property
    def L(self) -> np.ndarray:
        """Lower Cholesky factor of K(X, X) + σ_n² I (+ per-row jitter)."""
        return self._r.L[: self.n, : self.n]

    @property
    def extra_noise_var(self) -> np.ndarray:
        """Extra noise variance of each probe (n,), on top of σ_n² (0 unless given to :meth:`add`)."""
        return self._r.extra[: self.n]

    @property
    def jitter(self) -> np.ndarray:
        """Jitter added to each probe's diagonal entry (n,), escalated only when a factorisation needs it."""
        return self._r.jitter[: self.n]

    def set_prior_mean(self, m0: float) -> None:
        """Change the constant prior mean m₀ (the posterior follows at once; no refit)."""
        self.prior_mean = float(m0)

    @property
    def mean(self) -> np.ndarray:
        """Posterior mean on the grid (N,)."""
        m0 = self.prior_mean
        return m0 + self._w_y - m0 * self._w_1

    @property
    def var(self) -> np.ndarray:
        """Posterior variance on the grid (N,), clipped at 0."""
        return np.maximum(self._var, 0.0)

    @property
    def std(self) -> np.ndarray:
        """Posterior standard deviation σ on the grid (N,), variance clipped at 0."""
        return np.sqrt(self.var)

    # ----------------------------------------------------------------- update
    def _new_row(self, x: np.ndarray, n: int, extra_noise: float = 0.0):
        """Factor row of a new point against the first n rows: (l, l_nn, jitter)."""
        r = self._r
        kxx = self.k0 + self.noise_var + extra_noise
        if n:
            kx = self.kernel(r.X[:n], x[None, :])[:, 0]
            l = solve_triangular(r.L[:n, :n], kx, lower=True, check_finite=False)
            d0 = kxx - float(l @ l)
        else:
            l = np.zeros(0)
            d0 = kxx
        lnn, jit = self._pivot(d0, x, n)
        return l, lnn, jit

    def _pivot(self, d0: float, x: np.ndarray, n: int) -> tuple[float, float]:
        """The new diagonal entry of the factor from its Schur complement ``d0``, and its jitter:
        the one numerical policy of the GP (escalated in decades, then :class:`GPNumericalError`),
        for real probes (:meth:`add`) and fantasised ones (:meth:`variance_after`) alike."""
        floor = 1e-12 * max(self.k0, 1e-300)
        for j in _JITTERS:
            d = d0 + j * self.k0
            if d > floor:
                return float(np.sqrt(d)), j * self.k0
        raise GPNumericalError(
            f"Cholesky update failed at probe {n + 1} ({x[0]:.3f}, {x[1]:.3f}) mm even with "
            f"jitter {_JITTERS[-1]:g}·k(0): the kernel matrix is not positive definite; "
            "use a positive noise_std or a different kernel"
        )

    def add(self, x_mm: tuple[float, float] | np.ndarray, y: float, extra_noise_var: float = 0.0) -> None:
        """Condition on one probe ``y`` at ``x_mm`` (2,). O(n·N).

        ``extra_noise_var`` (softness units², ≥ 0) is added to this probe's noise variance
        σ_n²: a reading the caller trusts less (a robust likelihood's down-weighting)."""
        x = np.asarray(x_mm, dtype=float).reshape(2)
        y = float(y)
        e = float(extra_noise_var)
        if not e >= 0:
            raise ValueError(f"extra_noise_var: expected >= 0, got {extra_noise_var}")
        if self._train_R and self.n:
            R = float(np.sqrt(sqdist(self.X, x[None, :]).max()))
            if R > self.kernel.R_mm + 1e-12:
                self._refit_with(np.vstack([self.X, x]), np.append(self.y, y), np.append(self.extra_noise_var, e))
                return
        n = self.n
        l, lnn, jit = self._new_row(x, n, e)
        if n + 1 > self._r.X.shape[0]:
            self._grow()
        r = self._r
        kg = self.kernel_row(x)
        v = (kg - self._dot_rows(l, n)) / lnn if n else kg / lnn
        ay = (y - l @ r.a_y[:n]) / lnn
        a1 = (1.0 - l @ r.a_1[:n]) / lnn
        r.X[n], r.y[n], r.L[n, :n], r.L[n, n] = x, y, l, lnn
        r.V[n], r.a_y[n], r.a_1[n], r.jitter[n], r.extra[n] = v, ay, a1, jit, e
        self._w_y += v * ay
        self._w_1 += v * a1
        self._var -= v * v
        self.n = n + 1

    def kernel_row(self, x: np.ndarray) -> np.ndarray:
        """k(x, G) for one point (N,), without building a distance matrix."""
        dx = self._gx - x[0]
        dy = self._gy - x[1]
        return self.kernel.of_sqdist(dx * dx + dy * dy)

    def _dot_rows(self, l: np.ndarray, n: int) -> np.ndarray:
        """lᵀ V[:n] in float64 (V may be stored in float32)."""
        V = self._r.V[:n]
        if V.dtype == np.float64:
            return l @ V
        return (l.astype(V.dtype) @ V).astype(np.float64)

    def _refit_with(self, X: np.ndarray, y: np.ndarray, extra: np.ndarray | None = None) -> None:
        """Rebuild from scratch (TP with training-set R: R has grown)."""
        if self._train_R and len(X) > 1:
            R = float(np.sqrt(sqdist(X, X).max()))
            self.kernel = self._base_kernel.with_R(max(R, 1e-9))
        self.n = 0
        self._reset_grid_state()
        if extra is None:
            for x, v in zip(X, y):
                self.add(x, v)
        else:
            for x, v, e in zip(X, y, extra):
                self.add(x, v, e)

    def reset_data(self, X: np.ndarray, y: np.ndarray, extra_noise_var: np.ndarray | None = None) -> None:
        """Condition on exactly these probes (m x 2, mm) and values (m,), from scratch
        (``extra_noise_var`` (m,): each probe's extra noise variance, as in :meth:`add`)."""
        X = np.asarray(X, dtype=float).reshape(-1, 2).copy()
        y = np.asarray(y, dtype=float).copy()
        e = None if extra_noise_var is None else np.asarray(extra_noise_var, dtype=float).reshape(len(y)).copy()
        self._refit_with(X, y, e)

    def refit(self) -> None:
        """Recompute everything from the stored probes (a dense check of the updates)."""
        self._refit_with(self.X.copy(), self.y.copy(), self.extra_noise_var.copy())

    # ------------------------------------------------------------ predictions
    def predict(self, P_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and std at arbitrary points ``P_mm`` (m x 2, mm)."""
        P = np.atleast_2d(np.asarray(P_mm, dtype=float))
        kp = self.kernel.diag(P)
        m0 = self.prior_mean
        if self.n == 0:
            return np.full(len(P), m0), np.sqrt(np.maximum(kp, 0.0))
        r, n = self._r, self.n
        Vp = solve_triangular(r.L[:n, :n], self.kernel(r.X[:n], P), lower=True, check_finite=False)
        mu = m0 + Vp.T @ (r.a_y[:n] - m0 * r.a_1[:n])
        var = np.maximum(kp - np.sum(Vp * Vp, axis=0), 0.0)
        return mu, np.sqrt(var)

    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``α`` with μ(x) = m₀ + k(x, X) α, and L (for symbolic posteriors).

        α = L⁻ᵀ L⁻¹ (y − m₀ 1); the variance is k(0) − ‖L⁻¹ k(X, x)‖².
        """
        n, r = self.n, self._r
        if n == 0:
            return np.zeros(0), np.zeros((0, 0))
        b = r.a_y[:n] - self.prior_mean * r.a_1[:n]
        alpha = solve_triangular(r.L[:n, :n], b, lower=True, trans="T", check_finite=False)
        return alpha, self.L.copy()

    def grid_rows(self) -> np.ndarray:
        """V = L⁻¹ K(X, G) (n x N), read-only view."""
        return self._r.V[: self.n]

    def variance_after(self, points_mm: np.ndarray, extra_noise: float = 0.0) -> np.ndarray:
        """Grid variance (N,) after fantasised probes at ``points_mm`` (h x 2).

        The variance does not depend on the unseen values, so this is exact.
        The GP itself is not changed. A fantasised probe's diagonal entry gets
        the jitter a real probe there would get (:meth:`add`): one policy.
        """
        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        n, r = self.n, self._r
        Xall = r.X[:n]
        var = self._var.copy()
        Lf = r.L[:n, :n]
        Vf = r.V[:n]
        for x in P:
            kx = self.kernel(Xall, x[None, :])[:, 0] if len(Xall) else np.zeros(0)
            l = solve_triangular(Lf, kx, lower=True, check_finite=False) if len(kx) else kx
            lnn, _ = self._pivot(self.k0 + self.noise_var + extra_noise - float(l @ l), x, len(Xall))
            kg = self.kernel(x[None, :], self.grid)[0]
            v = (kg - l @ Vf) / lnn if len(l) else kg / lnn
            var -= v * v
            m = Lf.shape[0]
            Lnew = np.zeros((m + 1, m + 1))
            Lnew[:m, :m], Lnew[m, :m], Lnew[m, m] = Lf, l, lnn
            Lf = Lnew
            Vf = np.vstack([Vf, v[None, :]])
            Xall = np.vstack([Xall, x[None, :]])
        return np.maximum(var, 0.0)

    def copy(self) -> GridGP:
        """An independent copy (for fantasies)."""
        new = object.__new__(GridGP)
        new.__dict__.update(self.__dict__)
        r = self._r
        new._r = _Rows(*(a.copy() for a in (r.X, r.y, r.L, r.V, r.a_y, r.a_1, r.jitter, r.extra)))
        new._var, new._w_y, new._w_1 = self._var.copy(), self._w_y.copy(), self._w_1.copy()
        return new
