"""UR5 kinematics for the palpation patch: URDF lookup, grid IK cache, symbolic FK.

Units
-----
Public interfaces use millimetres and degrees (``points_mm``, ``joints_deg``).
Metres and radians are used only at the pinocchio / CasADi boundary
(``tissue_frame`` 4x4 in metres, ``tcp_offset_m``, ``fk_tip_m(q_rad)``,
the CasADi functions' ``q`` input in radians).

Frames
------
"Robot base frame" here is pinocchio's world frame of the example-robot-data
UR5 model, i.e. the URDF ``base_link`` frame: z up along the shoulder-pan
axis, origin on the mounting flange.  (The URDF also has a frame called
``base`` - the ROS-Industrial controller base - which is ``base_link``
rotated by 180 deg about z; we do NOT use it.)

The tissue frame (4x4, metres) has its origin at the patch centre, x/y in the
table plane and z = the outward surface normal (pointing up out of the
tissue).  Patch points ``(x_mm, y_mm)`` live in that frame at height 0.

The probe is rigidly attached to ``tool0``; its tip is at ``tcp_offset_m`` in
the ``tool0`` frame (default 10 cm along tool0 z) and the probe axis is
tool0's z axis, which must point INTO the tissue (along ``-normal``).

Rotation about the probe axis
-----------------------------
It is fixed (not left free): the tool0 orientation is
``R = Rz_tissue(probe_yaw_deg) @ [x_t, -y_t, -n]``, i.e. with the default
``probe_yaw_deg = 0`` tool0's x axis is the tissue x axis, its y axis the
tissue -y axis and its z axis (the probe axis) the tissue -normal.  Fixing
the yaw makes the IK a square 6x6 problem (a unique solution per
shoulder/elbow/wrist branch, plain Newton converges quadratically) and keeps
the tactile sensor's image axes aligned with the patch axes at every press,
which is what one wants when stitching palpation images.  The wrist-3 joint
absorbs the shoulder-pan rotation (q5 - q0 is constant up to the tissue
yaw for a horizontal patch).
"""

from __future__ import annotations

import functools
import importlib.metadata
import pathlib
import site
import sys
from collections.abc import Sequence

import numpy as np

__all__ = [
    "DEFAULT_HOME_JOINTS_DEG",
    "DEFAULT_TCP_OFFSET_M",
    "PATCH_CENTER_X_M",
    "TABLE_Z_M",
    "TOOL_FRAME",
    "UR5Robot",
    "casadi_fk",
    "casadi_tip_in_plane_mm",
    "load_ur5_model",
    "probe_rotation",
    "shoulder_offset_m",
    "tissue_frame",
    "ur5_urdf_path",
]

#: Height of the tissue surface (patch plane) in the base frame [m].
#: The shoulder-lift axis is at z = 0.089159 m; with a 10 cm probe, a patch
#: at z = 0 puts the wrist ~0.28 m above the table, the elbow well bent
#: (~90-100 deg) and every point of the 50 x 50 mm patch far from the reach
#: boundary, the inner (shoulder-offset) cylinder and the wrist singularity.
TABLE_Z_M = 0.0
#: Patch centre distance in front of the base along base +x [m].
PATCH_CENTER_X_M = 0.40
#: Probe tip in the tool0 frame [m] (a 10 cm probe along tool0 z).
DEFAULT_TCP_OFFSET_M = (0.0, 0.0, 0.10)
#: Seed for the first (centre) IK solve: the usual UR "tool pointing down"
#: pose, shoulder-left / elbow-up / wrist-down branch.
DEFAULT_HOME_JOINTS_DEG = (0.0, -90.0, 90.0, -90.0, -90.0, 0.0)
#: Name of the flange frame in the example-robot-data UR5 URDF.
TOOL_FRAME = "tool0"

_URDF_REL = pathlib.Path("robots/ur_description/urdf/ur5_robot.urdf")
_ERD_SHARE_REL = pathlib.Path("cmeel.prefix/share/example-robot-data")


