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

from .kinematics import (
    DEFAULT_HOME_JOINTS_DEG,
    DEFAULT_TCP_OFFSET_M,
    PATCH_CENTER_X_M,
    TABLE_Z_M,
    TOOL_FRAME,
    load_ur5_model,
    probe_rotation,
    shoulder_offset_m,
    tissue_frame,
    ur5_urdf_path,
)
from .robot import UR5Robot
from .symbolic import casadi_fk, casadi_tip_in_plane_mm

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
