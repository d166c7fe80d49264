"""UR5 model, frames and the numeric inverse kinematics (pinocchio; metres and radians inside)."""

from __future__ import annotations

import functools
import importlib.metadata
import pathlib
import site
import sys
from collections.abc import Sequence

import numpy as np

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


def tool_frame_id(model) -> int:
    return int(model.getFrameId(TOOL_FRAME))


# --------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------
def unit_vector(v, name: str) -> np.ndarray:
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
    n = unit_vector(normal, "normal")
    x = np.asarray(x_axis, dtype=float).reshape(3)
    x = x - n * float(x @ n)
    x = unit_vector(x, "x_axis (projected on the tissue plane)")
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


def check_frame(T) -> np.ndarray:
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
def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class IKSolver:
    """Newton / damped-least-squares IK for the probe tip (full 6-D pose)."""

    def __init__(self, model, tcp_offset_m: np.ndarray, R_des: np.ndarray):
        import pinocchio as pin

        self.pin = pin
        self.model = model
        self.data = model.createData()
        self.fid = tool_frame_id(model)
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
            J[:3] -= skew(r) @ J[3:]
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


def grid_tree_order(points: np.ndarray, root: int):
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


def default_tissue_frame() -> np.ndarray:
    return tissue_frame()