# --------------------------------------------------------------------------
# Model loading
# --------------------------------------------------------------------------
def ur5_urdf_path() -> pathlib.Path:
    """Return the path of ``ur5_robot.urdf`` installed by ``example-robot-data``.

    Looks first in the installed files of the ``example-robot-data``
    distribution (``importlib.metadata``), then in every site-packages /
    prefix directory under ``cmeel.prefix/share/example-robot-data``.

    Raises
    ------
    FileNotFoundError
        If the URDF cannot be found (``pip install example-robot-data``).
    """
    tried: list[str] = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
        for f in dist.files or ():
            if str(f).replace("\\", "/").endswith(_URDF_REL.as_posix()):
                p = pathlib.Path(dist.locate_file(f))
                if p.is_file():
                    return p
                tried.append(str(p))
    except importlib.metadata.PackageNotFoundError:
        tried.append("<distribution 'example-robot-data' not installed>")

    roots: list[pathlib.Path] = []
    # (old virtualenv `site` modules lack these functions)
    roots += [pathlib.Path(p) for p in getattr(site, "getsitepackages", list)()]
    user_site = getattr(site, "getusersitepackages", lambda: None)()
    if user_site:
        roots.append(pathlib.Path(user_site))
    roots += [pathlib.Path(p) for p in sys.path if p]
    for prefix in {sys.prefix, sys.exec_prefix, getattr(sys, "base_prefix", sys.prefix)}:
        pre = pathlib.Path(prefix)
        roots.append(pre)
        roots += list(pre.glob("lib/python*/site-packages"))
    seen: set[pathlib.Path] = set()
    for root in roots:
        for cand in (
            root / _ERD_SHARE_REL / _URDF_REL,
            root / "share/example-robot-data" / _URDF_REL,
        ):
            if cand in seen:
                continue
            seen.add(cand)
            if cand.is_file():
                return cand
            tried.append(str(cand))
    raise FileNotFoundError(
        "UR5 URDF (ur_description/urdf/ur5_robot.urdf) not found; "
        "install it with `pip install example-robot-data`. "
        f"Looked in {len(tried)} places, e.g. {tried[:3]}"
    )


@functools.lru_cache(maxsize=None)  # noqa: UP033 - explicit lru_cache by design
def load_ur5_model():
    """Load (once) the UR5 pinocchio ``Model`` from the example-robot-data URDF.

    The model is shared between callers: do not mutate it.  The tool frame is
    ``tool0`` (see :data:`TOOL_FRAME`).
    """
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(ur5_urdf_path()))
    if not model.existFrame(TOOL_FRAME):  # pragma: no cover
        raise RuntimeError(f"UR5 model has no frame {TOOL_FRAME!r}")
    return model


def _tool_frame_id(model) -> int:
    return int(model.getFrameId(TOOL_FRAME))


# --------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------
def _unit(v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"{name} must be a finite non-zero 3-vector, got {v}")
    return v / n


