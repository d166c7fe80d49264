"""The UR5 robot model of the planner: IK cached on the grid, base angle = shoulder pan (mm, deg outside)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import symbolic
from .kinematics import (
    DEFAULT_HOME_JOINTS_DEG,
    DEFAULT_TCP_OFFSET_M,
    IKSolver,
    check_frame,
    default_tissue_frame,
    grid_tree_order,
    load_ur5_model,
    probe_rotation,
    shoulder_offset_m,
)


# --------------------------------------------------------------------------
# Robot wrapper with the grid IK cache
# --------------------------------------------------------------------------
class UR5Robot:
    """UR5 with a probe pressing a tissue patch: IK cache over a grid of points.

    Parameters
    ----------
    grid_points_mm : (N, 2) array
        Patch points (tissue-frame x, y in mm; the tissue surface is height 0).
    tissue_frame : (4, 4) array, metres, optional
        Tissue frame in the robot base frame; default :func:`tissue_frame()`.
    tcp_offset_m : 3-vector
        Probe tip in the ``tool0`` frame [m].
    home_joints_deg : 6-vector, optional
        Seed of the first IK solve (the grid point nearest the patch centre);
        it selects the shoulder / elbow / wrist branch used everywhere.
        Default :data:`DEFAULT_HOME_JOINTS_DEG`.
    probe_yaw_deg : float, keyword-only
        Fixed rotation of the tool about the probe axis (see module docstring).

    IK: tip on the grid point, tool0 z (the probe axis) along ``-normal``,
    tool0 x along the (yawed) tissue x.  Solved by Newton with pinocchio's
    frame Jacobian, in breadth-first order over a nearest-neighbour spanning
    tree rooted at the point nearest the patch centre, each solve seeded by
    its (already solved) tree parent - so all joints, in particular the
    shoulder pan, vary continuously over the grid on a single branch.
    Converged to ||pose error|| < 1e-11 (m, rad).  Unreachable points raise
    :class:`ValueError` naming the points (mm) and the reason.
    """

    name = "ur5"

    def __init__(
        self,
        grid_points_mm: np.ndarray,
        tissue_frame: np.ndarray | None = None,
        tcp_offset_m: Sequence[float] = DEFAULT_TCP_OFFSET_M,
        home_joints_deg: Sequence[float] | None = None,
        *,
        probe_yaw_deg: float = 0.0,
    ):
        pts = np.asarray(grid_points_mm, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
            raise ValueError(f"grid_points_mm must have shape (N, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("grid_points_mm must be finite")
        T = default_tissue_frame() if tissue_frame is None else check_frame(tissue_frame)
        self.model = load_ur5_model()
        self.tissue_frame = T
        self.tcp_offset_m = np.asarray(tcp_offset_m, dtype=float).reshape(3).copy()
        self.probe_yaw_deg = float(probe_yaw_deg)
        self.home_joints_deg = np.asarray(
            DEFAULT_HOME_JOINTS_DEG if home_joints_deg is None else home_joints_deg, dtype=float
        ).reshape(6)
        self.joint_lower_deg = np.rad2deg(self.model.lowerPositionLimit).copy()
        self.joint_upper_deg = np.rad2deg(self.model.upperPositionLimit).copy()
        self.joint_names = list(self.model.names[1:])
        self.probe_rotation = probe_rotation(T, self.probe_yaw_deg)
        self._ik = IKSolver(self.model, self.tcp_offset_m, self.probe_rotation)
        self._d4 = shoulder_offset_m(self.model)
        # constants of the cheap reachability pre-check (_unreachable_reason)
        R = self.probe_rotation
        w3Mt = self.model.frames[self._ik.fid].placement  # tool0 in wrist_3 joint frame
        self._tip_to_wrist3_m = R @ self.tcp_offset_m + R @ w3Mt.rotation.T @ w3Mt.translation
        self._shoulder_m = self.model.jointPlacements[1].translation.copy()
        self._reach_m = float(
            sum(np.linalg.norm(self.model.jointPlacements[i].translation) for i in range(2, 7))
        )
        self._grid_mm = pts.copy()
        self._grid_mm.setflags(write=False)
        from scipy.spatial import cKDTree

        self._tree = cKDTree(pts)
        self._grid_q = self._solve_grid()
        self._grid_q.setflags(write=False)
        self._grid_q_deg = np.rad2deg(self._grid_q)
        self._grid_q_deg.setflags(write=False)

    # ---------------------------------------------------------------- frames
    def plane_to_base_m(
        self, points_mm: np.ndarray, height_mm: float | np.ndarray = 0.0
    ) -> np.ndarray:
        """Tissue-frame points (x_mm, y_mm[, height]) -> base-frame positions (n, 3) [m]."""
        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        h = np.broadcast_to(np.asarray(height_mm, dtype=float), (len(P),))
        local = np.column_stack([P[:, 0], P[:, 1], h]) * 1e-3
        T = self.tissue_frame
        return local @ T[:3, :3].T + T[:3, 3]

    def to_plane_mm(self, position_m: np.ndarray):
        """Base-frame position(s) [m] -> ``(x_mm, y_mm, height_mm)`` in the tissue frame.

        ``position_m`` of shape (3,) gives three floats; (n, 3) gives three (n,) arrays.
        Height is along the outward normal (negative = inside the tissue).
        """
        p = np.asarray(position_m, dtype=float)
        T = self.tissue_frame
        local = (p - T[:3, 3]) @ T[:3, :3] * 1e3
        if local.ndim == 1:
            return float(local[0]), float(local[1]), float(local[2])
        return local[..., 0], local[..., 1], local[..., 2]

    # -------------------------------------------------------------------- FK
    def fk_tip_m(self, q_rad: np.ndarray):
        """Numeric FK: ``(tip_position_m (3,), probe_axis (3,))`` in the base frame."""
        p, R = self._ik.tip(np.asarray(q_rad, dtype=float).reshape(6))
        return p.copy(), R[:, 2].copy()

    def casadi_fk(self):
        """:func:`casadi_fk` with this robot's tcp offset (q [rad] -> tip [m], axis)."""
        return symbolic.casadi_fk(self.model, self.tcp_offset_m)

    def casadi_tip_in_plane_mm(self):
        """:func:`casadi_tip_in_plane_mm` for this robot's tissue frame and tcp offset."""
        return symbolic.casadi_tip_in_plane_mm(self.tissue_frame, self.model, self.tcp_offset_m)

    # -------------------------------------------------------------------- IK
    @property
    def grid_points_mm(self) -> np.ndarray:
        return self._grid_mm

    @property
    def grid_joints_deg(self) -> np.ndarray:
        """(N, 6) cached IK solutions of the grid points [deg]."""
        return self._grid_q_deg

    @property
    def grid_base_angle_deg(self) -> np.ndarray:
        """(N,) shoulder-pan angle (joint 0) at the grid points [deg]."""
        return self._grid_q_deg[:, 0]

    def joints_deg(self, points_mm: np.ndarray) -> np.ndarray:
        """IK joint configurations (n, 6) [deg] for patch points (n, 2) [mm].

        Grid points come from the cache; other points are solved exactly,
        warm-started from the nearest grid point's solution (same branch).
        """
        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        if P.ndim != 2 or P.shape[1] != 2:
            raise ValueError(f"points_mm must have shape (n, 2), got {np.shape(points_mm)}")
        dist, nn = self._tree.query(P)
        out = self._grid_q_deg[nn].copy()
        off = np.flatnonzero(dist > 1e-9)
        if len(off):
            targets = self.plane_to_base_m(P[off])
            seeds_at = self.plane_to_base_m(self._grid_mm[nn[off]])
            bad = []
            for j, i in enumerate(off):
                q, ok, reason = self._solve_point(targets[j], self._grid_q[nn[i]], seeds_at[j])
                if not ok:
                    bad.append((P[i], reason))
                else:
                    out[i] = np.rad2deg(q)
            if bad:
                raise ValueError(self._format_failures(bad, len(P)))
        return out

    def base_angle_deg(self, points_mm: np.ndarray) -> np.ndarray:
        """Shoulder-pan angle (joint 0) [deg] at patch points (n, 2) [mm]."""
        return self.joints_deg(points_mm)[:, 0]

    # -------------------------------------------------------------- internals
    def _unreachable_reason(self, p_tip: np.ndarray) -> str | None:
        """Cheap necessary-condition checks; ``None`` if the point may be reachable."""
        # wrist-3 joint origin: fixed offset from the tip since the tool pose is fixed
        w = p_tip - self._tip_to_wrist3_m
        r_xy = float(np.hypot(w[0], w[1]))
        if r_xy < abs(self._d4) - 1e-9:
            return (
                f"inside the inner cylinder: wrist-3 centre {r_xy * 1e3:.1f} mm from the "
                f"shoulder-pan axis < shoulder offset d4 = {abs(self._d4) * 1e3:.2f} mm"
            )
        dist = float(np.linalg.norm(w - self._shoulder_m))
        if dist > self._reach_m:
            return (
                f"beyond reach: wrist-3 centre {dist * 1e3:.1f} mm from the shoulder > "
                f"max {self._reach_m * 1e3:.1f} mm"
            )
        return None

    def _solve_point(self, p_des: np.ndarray, q_seed: np.ndarray, p_seed: np.ndarray | None = None):
        """Solve one point; returns ``(q_rad, ok, reason)``."""
        reason = self._unreachable_reason(p_des)
        if reason is not None:
            return q_seed, False, reason
        q, ok, pe, re, _ = self._ik.solve(p_des, q_seed)
        jumped = ok and float(np.max(np.abs(q - q_seed))) > np.deg2rad(30.0)
        if (not ok or jumped) and p_seed is not None:
            # continuation: walk the target from the seed's point in sub-steps
            qc = np.array(q_seed, dtype=float)
            for s in np.linspace(0.0, 1.0, 9)[1:]:
                qc, ok, pe, re, _ = self._ik.solve((1 - s) * p_seed + s * p_des, qc)
                if not ok:
                    break
            if ok:
                q = qc
        if not ok:
            return (
                q,
                False,
                (
                    f"IK did not converge (outside the workspace, or at a singularity / joint "
                    f"limit; best position error {pe * 1e3:.3g} mm, axis error {np.rad2deg(re):.3g} deg)"
                ),
            )
        if not self._ik.within_limits(q):
            return (
                q,
                False,
                (
                    "solution violates joint limits: q = "
                    + np.array2string(np.rad2deg(q), precision=1)
                    + " deg"
                ),
            )
        return q, True, ""

    def _format_failures(self, bad, n_total: int) -> str:
        origin = [round(float(a) * 1e3, 1) for a in self.tissue_frame[:3, 3]]
        tcp = [round(float(a) * 1e3, 1) for a in self.tcp_offset_m]
        head = (
            f"UR5: {len(bad)} of {n_total} patch points are unreachable with the probe "
            f"normal to the tissue (tissue origin {origin} mm, tcp offset {tcp} mm)"
        )
        if len(bad) == 1:  # one point (a told probe off the grid): one line
            p, reason = bad[0]
            return f"{head}: ({p[0]:.3f}, {p[1]:.3f}) mm: {reason}"
        lines = [head + ":"]
        for p, reason in bad[:10]:
            lines.append(f"  ({p[0]:.3f}, {p[1]:.3f}) mm: {reason}")
        if len(bad) > 10:
            lines.append(f"  ... and {len(bad) - 10} more")
        return "\n".join(lines)

    def _solve_grid(self) -> np.ndarray:
        pts = self._grid_mm
        n = len(pts)
        root = int(np.argmin(np.einsum("ij,ij->i", pts, pts)))
        order, parent = grid_tree_order(pts, root)
        targets = self.plane_to_base_m(pts)
        Q = np.zeros((n, 6))
        solved = np.zeros(n, dtype=bool)
        bad = []
        home = np.deg2rad(self.home_joints_deg)
        for i in order:
            par = parent[i]
            if i == root:
                seed, p_seed = home, None
            elif par >= 0:
                seed, p_seed = Q[par], targets[par]
            else:  # other connected component: nearest solved point
                cand = np.flatnonzero(solved)
                if len(cand):
                    j = cand[np.argmin(np.linalg.norm(pts[cand] - pts[i], axis=1))]
                    seed, p_seed = Q[j], targets[j]
                else:
                    seed, p_seed = home, None
            q, ok, reason = self._solve_point(targets[i], seed, p_seed)
            Q[i] = q  # failed points still pass their seed on to their children
            if ok:
                solved[i] = True
            else:
                bad.append((pts[i], reason))
        if bad:
            bad.sort(key=lambda b: (b[0][0], b[0][1]))
            raise ValueError(self._format_failures(bad, n))
        return Q
