"""The plan model of ``multistep``: the Eq. 1 objective of a plan with fantasised σ, and the
neighbour table of the pruned feasible grid graph (see the package docstring)."""

from __future__ import annotations

import math

import numpy as np

from ...acquisition import StepState
from ...numerics import minmax_span
from ...robots import rotation_deg

__all__ = ["CHUNK", "SLACK", "TIE", "Neighbours", "PlanModel", "better", "reach_cells"]

SLACK = 1e-9     # same slack as feasible_window
TIE = 1e-12      # objective tolerance for ties (then: smallest index tuple)
CHUNK = 24       # leaf-parents evaluated per vectorised batch


def better(obj: float, plan: tuple, best_obj: float, best_plan: tuple | None) -> bool:
    if best_plan is None or obj > best_obj + TIE:
        return True
    return obj >= best_obj - TIE and plan < best_plan


# --------------------------------------------------------------------- model
class PlanModel:
    """The frozen-normalisation plan objective of one step, on the grid.

    Built from a :class:`StepState`; ``a1·σ + b1`` is (1−θ)Φ1 with σ's
    normalisation frozen at the current step, ``static`` (N,) is −θΦ2,
    ``cD``/``Dlo`` and ``cR``/``Rlo`` the travel and rotation terms
    ``−cD(d − Dlo) − cR(rot − Rlo)``.
    """

    def __init__(self, s: StepState, theta: float, K_d: float, K_beta: float):
        self.s = s
        gp = s.gp
        self.var0 = np.asarray(s.sigma, dtype=float) ** 2
        self.VT = np.ascontiguousarray(gp.grid_rows().T)  # (N, n)
        self.noise = float(gp.noise_var)
        self.floor = 1e-12 * max(gp.k0, 1e-300)
        slo, sspan = minmax_span(s.sigma)
        self.a1 = (1.0 - theta) / sspan if sspan else 0.0
        self.b1 = -self.a1 * slo
        dev = np.abs(s.mu - s.level)
        dlo, dspan = minmax_span(dev)
        self.static = -theta * (dev - dlo) / dspan if dspan else np.zeros(len(dev))
        self.dev_lo, self.dev_span, self.theta = dlo, dspan, theta
        self.sig_lo, self.sig_span = slo, sspan
        Dlo, Dspan = minmax_span(s.distance_mm)
        self.cD = K_d / Dspan if (K_d and Dspan) else 0.0
        self.Dlo = Dlo
        Rlo, Rspan = minmax_span(s.rotation_deg)
        self.cR = K_beta / Rspan if (K_beta and Rspan) else 0.0
        self.Rlo = Rlo
        self.gb = np.asarray(s.grid_base_deg, dtype=float)
        ny, nx = s.shape
        self.nx, self.ny = nx, ny
        h = float(s.spacing_mm)
        self.h = h
        dy, dx = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
        self.ktab = np.asarray(gp.kernel.of_sqdist((h * dx) ** 2 + (h * dy) ** 2), dtype=float)
        idx = np.arange(len(s.grid))
        self.ix, self.iy = idx % nx, idx // nx

    def g_sigma(self, var: np.ndarray) -> np.ndarray:
        return self.a1 * np.sqrt(np.maximum(var, 0.0)) + self.b1

    def g0(self) -> np.ndarray:
        """Upper bound of any future step's G at each grid point (−inf where probed)."""
        g = self.g_sigma(self.var0) + self.static + self.cD * self.Dlo + self.cR * self.Rlo
        return np.where(self.s.probed, -np.inf, g)

    def kern(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Prior covariance between grid indices A (a,) and B (b,) by table lookup."""
        return self.ktab[np.abs(self.iy[A][:, None] - self.iy[B][None, :]),
                         np.abs(self.ix[A][:, None] - self.ix[B][None, :])]

    def fantasy_rows(self, path: list[int], Lf: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Rows v_1..v_k (k x |Y|) of the fantasised probes ``path`` at grid indices Y."""
        if not path:
            return np.zeros((0, len(Y)))
        P = np.asarray(path)
        C = self.kern(P, Y) - self.VT[P] @ self.VT[Y].T
        # forward substitution (k <= H − 1 rows: cheaper than a LAPACK call)
        for i in range(len(path)):
            if i:
                C[i] -= Lf[i, :i] @ C[:i]
            C[i] /= Lf[i, i]
        return C

    def extend(self, Lf: np.ndarray, vy: np.ndarray, var_y: float) -> np.ndarray:
        """The fantasy factor after adding a probe with rows ``vy`` and variance ``var_y``."""
        k = Lf.shape[0]
        out = np.zeros((k + 1, k + 1))
        out[:k, :k] = Lf
        out[k, :k] = vy
        out[k, k] = math.sqrt(max(var_y + self.noise, self.floor))
        return out


# ------------------------------------------------------------ neighbour table
def reach_cells(M: float, h: float, max_points: int | None, cells: int) -> int:
    """The neighbour table's radius in grid cells: M's, at most the grid's ``cells`` across,
    and at most the disk that holds about ``max_points`` grid points (None: no such cap)."""
    r = math.floor(M / h + 1e-9) if math.isfinite(M) else cells
    if max_points is not None:
        r = min(r, max(1, math.floor(math.sqrt(max_points / math.pi))))
    return min(r, cells)


class Neighbours:
    """For every grid point, its feasible grid neighbours (disk ∩ wedge), padded.

    ``max_points`` caps the disk at about that many grid points where M allows more (without
    a step limit the disk would be the whole grid for every point: 1.1 GB at 51 × 51)."""

    def __init__(self, m: PlanModel, M: float, N: float, max_points: int | None = None):
        h, nx, ny = m.h, m.nx, m.ny
        r = reach_cells(M, h, max_points, max(nx, ny))
        if r < reach_cells(M, h, None, max(nx, ny)):
            M = r * h  # capped: the disk of r cells
        oy, ox = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
        oy, ox = oy.ravel(), ox.ravel()
        dist = h * np.hypot(ox, oy)
        keep = dist <= M + SLACK
        oy, ox, dist = oy[keep], ox[keep], dist[keep]  # raster order: z increases along a row
        self.dist = dist
        Ix = m.ix[:, None] + ox[None, :]
        Iy = m.iy[:, None] + oy[None, :]
        valid = (Ix >= 0) & (Ix < nx) & (Iy >= 0) & (Iy < ny)
        Z = np.where(valid, Iy * nx + Ix, 0)
        if math.isfinite(N):
            rot = rotation_deg(m.gb[:, None], m.gb[Z])
            valid &= rot <= N + SLACK
        self.Z = np.where(valid, Z, -1)
        self.valid = valid