def tissue_frame(
    center_m: Sequence[float] = (PATCH_CENTER_X_M, 0.0, TABLE_Z_M),
    normal: Sequence[float] = (0.0, 0.0, 1.0),
    x_axis: Sequence[float] = (1.0, 0.0, 0.0),
) -> np.ndarray:
    """4x4 homogeneous transform (metres) of the tissue frame in the base frame.

    Columns: patch x axis, patch y axis, outward normal (patch z, pointing up
    out of the tissue), origin = patch centre.  ``x_axis`` is projected onto
    the plane (default: base +x); ``y = normal x x``.

    Default: centre 0.40 m in front of the base on a horizontal table at
    ``z = TABLE_Z_M`` (0.0 m, i.e. 89 mm below the shoulder-lift axis),
    x along base +x, normal = base +z.
    """
    n = _unit(normal, "normal")
    x = np.asarray(x_axis, dtype=float).reshape(3)
    x = x - n * float(x @ n)
    x = _unit(x, "x_axis (projected on the tissue plane)")
    y = np.cross(n, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, n
    T[:3, 3] = np.asarray(center_m, dtype=float).reshape(3)
    return T


def probe_rotation(tissue_frame_m: np.ndarray, probe_yaw_deg: float = 0.0) -> np.ndarray:
    """Desired tool0 rotation (base frame) for pressing into ``tissue_frame_m``.

    z_tool = -normal; at yaw 0, x_tool = tissue x and y_tool = tissue -y.
    ``probe_yaw_deg`` rotates the tool about the tissue normal.
    """
    T = np.asarray(tissue_frame_m, dtype=float)
    R_t = T[:3, :3]
    c, s = np.cos(np.deg2rad(probe_yaw_deg)), np.sin(np.deg2rad(probe_yaw_deg))
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return R_t @ Rz @ np.diag([1.0, -1.0, -1.0])


def _check_frame(T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"tissue_frame must be 4x4, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ValueError("tissue_frame rotation block must be a proper rotation matrix")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError("tissue_frame last row must be [0, 0, 0, 1]")
    return T.copy()


def shoulder_offset_m(model=None) -> float:
    """Lateral offset of the wrist from the shoulder-pan axis (UR 'd4') [m].

    Sum of the joint-placement translations along the (pan-rotated) y axis of
    joints 2..5 (shoulder_lift, elbow, wrist_1, wrist_2) - the axes of joints
    2, 3 and 4 are all that y axis, so those offsets never change: for the
    UR5 0.13585 - 0.1197 + 0.093 = 0.10915 m.  Points whose wrist-3 origin is
    closer than this to the pan axis are unreachable (the inner cylinder).
    """
    model = load_ur5_model() if model is None else model
    return float(sum(model.jointPlacements[i].translation[1] for i in (2, 3, 4, 5)))


# --------------------------------------------------------------------------
# Numeric IK
# --------------------------------------------------------------------------
def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class _IKSolver:
    """Newton / damped-least-squares IK for the probe tip (full 6-D pose)."""

    def __init__(self, model, tcp_offset_m: np.ndarray, R_des: np.ndarray):
        import pinocchio as pin

        self.pin = pin
        self.model = model
        self.data = model.createData()
        self.fid = _tool_frame_id(model)
        self.tcp = np.asarray(tcp_offset_m, dtype=float).reshape(3)
        self.R_des = R_des
        self.lo = model.lowerPositionLimit.copy()
        self.hi = model.upperPositionLimit.copy()
        self.lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def tip(self, q: np.ndarray):
        pin = self.pin
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.fid]
        R = M.rotation
        return M.translation + R @ self.tcp, R

    def solve(self, p_des: np.ndarray, q_seed: np.ndarray, tol: float = 1e-11, max_iter: int = 50):
        """Newton IK from ``q_seed`` (rad) to tip position ``p_des`` (m, base frame).

        Returns ``(q, converged, pos_err_m, rot_err_rad, iterations)``.  Newton
        steps with a 0.5 rad trust region; Levenberg-Marquardt damping kicks in
        only if the error stops decreasing (near singularities / boundary).
        """
        pin, model, data, fid = self.pin, self.model, self.data, self.fid
        q = np.array(q_seed, dtype=float)
        R_des = self.R_des
        e = np.zeros(6)
        lam2 = 0.0
        prev = np.inf
        it = 0
        while True:
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacement(model, data, fid)
            M = data.oMf[fid]
            R = M.rotation
            r = R @ self.tcp
            e[:3] = p_des - (M.translation + r)
            e[3:] = pin.log3(R_des @ R.T)
            en = float(np.linalg.norm(e))
            if en < tol or it >= max_iter:
                break
            if en > 0.9 * prev:
                lam2 = max(1e-6, 10.0 * lam2)
            elif lam2:
                lam2 = 0.0 if lam2 < 1e-9 else 0.1 * lam2
            prev = en
            J = pin.getFrameJacobian(model, data, fid, self.lwa)
            J[:3] -= _skew(r) @ J[3:]
            dq = None
            if lam2 == 0.0:
                try:
                    dq = np.linalg.solve(J, e)
                except np.linalg.LinAlgError:
                    lam2 = 1e-6
            if dq is None:
                dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)
            step = float(np.max(np.abs(dq)))
            if step > 0.5:  # trust region on the joint step (rad)
                dq *= 0.5 / step
            q += dq
            it += 1
        pos_err = float(np.linalg.norm(e[:3]))
        rot_err = float(np.linalg.norm(e[3:]))
        ok = bool(en < 1e-9)
        return q, ok, pos_err, rot_err, it

    def within_limits(self, q: np.ndarray) -> bool:
        return bool(np.all(q >= self.lo) and np.all(q <= self.hi))


