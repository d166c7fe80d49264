"""The GP posterior as CasADi expressions, with the training data as parameters.

For a continuous solver the posterior must be a symbolic function of the probe
position x (mm). With the training inputs X (n x 2), the weights
α = (K + σ_n² I)⁻¹ (y − m₀ 1) and the inverse Cholesky factor L⁻¹ of
K(X, X) + σ_n² I,

    μ(x)  = m₀ + k(x, X) α
    σ²(x) = k(0) − ‖L⁻¹ k(X, x)‖²

and the data (X, α, L⁻¹, m₀) enter as one *parameter* vector, padded to a
maximum number of probes ``n_max``: an NLP built once serves every step of an
episode. Padding does not change the result: padded rows of X sit far outside
the workspace (``PAD_MM``, where every kernel here is exactly 0) and carry
α = 0 and zero rows/columns in L⁻¹, so they contribute nothing to μ or σ².

The kink of |r| at r = 0 (OU and SE-OU) is smoothed as sqrt(r² + ε²) with
``ε = CASADI_EPS_MM`` (see :mod:`rasec_opt.kernels`): the symbolic posterior
differs from the exact one by about ε²/(2r)·|k'| at distance r from a probe,
and by at most ε/l (2.5e-5 for OU with l = 4 mm) on top of a probe.

Parameter layout (length ``3 n_max + n_max² + 1``)::

    [ X[:, 0] (n_max) | X[:, 1] (n_max) | α (n_max) | L⁻¹ column-major (n_max²) | m₀ ]
"""

from __future__ import annotations

import numpy as np

from .gp import GridGP
from .kernels import CASADI_EPS_MM, Kernel

__all__ = ["PAD_MM", "STD_FLOOR_VAR", "SymbolicGP", "inv_lower", "size_class"]

#: Where padded training rows sit (mm, both coordinates): far outside any
#: workspace, so every kernel (SE, OU, SE-OU decay to exactly 0 in floating
#: point; TP is clipped to 0 at r >= R) gives k = 0 there.
PAD_MM = 1.0e5
#: Added to the variance under the square root of σ(x): keeps the gradient of
#: σ finite where σ² = 0 and changes σ by at most 1e-7.
STD_FLOOR_VAR = 1e-14
#: The size classes of n_max: an episode rebuilds its NLP only when it outgrows one.
SIZE_CLASSES = (64, 128, 256, 512, 1024)


def size_class(n: int) -> int:
    """The smallest size class >= n (and >= 1); beyond the last, the next power of two."""
    for c in SIZE_CLASSES:
        if n <= c:
            return c
    return 1 << int(np.ceil(np.log2(n)))


def inv_lower(L: np.ndarray, known: np.ndarray | None = None) -> np.ndarray:
    """Inverse of a lower-triangular ``L`` (n x n) by forward substitution, row by row.

    ``known`` (m x m, m <= n), if given, is the inverse of ``L[:m, :m]`` and
    only rows m..n-1 are computed: the GP's factor grows by one row per probe,
    so a step costs one matrix-vector product. Only level-2 products are used
    (a threaded level-3 ``trsm`` is much slower here; docs/solvers.md).
    """
    L = np.asarray(L, dtype=float)
    n = L.shape[0]
    out = np.zeros((n, n))
    m = 0
    if known is not None and len(known):
        m = known.shape[0]
        out[:m, :m] = known
    for i in range(m, n):
        d = L[i, i]
        if i:
            out[i, :i] = -(L[i, :i] @ out[:i, :i]) / d
        out[i, i] = 1.0 / d
    return out


