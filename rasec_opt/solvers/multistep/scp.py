"""The continuous variant of ``multistep``: the plan objective off the grid and the convex
subproblem of sequential convex programming (cvxpy + Clarabel; see the package docstring)."""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_triangular

from ...robots import rotation_deg
from .model import PlanModel

__all__ = ["SCP", "ContinuousObjective", "cvxpy_errors"]


def cvxpy_errors() -> tuple[type[BaseException], ...]:
    """The errors a convex subproblem may raise: cvxpy missing, not DCP/DPP, or the solver failing."""
    try:
        import cvxpy as cp
    except ImportError:
        return (ImportError,)
    e = cp.error
    return (ImportError, e.SolverError, e.DCPError, e.DPPError, e.ParameterError, ArithmeticError)


# ------------------------------------------------------------ continuous
class ContinuousObjective:
    """The same plan objective for off-grid waypoints (batched over plans).

    J(P) for plans P (B x H x 2, mm): σ_k from the exact posterior covariance
    of the H points (Schur complement of the fantasised earlier waypoints),
    μ from ``gp.predict``, travel and rotation exact (``robot.base_angle_deg``).
    """

    def __init__(self, m: PlanModel, w: np.ndarray):
        self.m, self.w = m, w
        s = m.s
        self.gp, self.robot = s.gp, s.robot
        self.p0 = np.asarray(s.prev_mm, dtype=float)
        self.b0 = float(s.prev_base_deg)

    def base_deg(self, P: np.ndarray) -> np.ndarray:
        return np.asarray(self.robot.base_angle_deg(P), dtype=float)

    def __call__(self, plans: np.ndarray) -> np.ndarray:
        m, gp = self.m, self.gp
        B, H, _ = plans.shape
        pts = plans.reshape(-1, 2)
        kp = gp.kernel.diag(pts)
        Kpp = gp.kernel(pts, pts)
        if gp.n:
            alpha, L = gp.weights()
            Kx = gp.kernel(gp.X, pts)
            mu = gp.prior_mean + Kx.T @ alpha
            Vp = solve_triangular(L, Kx, lower=True, check_finite=False)
            Cpp = Kpp - Vp.T @ Vp
        else:
            mu = np.full(len(pts), gp.prior_mean)
            Cpp = Kpp
        var_t = np.maximum(kp - 0.0, 0.0) if not gp.n else np.maximum(np.diag(Cpp), 0.0)
        mu = mu.reshape(B, H)
        var_t = var_t.reshape(B, H)
        C = np.stack([Cpp[b * H:(b + 1) * H, b * H:(b + 1) * H] for b in range(B)])  # (B, H, H)
        beta = self.base_deg(pts).reshape(B, H)
        prev = np.concatenate([np.broadcast_to(self.p0, (B, 1, 2)), plans], axis=1)
        d = np.linalg.norm(np.diff(prev, axis=1), axis=2)
        bprev = np.concatenate([np.full((B, 1), self.b0), beta], axis=1)
        r = rotation_deg(bprev[:, :-1], bprev[:, 1:])
        dev = np.abs(mu - m.s.level)
        static = -m.theta * (dev - m.dev_lo) / m.dev_span if m.dev_span else np.zeros_like(dev)
        J = np.zeros(B)
        for k in range(H):
            if k == 0:
                var = var_t[:, 0]
            else:
                A = C[:, :k, :k] + m.noise * np.eye(k)
                c = C[:, :k, k]
                var = C[:, k, k] - np.einsum("bi,bi->b", c, np.linalg.solve(A, c[..., None])[..., 0])
            g = m.g_sigma(var) + static[:, k] - m.cD * (d[:, k] - m.Dlo) - m.cR * (r[:, k] - m.Rlo)
            J += self.w[k] * g
        return J


class SCP:
    """The convex subproblem (built once, re-solved with new Parameters)."""

    def __init__(self, H: int, M: float, N: float, half: tuple[float, float],
                 budget_mm: bool, budget_deg: bool):
        import cvxpy as cp

        self.cp = cp
        # ---- decision variables
        P = cp.Variable((H, 2))
        # ---- parameters
        self.p0 = cp.Parameter(2)
        self.b0 = cp.Parameter()
        self.Pref = cp.Parameter((H, 2))
        self.grad = cp.Parameter((H, 2))
        self.bgrad = cp.Parameter((H, 2))
        self.bconst = cp.Parameter(H)        # β(Pref_k) − ∇β·Pref_k (unwrapped near b0)
        self.delta = cp.Parameter(nonneg=True)
        self.nlim = cp.Parameter(nonneg=True)  # N minus a safety margin
        self.bmm = cp.Parameter(nonneg=True)   # travel budget of the plan (if budget_mm)
        self.bdeg = cp.Parameter(nonneg=True)  # rotation budget of the plan (if budget_deg)
        # ---- objective: linear model of the summed G, small proximal term
        obj = cp.sum(cp.multiply(self.grad, P)) - 1e-3 * cp.sum_squares(P - self.Pref)
        # ---- constraints
        cons = [cp.abs(P[:, 0]) <= half[0], cp.abs(P[:, 1]) <= half[1],
                cp.abs(P - self.Pref) <= self.delta]
        prev = [self.p0] + [P[k] for k in range(H - 1)]
        steps = [cp.norm(P[k] - prev[k]) for k in range(H)]
        if math.isfinite(M):
            cons += [s_ <= M - 1e-7 * max(1.0, M) for s_ in steps]  # strictly inside: solver tolerance
        if budget_mm:
            cons.append(sum(steps) <= self.bmm)
        beta = [self.bconst[k] + self.bgrad[k] @ P[k] for k in range(H)]
        bprev = [self.b0] + beta[:-1]
        rots = [cp.abs(beta[k] - bprev[k]) for k in range(H)]
        if math.isfinite(N):
            cons += [r_ <= self.nlim for r_ in rots]
        if budget_deg:
            cons.append(sum(rots) <= self.bdeg)
        self.P = P
        self.problem = cp.Problem(cp.Maximize(obj), cons)
        assert self.problem.is_dpp()

    def solve(self):
        self.problem.solve(solver="CLARABEL", warm_start=True)
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self.P.value is None:
            raise RuntimeError(f"convex subproblem: {self.problem.status}")
        return np.array(self.P.value)
