"""``casadi_joint``: each step of Eq. 1 as a continuous NLP over the UR5's joints (IPOPT).

Decision variables x = [q (6, rad) | p (2, mm) | t_dev | t_rot], objective and
constraints (UR5)::

    max_x  (1−θ) n1(σ(p)) − θ n2(t_dev) − K_d n3(‖p − x_{t−1}‖) − K_β n4(t_rot)
    s.t.   FK(q)_xy − p = 0                probe tip (tissue frame, mm) is p
           FK(q)_height = 0                tip on the tissue plane
           axis_tangent(q) = 0             probe axis along −normal (2 equalities)
           yaw(q) = 0                      tool x along the tissue x (the IK's convention)
           p ∈ Γ                           inside the workspace (variable bounds)
           ‖p − x_{t−1}‖² ≤ (M − m)²       travel, task space
           |q_pan − q_pan,t−1| ≤ N − m     base rotation, joint space (a variable bound)
           q_lower ≤ q ≤ q_upper           joint limits
           t_dev ≥ ±(μ(p) − h)             epigraph of |μ − h| (exact, no smoothing)
           t_rot ≥ ±(q_pan − q_pan,t−1)    epigraph of |Δq_pan| in degrees

with n1..n4 the min–max normalisations with the *grid's* minima and maxima at
this step (the same constants as ``grid_exact``; passed as parameters), μ and
σ the GP posterior as CasADi expressions (:class:`~rasec_opt.casadi_gp.SymbolicGP`;
|r| in the kernels and ‖p − x_{t−1}‖ smoothed as sqrt(v² + ε²)), and a margin
m (``margin``, 1e-5 mm / 1e-5 deg) that keeps IPOPT's relaxed bounds inside
the true ones. Lifting p out of q makes the GP a function of two variables
(cheap derivatives); the epigraphs replace the ridge of |μ − h| — where the
optimum usually lies — by two smooth constraints (with sqrt(v² + ε²) IPOPT
hit its iteration limit on most steps and lost to the grid on half of them).
The yaw equality removes the one null direction (wrist 3 turns the probe
about its own axis without moving the tip), so the solution is the very
configuration the robot's IK returns at p.

The NLP is built once per problem and size class of n_max (64, 128, …
probes; the training data are parameters), not per step. Each step:

1. ``grid_exact`` at the same state (the reference and the fallback);
2. IPOPT from the best ``starts`` feasible grid candidates (``start_sep``
   spacings apart), warm-started from their cached IK (degrees -> radians);
3. the solutions are ranked by their true objective and checked
   numerically — IPOPT's status is not trusted: the executed configuration
   is the robot's own IK at p (``robot.joints_deg``, the same call the
   planner makes), and pinocchio FK of it must put the tip on p (1e-6 mm),
   on the plane (1e-6 mm) with the axis along −normal (1e-6), within joint
   limits, travel ≤ M and |Δq_pan| ≤ N; a point marginally over a limit is
   shrunk towards x_{t−1}, otherwise rejected (so is one within 0.5 mm of a probe);
4. the true objective (exact numpy posterior, same normalisation) of the
   accepted solution must be ≥ grid_exact's, else grid_exact's point is
   returned with ``fallback = "grid"`` (``diagnostics["fallback_reason"]``
   says why). No failure raises.

The limits are M and N capped by what is left of the episode budgets
(:attr:`StepState.step_limit_mm`, :attr:`StepState.rotation_limit_deg`), in
the NLP's bounds and in the acceptance check alike.

On the ``planar`` robot (no joints) the same NLP is posed in task space:
x = [p | t_dev | t_rot], the base rotation the wrap-free change of the planar
bearing, |Δβ| ≤ N a constraint row.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..acquisition import StepState
from ..bounds import GridCost
from ..casadi_gp import SymbolicGP, size_class
from ..kernels import CASADI_EPS_MM
from ..numerics import VectorLayout
from ..robots import rotation_deg
from .base import Proposal, Solver, SolverError, register
from .casadi_nlp import NLP, STEP, norm_constants, objective_at
from .fresh import near_a_probe, unprobed
from .grid_exact import Eq1Options, GridExact, eq1_objective, feasible_window
from .kit import SolverContext, option, passthrough_option
from .passthrough import IPOPT

__all__ = ["CasadiJoint", "norm_constants", "objective_at"]

#: Tolerances of the numerical acceptance check.
POS_TOL_MM = 1e-6
AXIS_TOL = 1e-6


@dataclass(frozen=True)
class CasadiJointOptions(Eq1Options):
    starts: int = option(2, "IPOPT starts: the best feasible grid candidates", ge=1, le=64)
    max_iter: int = option(50, "IPOPT iteration limit per start", ge=0)
    hessian: str = option("limited-memory", "IPOPT's L-BFGS or the exact Hessian",
                          choices=("limited-memory", "exact"))
    tol: float = option(1e-6, "IPOPT convergence tolerance", gt=0)
    margin: float = option(1e-5, "tightening of the travel (mm) and rotation (deg) limits inside the NLP", ge=0)
    n_max: int | None = option(None, "GP padding size (none: size classes 64, 128, 256, …; one NLP per class, "
                                        "of n_max² parameters)", ge=1, le=2048)
    graph: str = option("MX", "CasADi graph: MX (dense GP products) or SX (scalar; faster to build)",
                        choices=("MX", "SX"))
    start_sep: float = option(2.0, "starts at least this many grid spacings apart where possible", ge=0)
    ipopt_options: dict = passthrough_option(  # noqa: RUF009 - builds the field: a fresh dict per instance
        "extra IPOPT options (override the defaults; allow-listed keys only, docs/guarantees.md)", IPOPT)


@register("casadi_joint")
class CasadiJoint(Solver):
    """Continuous Eq. 1 over the UR5 joint space (task space for ``planar``), IPOPT multi-start.

    Options: :class:`CasadiJointOptions` (the Eq. 1 weights as ``grid_exact``'s,
    then the IPOPT settings).
    """

    grid_cost = GridCost(bytes_per_point=2000, us_per_point=120)  # per grid point (rasec_opt.bounds)
    constrained = True
    Options = CasadiJointOptions

    def __init__(self, **options: Any):
        super().__init__(**options)
        self._grid = GridExact(theta=self.theta, K_d=self.K_d, K_beta=self.K_beta)
        self._context = None
        self._nlps: dict[tuple[int, str], NLP] = {}

    # ---------------------------------------------------------------- setup
    def reset(self, context: SolverContext, rng: np.random.Generator) -> None:
        """Pick the mode (joint space for a robot with CasADi FK, task space for planar)
        and build the NLP for the first size class."""
        robot = context.robot
        if hasattr(robot, "casadi_tip_in_plane_mm") and hasattr(robot, "grid_joints_deg"):
            self._mode = "joint"
        elif hasattr(robot, "base_mm"):
            self._mode = "task"
        else:
            raise SolverError(f"casadi_joint: robot model {getattr(robot, 'name', robot)!r} has neither "
                              "symbolic FK nor a planar base; use --robot ur5 (or robot.model = 'ur5')")
        self._context = context
        self._robot = robot
        xs, ys = context.workspace.axes
        self._box = (float(xs[0]), float(xs[-1]), float(ys[0]), float(ys[-1]))
        self._nlps = {}
        self._geometry = None
        kernel = context.kernel
        if not (getattr(kernel, "R_mm", 0.0) is None):  # TP with training-set R: built lazily
            self._nlp_for(kernel, self.n_max or size_class(1))

    def _geom(self):
        """Symbolic geometry of the joint mode: q -> (tip_mm (3,), axis_tangent (2,), yaw)."""
        if self._geometry is None:
            import casadi as ca

            from ..ur5 import casadi_fk

            r = self._robot
            plane = r.casadi_tip_in_plane_mm()
            # tool0 x axis = tip with tcp offset e_x minus tip with tcp offset 0 (public FK only)
            fx = casadi_fk(r.model, (1.0, 0.0, 0.0))
            f0 = casadi_fk(r.model, (0.0, 0.0, 0.0))
            q = ca.SX.sym("q", 6)
            tip_mm, _, tang = plane(q)
            x_tool = fx(q)[0] - f0(q)[0]
            yaw = ca.dot(x_tool, ca.DM(r.probe_rotation[:, 1]))
            self._geometry = ca.Function("geom", [q], [tip_mm, tang, yaw])
        return self._geometry

    def _nlp_for(self, kernel, n_max: int) -> NLP:
        key = (n_max, repr(kernel))
        nlp = self._nlps.get(key)
        if nlp is None:
            nlp = self._build(kernel, n_max)
            self._nlps[key] = nlp
        return nlp

    def _build(self, kernel, n_max: int) -> NLP:
        """The NLP in lifted form: x = [q (6) | p (2) | t_dev | t_rot] (joint mode) or
        [p (2) | t_dev | t_rot] (task mode). The GP then depends on two variables
        only (its Hessian block is 2 x 2), and the kinks |μ − h| and |Δβ| are
        exact epigraphs (t ≥ ±v) instead of smoothed absolute values."""
        import casadi as ca

        sgp = SymbolicGP(kernel, n_max, eps_mm=CASADI_EPS_MM)
        S = getattr(ca, self.graph)
        Pg = sgp.parameters(kind=self.graph)
        Ps = S.sym("step", STEP.size)
        par = STEP.split(Ps)
        h, xprev, ref = par["level"], par["x_prev_mm"], par["ref"]
        c, lo = par["norm"][0::2], par["norm"][1::2]
        eps = CASADI_EPS_MM
        nx = 10 if self._mode == "joint" else 4
        x = S.sym("x", nx)
        p, t_dev, t_rot = x[nx - 4 : nx - 2], x[nx - 2], x[nx - 1]
        if self._mode == "joint":
            q = x[0:6]
            tip_mm, tang, yaw = self._geom()(q)
            dbeta = 180.0 / math.pi * (q[0] - ref[0])  # ref[0] = previous pan (rad)
            g_eq = ca.vertcat(tip_mm[0:2] - p, tip_mm[2], tang, yaw)
            g_beta = S(0, 1)
        else:
            base = ca.DM(np.asarray(self._robot.base_mm, dtype=float))
            u, v = ref, p - base  # ref = x_prev − base (mm): the wrap-free bearing change
            dbeta = 180.0 / math.pi * ca.atan2(u[0] * v[1] - u[1] * v[0], ca.dot(u, v))
            g_eq = S(0, 1)
            g_beta = dbeta  # |Δβ| <= N as a constraint row (set per step)
        mu, _, std = sgp.posterior(p, Pg)
        d2 = ca.sumsqr(p - xprev)
        dist = ca.sqrt(d2 + eps * eps)
        G = (
            c[0] * (std - lo[0])
            - c[1] * (t_dev - lo[1])
            - c[2] * (dist - lo[2])
            - c[3] * (t_rot - lo[3])
        )
        rows = VectorLayout(("equal", g_eq.numel()), ("rotation", g_beta.numel()), ("travel", 1), ("dev", 2),
                            ("rot", 2))
        g = ca.vertcat(g_eq, g_beta, d2, t_dev - (mu - h), t_dev + (mu - h), t_rot - dbeta, t_rot + dbeta)
        lbg, ubg = np.zeros(rows.size), np.zeros(rows.size)
        lbg[rows["rotation"]], ubg[rows["rotation"]] = -np.inf, np.inf
        lbg[rows["travel"]], ubg[rows["travel"]] = -np.inf, np.inf
        ubg[rows["dev"]] = ubg[rows["rot"]] = np.inf
        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "tol": self.tol,
            "acceptable_tol": 1e-4,
            "constr_viol_tol": 1e-9,
            "max_iter": self.max_iter,
            "hessian_approximation": self.hessian,
            "mu_strategy": "adaptive",  # 13 iterations per start instead of 21 (monotone)
        }
        ipopt.update(self.ipopt_options)
        ipopt["option_file_name"] = ""  # IPOPT would read ./ipopt.opt (any key, hsllib too) from the working dir
        opts = {"print_time": False, "error_on_fail": False, "ipopt": ipopt}
        nlp = {"x": x, "p": ca.vertcat(Pg, Ps), "f": -G, "g": g}
        solver = ca.nlpsol(f"casadi_{self._mode}_{n_max}", "ipopt", nlp, opts)
        return NLP(solver, sgp, rows, lbg, ubg)

    # ---------------------------------------------------------------- a step
    def propose(self, s: StepState) -> Proposal:
        t0, c0 = time.perf_counter(), time.process_time()
        ref = self._grid.propose(s)
        diag: dict[str, Any] = {
            "grid_objective": float(ref.objective),
            "gain_over_grid": 0.0,
            "ipopt_status": None,
            "iterations": 0,
            "starts": 0,
            "fallback_reason": None,
        }
        try:
            if self._context is None:
                raise SolverError("casadi_joint: reset(context, rng) was not called")
            best = self._solve(s, ref, diag)
        except (RuntimeError, np.linalg.LinAlgError) as exc:  # CasADi/IPOPT and GP numerics: grid_exact instead
            best = None
            diag["fallback_reason"] = f"error: {type(exc).__name__}: {exc}"
        if best is None:
            if not diag["fallback_reason"]:
                diag["fallback_reason"] = "no accepted solution"
            if ref.fallback:
                diag["grid_fallback"] = ref.fallback
            diag["time_ms"] = 1e3 * (time.perf_counter() - t0)
            diag["cpu_ms"] = 1e3 * (time.process_time() - c0)
            fb = "error" if diag["fallback_reason"].startswith("error") else "grid"
            return Proposal(ref.point_mm, ref.index, ref.objective, ref.feasible, ref.joints_deg, diag,
                            fallback=ref.fallback or fb)
        point, joints, obj = best
        diag["gain_over_grid"] = float(obj - ref.objective)
        diag["time_ms"] = 1e3 * (time.perf_counter() - t0)
        diag["cpu_ms"] = 1e3 * (time.process_time() - c0)
        return Proposal(point, None, obj, True, joints, diag)

    def _weights(self) -> tuple[float, float, float, float]:
        return (1.0 - self.theta, self.theta, self.K_d, self.K_beta)

    def _solve(self, s: StepState, ref: Proposal, diag: dict[str, Any]):
        gp = s.gp
        n_max = self.n_max if (self.n_max and gp.n <= self.n_max) else size_class(max(gp.n, 1))
        nlp = self._nlp_for(gp.kernel, n_max)
        consts = norm_constants(s)
        w = self._weights()
        norm = [v for (lo, span), wi in zip(consts, w) for v in (wi / span if (wi and span) else 0.0, lo)]
        M, N = s.step_limit_mm, s.rotation_limit_deg
        lbg, ubg = nlp.lbg.copy(), nlp.ubg.copy()
        if math.isfinite(M):  # past 1e154 mm (no limit on any patch) the square overflows
            ubg[nlp.rows.index("travel")] = max(M - self.margin, 0.0) ** 2 if M < 1e154 else math.inf
        xmin, xmax, ymin, ymax = self._box
        lb_p, ub_p = [xmin, ymin, 0.0, 0.0], [xmax, ymax, np.inf, np.inf]
        if self._mode == "joint":
            pan = math.radians(s.prev_base_deg)
            rot_ref = [pan, 0.0]
            lbq = np.deg2rad(self._robot.joint_lower_deg)
            ubq = np.deg2rad(self._robot.joint_upper_deg)
            if math.isfinite(N):
                half = math.radians(max(N - self.margin, 0.0))
                lbq[0] = max(lbq[0], pan - half)
                ubq[0] = min(ubq[0], pan + half)
            lbx, ubx = np.concatenate([lbq, lb_p]), np.concatenate([ubq, ub_p])
        else:
            rot_ref = np.asarray(s.prev_mm) - np.asarray(self._robot.base_mm, dtype=float)
            lbx, ubx = np.array(lb_p), np.array(ub_p)
            if math.isfinite(N):
                rot = nlp.rows["rotation"]
                lbg[rot], ubg[rot] = -max(N - self.margin, 0.0), max(N - self.margin, 0.0)
        step = STEP.pack(level=s.level, norm=norm, x_prev_mm=s.prev_mm, ref=rot_ref)
        import casadi as ca

        P = ca.DM(np.concatenate([nlp.sgp.pack(gp), step]))  # converted once, shared by all starts

        # starts: the best feasible grid candidates (grid_exact's ranking)
        idx = feasible_window(s)
        fresh = unprobed(s, idx)
        pool = fresh if len(fresh) else idx
        if len(pool) == 0:
            return None
        g = eq1_objective(s, pool, self.theta, self.K_d, self.K_beta)
        order = self._diverse(s.grid[pool], np.lexsort((pool, -g)), self.start_sep * s.spacing_mm)
        sols = []
        statuses = []
        for j in order:
            i0 = int(pool[j])
            dev0 = abs(float(s.mu[i0]) - s.level) + 1e-3
            rot0 = float(s.rotation_deg[i0]) + 1e-3
            x0 = np.concatenate([s.grid[i0], [dev0, rot0]])
            if self._mode == "joint":
                x0 = np.concatenate([np.deg2rad(self._robot.grid_joints_deg[i0]), x0])
            sol = self._call(nlp, x0, P, lbx, ubx, lbg, ubg)
            st = nlp.solver.stats()
            statuses.append(st.get("return_status"))
            diag["iterations"] += int(st.get("iter_count", 0))
            diag["starts"] += 1
            xs = np.asarray(sol["x"], dtype=float).ravel()
            if np.all(np.isfinite(xs)):
                sols.append((xs, diag["starts"] - 1))
        diag["ipopt_status"] = statuses[0] if len(set(statuses)) == 1 else statuses
        if not sols:
            diag["fallback_reason"] = "no finite IPOPT solution"
            return None
        # rank the solutions by their true objective at the IPOPT point, then check
        # them in that order: the first that passes every check and beats grid_exact wins
        sgp = nlp.sgp
        pts = np.array([self._point_of(xs) for xs, _ in sols])
        rots = np.array([self._rotation_of(s, xs, pt) for (xs, _), pt in zip(sols, pts)])
        quick = self._objectives(s, sgp, consts, w, pts, rots)
        best_seen = -np.inf
        for k in np.argsort(-quick, kind="stable"):  # a repeat of a probe: the grid's fresh fallbacks instead
            ok = None if near_a_probe(s, pts[k]) else self._accept(s, pts[k])
            if ok is None:
                diag["rejected"] = diag.get("rejected", 0) + 1
                continue
            pt, q_deg, rot = ok
            obj = float(self._objectives(s, sgp, consts, w, pt[None, :], np.array([rot]))[0])
            best_seen = max(best_seen, obj)
            if obj >= ref.objective:
                diag["accepted_start"] = int(sols[k][1])
                return pt, q_deg, obj
        if best_seen == -np.inf:
            diag["fallback_reason"] = "no start passed the constraint check"
        elif best_seen >= ref.objective - 1e-6:  # e.g. a grid point on the travel circle and Γ's edge
            diag["fallback_reason"] = f"grid point is the continuous optimum ({best_seen - ref.objective:.3g})"
        else:
            diag["fallback_reason"] = f"no gain over grid_exact ({best_seen - ref.objective:.3g})"
        return None

    def _point_of(self, xs: np.ndarray) -> np.ndarray:
        """The probe point (mm) of an NLP solution: pinocchio FK of q, or p itself; in the box."""
        if self._mode == "joint":
            tip, _ = self._robot.fk_tip_m(xs[:6])
            x_mm, y_mm, _h = self._robot.to_plane_mm(tip)
            p = np.array([x_mm, y_mm])
        else:
            p = xs[:2].copy()
        xmin, xmax, ymin, ymax = self._box
        return np.array([min(max(p[0], xmin), xmax), min(max(p[1], ymin), ymax)])

    def _rotation_of(self, s: StepState, xs: np.ndarray, p: np.ndarray) -> float:
        if self._mode == "joint":
            return abs(math.degrees(xs[0]) - s.prev_base_deg)
        beta = float(np.asarray(self._robot.base_angle_deg(p[None, :]))[0])
        return float(rotation_deg(s.prev_base_deg, beta))

    def _objectives(self, s, sgp, consts, w, pts, rots) -> np.ndarray:
        """True objective (exact numpy posterior, the grid's normalisation) at points (m, 2)."""
        mu, sd = sgp.predict_numpy(pts)
        prev = np.asarray(s.prev_mm, dtype=float)
        dist = np.hypot(pts[:, 0] - prev[0], pts[:, 1] - prev[1])
        return np.array([
            objective_at(consts, w, float(sd[k]), abs(float(mu[k]) - s.level), float(dist[k]), float(rots[k]))
            for k in range(len(pts))
        ])

    def _diverse(self, P: np.ndarray, ranked: np.ndarray, sep_mm: float) -> list[int]:
        """The first ``starts`` of ``ranked`` that are ``sep_mm`` apart (neighbouring grid
        points lead IPOPT to the same local optimum); topped up in rank order if too few."""
        chosen: list[int] = []
        for j in ranked:
            if len(chosen) == self.starts:
                break
            if all(np.hypot(*(P[j] - P[c])) >= sep_mm for c in chosen):
                chosen.append(int(j))
        for j in ranked:
            if len(chosen) == self.starts:
                break
            if int(j) not in chosen:
                chosen.append(int(j))
        return chosen

    @staticmethod
    def _call(nlp: NLP, x0, P, lbx, ubx, lbg, ubg):
        """One IPOPT solve (a seam for tests that force failures)."""
        return nlp.solver(x0=x0, p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)

    # ---------------------------------------------------- numerical checking
    def _accept(self, s: StepState, p: np.ndarray):
        """``(point_mm, joints_deg, rotation_deg)`` executed for the NLP's point ``p``
        if every constraint holds there (or a little closer to x_{t−1}), else None."""
        prev = np.asarray(s.prev_mm, dtype=float)
        for shrink in (0.0, 1e-7, 1e-5, 1e-3, 1e-2):
            pt = prev + (1.0 - shrink) * (p - prev)
            res = self._check(s, pt)
            if res is not None:
                return pt, res[0], res[1]
        return None

    def _check(self, s: StepState, p: np.ndarray):
        """(joints_deg or None, rotation_deg) if the move to p satisfies every limit, else None."""
        prev = np.asarray(s.prev_mm, dtype=float)
        if not bool(self._context.workspace.contains(p[None, :], tol_mm=0.0)[0]):
            return None
        if float(np.hypot(*(p - prev))) > s.step_limit_mm:
            return None
        robot = self._robot
        if self._mode == "task":
            beta = float(np.asarray(robot.base_angle_deg(p[None, :]))[0])
            rot = float(rotation_deg(s.prev_base_deg, beta))
            return (None, rot) if rot <= s.rotation_limit_deg else None
        try:
            q_deg = np.asarray(robot.joints_deg(p[None, :]), dtype=float)[0]
        except ValueError:  # unreachable with the probe normal to the tissue
            return None
        if np.any(q_deg < robot.joint_lower_deg) or np.any(q_deg > robot.joint_upper_deg):
            return None
        rot = abs(float(q_deg[0]) - s.prev_base_deg)
        if rot > s.rotation_limit_deg:
            return None
        tip, axis = robot.fk_tip_m(np.deg2rad(q_deg))
        x_mm, y_mm, h_mm = robot.to_plane_mm(tip)
        if max(abs(x_mm - p[0]), abs(y_mm - p[1]), abs(h_mm)) > POS_TOL_MM:
            return None
        n = robot.tissue_frame[:3, 2]
        tang = axis - n * float(axis @ n)
        if float(np.linalg.norm(tang)) > AXIS_TOL or float(axis @ n) > 0:
            return None
        return q_deg, rot