class SymbolicGP:
    """Posterior mean and std of a GP as CasADi (SX) expressions of x (mm).

    Parameters
    ----------
    kernel : Kernel
        The covariance function (the GP's *current* kernel: ``gp.kernel``).
    n_max : int
        Maximum number of probes the parameter vector holds.
    eps_mm : float
        Smoothing of |r| (mm) in the kernel's kinks.

    Examples
    --------
    >>> import casadi as ca
    >>> sg = SymbolicGP(SE(l_mm=4.0), n_max=64)        # doctest: +SKIP
    >>> f = sg.function()                              # doctest: +SKIP
    >>> mu, std = f([1.0, 2.0], sg.pack(gp))           # doctest: +SKIP
    """

    def __init__(self, kernel: Kernel, n_max: int, eps_mm: float = CASADI_EPS_MM):
        if int(n_max) < 1:
            raise ValueError(f"n_max: expected an integer >= 1, got {n_max}")
        self.kernel = kernel
        self.n_max = int(n_max)
        self.eps_mm = float(eps_mm)
        self.k0 = float(kernel.variance)
        n = self.n_max
        self.n_par = 3 * n + n * n + 1
        self.last: tuple = (np.zeros((0, 2)), np.zeros(0), np.zeros((0, 0)), 0.0)
        self._cache_L: np.ndarray | None = None
        self._cache_Linv: np.ndarray | None = None

    # ------------------------------------------------------------ symbolic
    def parameters(self, name: str = "gp", kind: str = "SX"):
        """A fresh parameter vector of the right length (``kind`` "SX" or "MX").

        With MX the matrix-vector product L⁻¹ k is one dense operation (and so
        are its derivatives) instead of n² scalar instructions.
        """
        import casadi as ca

        return getattr(ca, kind).sym(name, self.n_par)

    def posterior(self, x, P):
        """``(mu, var, std)`` as expressions of the point ``x`` (2,) and parameters ``P``
        (both SX or both MX)."""
        import casadi as ca

        n = self.n_max
        X0, X1 = P[0:n], P[n : 2 * n]
        alpha = P[2 * n : 3 * n]
        Linv = ca.reshape(P[3 * n : 3 * n + n * n], n, n)  # column-major, as packed
        m0 = P[3 * n + n * n]
        r2 = (x[0] - X0) ** 2 + (x[1] - X1) ** 2
        kx = self.kernel.of_sqdist(r2, xp=ca, eps=self.eps_mm)
        mu = m0 + ca.dot(kx, alpha)
        v = ca.mtimes(Linv, kx)
        var = self.k0 - ca.dot(v, v)
        std = ca.sqrt(ca.fmax(var, 0.0) + STD_FLOOR_VAR)
        return mu, var, std

    def function(self, kind: str = "SX"):
        """``Function('gp_posterior', [x (2,), P], [mu, std, var])`` (SX or MX graph)."""
        import casadi as ca

        x = getattr(ca, kind).sym("x", 2)
        P = self.parameters(kind=kind)
        mu, var, std = self.posterior(x, P)
        return ca.Function("gp_posterior", [x, P], [mu, std, var], ["x_mm", "P"], ["mu", "std", "var"])

    # ------------------------------------------------------------- numeric
    def pack(self, gp: GridGP) -> np.ndarray:
        """The parameter vector (n_par,) of ``gp``'s current posterior, padded to n_max.

        Raises ValueError if the GP holds more than ``n_max`` probes or its
        kernel is not the one this object was built with.
        """
        n, N = gp.n, self.n_max
        if n > N:
            raise ValueError(f"SymbolicGP: the GP has {n} probes, more than n_max = {N}")
        if repr(gp.kernel) != repr(self.kernel):
            raise ValueError(
                f"SymbolicGP: built for kernel {self.kernel!r}, the GP now uses {gp.kernel!r}; "
                "build a new SymbolicGP"
            )
        out = np.zeros(self.n_par)
        X = np.full((N, 2), PAD_MM)
        alpha = np.zeros(N)
        Linv = np.zeros((N, N))
        if n:
            Li = self._linv(gp.L)
            a = Li.T @ (Li @ (gp.y - gp.prior_mean))  # = gp.weights()[0], without a trsm
            X[:n] = gp.X
            alpha[:n] = a
            Linv[:n, :n] = Li
            self.last = (gp.X.copy(), a, Li, float(gp.prior_mean))
        else:
            self.last = (np.zeros((0, 2)), np.zeros(0), np.zeros((0, 0)), float(gp.prior_mean))
        out[0:N], out[N : 2 * N] = X[:, 0], X[:, 1]
        out[2 * N : 3 * N] = alpha
        out[3 * N : 3 * N + N * N] = Linv.ravel(order="F")
        out[-1] = gp.prior_mean
        return out

    def predict_numpy(self, P_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact (unsmoothed) posterior mean and std at ``P_mm`` (m x 2) from the data of
        the last :meth:`pack` — the same numbers as ``gp.predict`` (to round-off), using
        only matrix-vector products."""
        X, a, Li, m0 = self.last
        P = np.atleast_2d(np.asarray(P_mm, dtype=float))
        if len(X) == 0:
            return np.full(len(P), m0), np.full(len(P), np.sqrt(max(self.k0, 0.0)))
        r2 = (P[:, None, 0] - X[None, :, 0]) ** 2 + (P[:, None, 1] - X[None, :, 1]) ** 2
        K = self.kernel.of_sqdist(r2)  # (m, n)
        mu = m0 + K @ a
        V = K @ Li.T  # rows: L^-1 k(X, p)
        var = np.maximum(self.k0 - np.einsum("ij,ij->i", V, V), 0.0)
        return mu, np.sqrt(var)

    def _linv(self, L: np.ndarray) -> np.ndarray:
        """L⁻¹, extending the previous call's inverse when L only gained rows."""
        known = None
        cL = self._cache_L
        if cL is not None and cL.shape[0] <= L.shape[0]:
            m = cL.shape[0]
            if np.array_equal(L[:m, :m], cL):
                known = self._cache_Linv
        Linv = inv_lower(L, known)
        self._cache_L, self._cache_Linv = L.copy(), Linv
        return Linv
