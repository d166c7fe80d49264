"""Symbolic forward kinematics for CasADi, built from the pinocchio model (the PyPI `pin` wheel has no pinocchio.casadi)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .kinematics import (
    DEFAULT_TCP_OFFSET_M,
    TOOL_FRAME,
    check_frame,
    default_tissue_frame,
    load_ur5_model,
)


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

    T = default_tissue_frame() if tissue_frame is None else check_frame(tissue_frame)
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