def _grid_tree_order(points: np.ndarray, root: int):
    """Breadth-first order and parent of each point in a nearest-neighbour tree.

    The tree is the minimum spanning tree of the k-nearest-neighbour graph, so
    every point (except the root) is seeded by a close, already-solved
    neighbour.  Points in components not connected to the root get parent -1
    and are handled by the caller (seeded from the nearest solved point).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, minimum_spanning_tree
    from scipy.spatial import cKDTree

    n = len(points)
    if n == 1:
        return np.array([root]), np.array([-1])
    k = min(9, n)
    dist, idx = cKDTree(points).query(points, k=k)
    rows = np.repeat(np.arange(n), k - 1)
    cols = idx[:, 1:].ravel()
    w = dist[:, 1:].ravel() + 1e-12  # zero weights would be dropped (duplicates)
    G = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
    G = G.maximum(G.T)
    T = minimum_spanning_tree(G)
    order, pred = breadth_first_order(T, root, directed=False, return_predecessors=True)
    parent = np.full(n, -1)
    parent[order[1:]] = pred[order[1:]]
    missing = np.setdiff1d(np.arange(n), order)
    return np.concatenate([order, missing]), parent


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
        T = _default_tissue_frame() if tissue_frame is None else _check_frame(tissue_frame)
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
        self._ik = _IKSolver(self.model, self.tcp_offset_m, self.probe_rotation)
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
        return casadi_fk(self.model, self.tcp_offset_m)

    def casadi_tip_in_plane_mm(self):
        """:func:`casadi_tip_in_plane_mm` for this robot's tissue frame and tcp offset."""
        return casadi_tip_in_plane_mm(self.tissue_frame, self.model, self.tcp_offset_m)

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
        origin = np.round(self.tissue_frame[:3, 3], 4).tolist()
        head = (
            f"UR5: {len(bad)} of {n_total} patch points are unreachable with the probe "
            f"normal to the tissue (tissue origin {origin} m, "
            f"tcp offset {self.tcp_offset_m.tolist()} m):"
        )
        lines = [head]
        for p, reason in bad[:10]:
            lines.append(f"  ({p[0]:.3f}, {p[1]:.3f}) mm: {reason}")
        if len(bad) > 10:
            lines.append(f"  ... and {len(bad) - 10} more")
        return "\n".join(lines)

    def _solve_grid(self) -> np.ndarray:
        pts = self._grid_mm
        n = len(pts)
        root = int(np.argmin(np.einsum("ij,ij->i", pts, pts)))
        order, parent = _grid_tree_order(pts, root)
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


def _default_tissue_frame() -> np.ndarray:
    return tissue_frame()


# --------------------------------------------------------------------------
# Symbolic FK for CasADi (the PyPI `pin` wheel has no pinocchio.casadi)
# --------------------------------------------------------------------------
def _clean(a: np.ndarray, eps: float = 1e-15) -> np.ndarray:
    """Numpy -> list-of-floats with round-off zeros (e.g. cos(pi/2)) made exact."""
    a = np.array(a, dtype=float)
    a[np.abs(a) < eps] = 0.0
    return a


