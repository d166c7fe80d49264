"""Tests for rasec_opt.ur5 (UR5 kinematics, grid IK cache, CasADi FK)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rasec_opt import ur5
from rasec_opt.ur5 import (
    UR5Robot,
    casadi_fk,
    casadi_tip_in_plane_mm,
    load_ur5_model,
    shoulder_offset_m,
    tissue_frame,
    ur5_urdf_path,
)

POS_TOL_M = 1e-6
AXIS_TOL_RAD = 1e-6


def _grid(n: int = 51, half_mm: float = 25.0) -> np.ndarray:
    g = np.linspace(-half_mm, half_mm, n)
    X, Y = np.meshgrid(g, g, indexing="ij")  # point index = i * n + j, x = g[i], y = g[j]
    return np.column_stack([X.ravel(), Y.ravel()])


@pytest.fixture(scope="module")
def robot() -> UR5Robot:
    return UR5Robot(_grid(51))


def _pin_tip(model, data, q, tcp):
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    M = data.oMf[model.getFrameId("tool0")]
    return M.translation + M.rotation @ tcp, M.rotation[:, 2].copy(), M.rotation.copy()


def _angle(a, b) -> float:
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


# ---------------------------------------------------------------- model / frames
def test_urdf_found_and_model():
    p = ur5_urdf_path()
    assert p.is_file() and p.name == "ur5_robot.urdf"
    m = load_ur5_model()
    assert m is load_ur5_model()  # cached
    assert m.nq == 6 and m.existFrame("tool0")


def test_urdf_missing_message(monkeypatch, tmp_path):
    import importlib.metadata
    import site
    import sys

    def _nodist(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", _nodist)
    monkeypatch.setattr(site, "getsitepackages", lambda: [str(tmp_path)])
    monkeypatch.setattr(site, "getusersitepackages", lambda: str(tmp_path))
    monkeypatch.setattr(sys, "path", [str(tmp_path)])
    monkeypatch.setattr(sys, "prefix", str(tmp_path))
    monkeypatch.setattr(sys, "exec_prefix", str(tmp_path))
    monkeypatch.setattr(sys, "base_prefix", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="pip install example-robot-data"):
        ur5_urdf_path()


def test_tissue_frame_default():
    T = tissue_frame()
    assert T.shape == (4, 4)
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-15)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_allclose(T[:3, 3], [0.40, 0.0, ur5.TABLE_Z_M])
    np.testing.assert_allclose(T[:3, 2], [0, 0, 1])  # normal up
    shoulder_z = load_ur5_model().jointPlacements[1].translation[2]  # 0.089159 m
    assert ur5.TABLE_Z_M < shoulder_z


def test_tissue_frame_tilted_is_orthonormal():
    T = tissue_frame((0.4, 0.1, 0.0), normal=(0.1, 0.0, 1.0), x_axis=(1.0, 0.2, 0.0))
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(R[:, 2], np.array([0.1, 0, 1]) / np.hypot(0.1, 1), atol=1e-15)


def test_plane_round_trip(robot):
    P = np.array([[3.0, -7.5], [25.0, 25.0]])
    pos = robot.plane_to_base_m(P, height_mm=[-2.0, 1.0])
    x, y, h = robot.to_plane_mm(pos)
    np.testing.assert_allclose(np.column_stack([x, y]), P, atol=1e-12)
    np.testing.assert_allclose(h, [-2.0, 1.0], atol=1e-12)
    x0, y0, h0 = robot.to_plane_mm(robot.tissue_frame[:3, 3])
    assert (x0, y0, h0) == (0.0, 0.0, 0.0)


# ----------------------------------------------------------------------- CasADi
def test_casadi_fk_matches_pinocchio():
    model = load_ur5_model()
    data = model.createData()
    tcp = np.array([0.01, -0.02, 0.12])
    f = casadi_fk(tcp_offset_m=tcp)
    rng = np.random.default_rng(1234)
    Q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, size=(200, 6))
    P, A = f.map(len(Q))(Q.T)
    P, A = np.array(P).T, np.array(A).T
    for k, q in enumerate(Q):
        p_ref, a_ref, _ = _pin_tip(model, data, q, tcp)
        np.testing.assert_allclose(P[k], p_ref, atol=1e-9, rtol=0)
        np.testing.assert_allclose(A[k], a_ref, atol=1e-9, rtol=0)


def test_casadi_fk_default_and_robot_fk(robot):
    f = casadi_fk()
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        p, a = f(q)
        p_ref, a_ref = robot.fk_tip_m(q)
        np.testing.assert_allclose(np.array(p).ravel(), p_ref, atol=1e-12)
        np.testing.assert_allclose(np.array(a).ravel(), a_ref, atol=1e-12)


def test_casadi_fk_unaligned_revolute_joint():
    """The model walker also handles RevoluteUnaligned joints."""
    model = pin.Model()
    j1 = model.addJoint(
        0,
        pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])),
        pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([0.1, 0, 0.2])),
        "j1",
    )
    j2 = model.addJoint(j1, pin.JointModelRX(), pin.SE3(np.eye(3), np.array([0.0, 0.3, 0.0])), "j2")
    model.addFrame(
        pin.Frame("tool0", j2, 0, pin.SE3(np.eye(3), np.array([0, 0, 0.1])), pin.FrameType.OP_FRAME)
    )
    data = model.createData()
    f = casadi_fk(model, tcp_offset_m=(0.0, 0.0, 0.05))
    for q in np.random.default_rng(3).uniform(-3, 3, (20, 2)):
        p_ref, a_ref, _ = _pin_tip(model, data, q, np.array([0.0, 0.0, 0.05]))
        p, a = f(q)
        np.testing.assert_allclose(np.array(p).ravel(), p_ref, atol=1e-12)
        np.testing.assert_allclose(np.array(a).ravel(), a_ref, atol=1e-12)


def test_casadi_tip_in_plane(robot):
    g = robot.casadi_tip_in_plane_mm()
    g_default = casadi_tip_in_plane_mm()  # robot uses the default frame / tcp offset
    q_test = np.deg2rad(robot.grid_joints_deg[5] + 3.0)
    for a, b in zip(g(q_test), g_default(q_test)):
        np.testing.assert_allclose(np.array(a), np.array(b), atol=1e-12)
    idx = [0, 1300, 2600, 777]
    for i in idx:
        tip_mm, align, tang = g(np.deg2rad(robot.grid_joints_deg[i]))
        np.testing.assert_allclose(np.array(tip_mm).ravel()[:2], robot.grid_points_mm[i], atol=1e-6)
        assert abs(float(tip_mm[2])) < 1e-6
        assert abs(float(align)) < 1e-12
        np.testing.assert_allclose(np.array(tang).ravel(), 0.0, atol=1e-9)
    # a tilted configuration gives a positive alignment error
    q = np.deg2rad(robot.grid_joints_deg[1300] + [0, 0, 0, 10, 0, 0])
    _, align, tang = g(q)
    assert float(align) == pytest.approx(1 - np.cos(np.deg2rad(10)), rel=1e-9)
    assert np.linalg.norm(np.array(tang)) == pytest.approx(np.sin(np.deg2rad(10)), rel=1e-9)


# ---------------------------------------------------------------------- grid IK
def test_grid_ik_reaches_points(robot):
    model = load_ur5_model()
    data = model.createData()
    T = robot.tissue_frame
    normal = T[:3, 2]
    targets = robot.plane_to_base_m(robot.grid_points_mm)
    Q = np.deg2rad(robot.grid_joints_deg)
    assert Q.shape == (51 * 51, 6)
    pos_err = np.empty(len(Q))
    ax_err = np.empty(len(Q))
    for k, q in enumerate(Q):
        p, a, R = _pin_tip(model, data, q, robot.tcp_offset_m)
        pos_err[k] = np.linalg.norm(p - targets[k])
        ax_err[k] = _angle(a, -normal)
        # rotation about the probe axis: tool0 x along tissue x (probe_yaw_deg = 0)
        assert _angle(R[:, 0], T[:3, 0]) < 1e-6
    assert pos_err.max() <= POS_TOL_M
    assert ax_err.max() <= AXIS_TOL_RAD
    # joint limits respected
    assert np.all(robot.grid_joints_deg >= robot.joint_lower_deg)
    assert np.all(robot.grid_joints_deg <= robot.joint_upper_deg)


def test_grid_continuity_single_branch(robot):
    Q = robot.grid_joints_deg.reshape(51, 51, 6)
    jump_x = np.abs(np.diff(Q, axis=0)).max()
    jump_y = np.abs(np.diff(Q, axis=1)).max()
    assert max(jump_x, jump_y) < 1.0  # deg per 1 mm step, every joint
    b = robot.grid_base_angle_deg.reshape(51, 51)
    assert np.abs(np.diff(b, axis=0)).max() < 0.2
    assert np.abs(np.diff(b, axis=1)).max() < 0.2
    # same branch everywhere: elbow of one sign, wrist 2 away from 0/180 (singular)
    assert np.all(np.sign(Q[..., 2]) == np.sign(Q[0, 0, 2]))
    assert np.all(np.abs(np.sin(np.deg2rad(Q[..., 4]))) > 0.5)
    np.testing.assert_array_equal(robot.grid_base_angle_deg, robot.grid_joints_deg[:, 0])


def test_base_angle_closed_form(robot):
    """q0 = atan2(py, px) - asin(d4 / r) for the wrist centre (px, py)."""
    model = load_ur5_model()
    d4 = sum(model.jointPlacements[i].translation[1] for i in (2, 3, 4, 5))
    assert d4 == pytest.approx(0.10915, abs=1e-12)
    assert shoulder_offset_m() == pytest.approx(d4, abs=1e-15)
    data = model.createData()
    pts = np.array(
        [[0.0, 0.0], [25.0, 25.0], [-25.0, 25.0], [25.0, -25.0], [-25.0, -25.0], [10.0, -3.0]]
    )
    q0_deg = robot.base_angle_deg(pts)
    targets = robot.plane_to_base_m(pts)
    for k, q_deg in enumerate(robot.joints_deg(pts)):
        pin.forwardKinematics(model, data, np.deg2rad(q_deg))
        w = data.oMi[6].translation  # wrist-3 joint origin
        # tool axis vertical -> wrist-3 centre directly above the tip
        np.testing.assert_allclose(w[:2], targets[k][:2], atol=1e-9)
        px, py = targets[k][:2]
        r = np.hypot(px, py)
        expected = np.rad2deg(np.arctan2(py, px) - np.arcsin(d4 / r))
        assert q0_deg[k] == pytest.approx(expected, abs=1e-6)


def test_off_grid_joints(robot):
    model = load_ur5_model()
    data = model.createData()
    rng = np.random.default_rng(5)
    pts = np.vstack([rng.uniform(-25, 25, (25, 2)), [[0.5, 0.5], [-24.9, 24.9]]])
    Q = robot.joints_deg(pts)
    targets = robot.plane_to_base_m(pts)
    for k, q in enumerate(np.deg2rad(Q)):
        p, a, _ = _pin_tip(model, data, q, robot.tcp_offset_m)
        assert np.linalg.norm(p - targets[k]) <= POS_TOL_M
        assert _angle(a, -robot.tissue_frame[:3, 2]) <= AXIS_TOL_RAD
    # same branch as the nearest grid point
    nn = np.argmin(np.linalg.norm(robot.grid_points_mm[None] - pts[:, None], axis=2), axis=1)
    assert np.abs(Q - robot.grid_joints_deg[nn]).max() < 1.0
    # grid points come straight from the cache
    np.testing.assert_array_equal(
        robot.joints_deg(robot.grid_points_mm[[3, 99]]), robot.grid_joints_deg[[3, 99]]
    )


def test_irregular_points_and_custom_frame():
    rng = np.random.default_rng(11)
    pts = rng.uniform(-25, 25, (60, 2))
    T = tissue_frame((0.35, -0.15, -0.03), normal=(0.05, -0.05, 1.0))
    r = UR5Robot(pts, T, tcp_offset_m=(0.0, 0.0, 0.12), probe_yaw_deg=30.0)
    targets = r.plane_to_base_m(pts)
    for k, q in enumerate(np.deg2rad(r.grid_joints_deg)):
        p, a = r.fk_tip_m(q)
        assert np.linalg.norm(p - targets[k]) <= POS_TOL_M
        assert _angle(a, -T[:3, 2]) <= AXIS_TOL_RAD


def test_unreachable_far_frame_raises():
    T = tissue_frame((2.0, 0.0, 0.0))
    with pytest.raises(ValueError) as ei:
        UR5Robot(_grid(5), T)
    msg = str(ei.value)
    assert "unreachable" in msg and "mm" in msg and "beyond reach" in msg
    assert "(-25.000, -25.000) mm" in msg


def test_unreachable_inner_cylinder_raises():
    with pytest.raises(ValueError, match="inner cylinder"):
        UR5Robot(_grid(3), tissue_frame((0.05, 0.0, 0.0)))


def test_unreachable_near_boundary_not_converged():
    # passes the cheap reach pre-check but is outside the true workspace
    with pytest.raises(ValueError, match="did not converge"):
        UR5Robot(_grid(3), tissue_frame((0.95, 0.0, 0.0)))


def test_off_grid_unreachable_raises(robot):
    with pytest.raises(ValueError, match=r"\(2000\.000, 0\.000\) mm"):
        robot.joints_deg(np.array([[2000.0, 0.0]]))


def test_attributes(robot):
    assert robot.name == "ur5"
    assert robot.tissue_frame.shape == (4, 4)
    assert robot.tcp_offset_m.shape == (3,)
    assert robot.joint_lower_deg.shape == (6,) and robot.joint_upper_deg.shape == (6,)
    assert np.all(robot.joint_lower_deg < robot.joint_upper_deg)
    assert robot.grid_joints_deg.shape == (2601, 6)
    assert robot.grid_base_angle_deg.shape == (2601,)
    with pytest.raises(ValueError):
        UR5Robot(np.zeros((3, 3)))