def _casadi_rot(axis: np.ndarray, c, s):
    """Rotation about a unit ``axis`` given cos/sin (CasADi expressions)."""
    import casadi as ca

    x, y, z = (float(v) for v in axis)
    K = ca.DM([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    if np.count_nonzero(axis) == 1:  # aligned axis: write it out, keeps SX small
        i = int(np.flatnonzero(axis)[0])
        sg = float(np.sign(axis[i]))
        R = ca.SX.eye(3)
        j, k = (i + 1) % 3, (i + 2) % 3
        R[j, j] = c
        R[k, k] = c
        R[k, j] = sg * s
        R[j, k] = -sg * s
        return R
    return ca.SX.eye(3) + s * K + (1 - c) * ca.mtimes(K, K)


def _joint_motion(joint):
    """``('R'|'P', unit axis)`` for a 1-dof pinocchio joint model."""
    name = joint.shortname()
    aligned = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return "R", np.array(aligned[name[-1]])
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return "P", np.array(aligned[name[-1]])
    if name == "JointModelRevoluteUnaligned":
        ax = np.asarray(joint.extract().axis, dtype=float)
        return "R", ax / np.linalg.norm(ax)
    if name == "JointModelPrismaticUnaligned":
        ax = np.asarray(joint.extract().axis, dtype=float)
        return "P", ax / np.linalg.norm(ax)
    raise NotImplementedError(f"casadi_fk: joint type {name} is not supported")


def _casadi_frame_pose(model, frame_name: str, q):
    """Symbolic (R, p) of ``frame_name`` in the world frame, walking the model."""
    import casadi as ca

    njoints = model.njoints
    Rs = [ca.SX.eye(3)] + [None] * (njoints - 1)
    ps = [ca.SX.zeros(3, 1)] + [None] * (njoints - 1)
    for i in range(1, njoints):
        jm = model.joints[i]
        if jm.nq != 1:
            raise NotImplementedError(f"casadi_fk: joint {model.names[i]} has nq={jm.nq}")
        kind, axis = _joint_motion(jm)
        qi = q[jm.idx_q]
        par = model.parents[i]
        M = model.jointPlacements[i]
        Rp = ca.mtimes(Rs[par], ca.DM(_clean(M.rotation)))
        pp = ps[par] + ca.mtimes(Rs[par], ca.DM(_clean(M.translation)))
        if kind == "R":
            Rs[i] = ca.mtimes(Rp, _casadi_rot(axis, ca.cos(qi), ca.sin(qi)))
            ps[i] = pp
        else:
            Rs[i] = Rp
            ps[i] = pp + ca.mtimes(Rp, ca.DM(axis)) * qi
    f = model.frames[model.getFrameId(frame_name)]
    j = f.parentJoint
    R = ca.mtimes(Rs[j], ca.DM(_clean(f.placement.rotation)))
    p = ps[j] + ca.mtimes(Rs[j], ca.DM(_clean(f.placement.translation)))
    return R, p


def casadi_fk(model=None, tcp_offset_m: Sequence[float] = DEFAULT_TCP_OFFSET_M):
    """CasADi ``Function('ur5_fk', [q], [tip_m, axis])``: q (6,) [rad] -> base-frame
    probe-tip position (3,) [m] and probe axis (3,) (tool0 z, unit).

    Built by walking the pinocchio model's joint placements / joint axes and
    the ``tool0`` frame placement, so it matches ``pin.forwardKinematics`` to
    round-off.  SX graph; cheap to evaluate and to differentiate.
    """
    import casadi as ca

    model = load_ur5_model() if model is None else model
    q = ca.SX.sym("q", model.nq)
    R, p = _casadi_frame_pose(model, TOOL_FRAME, q)
    tip = p + ca.mtimes(R, ca.DM(np.asarray(tcp_offset_m, dtype=float).reshape(3)))
    return ca.Function("ur5_fk", [q], [tip, R[:, 2]], ["q"], ["tip_m", "axis"])


def casadi_tip_in_plane_mm(
    tissue_frame: np.ndarray | None = None,
    model=None,
    tcp_offset_m: Sequence[float] = DEFAULT_TCP_OFFSET_M,
):
    """CasADi ``Function('ur5_tip_plane', [q], [tip_mm, align_err, axis_tangent])``.

    - ``tip_mm`` (3,): probe tip in the tissue frame, ``(x_mm, y_mm, height_mm)``
      (height along the outward normal; negative = indentation).
    - ``align_err`` (1,): ``1 - dot(axis, -normal)`` = 1 - cos(tilt), >= 0.
    - ``axis_tangent`` (2,): the axis's components along the tissue x / y axes
      (= sin(tilt) direction).  Prefer ``axis_tangent == 0`` as an NLP equality
      constraint: ``align_err`` has a zero gradient at perfect alignment, which
      breaks constraint qualification (LICQ) in IPOPT-type solvers.

    ``q`` is in radians (the CasADi boundary).
    """
    import casadi as ca

    T = _default_tissue_frame() if tissue_frame is None else _check_frame(tissue_frame)
    fk = casadi_fk(model, tcp_offset_m)
    q = ca.SX.sym("q", fk.size1_in(0))
    tip, axis = fk(q)
    Rt = ca.DM(T[:3, :3])
    local_mm = ca.mtimes(Rt.T, tip - ca.DM(T[:3, 3])) * 1e3
    n = ca.DM(T[:3, 2])
    align = 1 - ca.dot(axis, -n)
    tang = ca.vertcat(ca.dot(axis, ca.DM(T[:3, 0])), ca.dot(axis, ca.DM(T[:3, 1])))
    return ca.Function(
        "ur5_tip_plane",
        [q],
        [local_mm, align, tang],
        ["q"],
        ["tip_mm", "align_err", "axis_tangent"],
    )
