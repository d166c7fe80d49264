"""The UR5 robot model: the real arm's kinematics (:mod:`rasec_opt.ur5`); N limits its shoulder pan."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

from .base import Robot, RobotKey, RobotModel, register_robot

if TYPE_CHECKING:
    import numpy as np


@register_robot
class UR5(RobotModel):
    """The UR5 probing a patch placed by ``tissue_center_mm`` with the tip at ``tcp_offset_mm`` (``None``: defaults).

    Its robot object is :class:`rasec_opt.ur5.UR5Robot` (an IK table over the
    grid, built once per workspace and placement); millimetres here, metres only
    inside the pinocchio boundary.
    """

    name = "ur5"
    label = "UR5"
    n_joint = "shoulder_pan_joint"
    reach_key = "tissue_center_mm"
    has_joints = True
    study_rotation_scale = 0.1
    # the IK table over the grid, solved once (10,201 points: 7.5 s on a 2-core x86-64, rounded up)
    grid_bytes_per_point = 1000.0
    grid_us_per_point = 1000.0
    keys = (
        RobotKey("tissue_center_mm", "triple", None, "centre of the patch in the UR5 base_link frame (mm)",
                 renamed_from="tissue_center_m", renamed_scale=1000.0),
        RobotKey("tcp_offset_mm", "triple", None, "probe tip in the tool0 frame (mm)",
                 renamed_from="tcp_offset_m", renamed_scale=1000.0),
    )
    unreachable_example: ClassVar[dict[str, Any]] = {"tissue_center_mm": (3000.0, 0.0, 0.0)}

    @classmethod
    def build(cls, settings: dict[str, Any], grid_mm: np.ndarray, size_mm: tuple[float, float],
              spacing_mm: float) -> Robot:
        """The UR5 with its IK table over the grid; ``ValueError`` naming the points it cannot reach."""
        center, tcp = settings.get("tissue_center_mm"), settings.get("tcp_offset_mm")
        key = (tuple(size_mm), float(spacing_mm), center, tcp)
        if key not in _TABLES:
            if len(_TABLES) >= 8:
                _TABLES.pop(next(iter(_TABLES)))
            _TABLES[key] = _ur5(grid_mm, center, tcp)
        return _TABLES[key]

    @classmethod
    def run_json(cls, robot: Any) -> dict[str, Any]:
        """The placement in the run JSON: the tissue frame (4 x 4, translation in mm) and the tip offset (mm)."""
        import numpy as np

        T = np.array(robot.tissue_frame, dtype=float)
        T[:3, 3] = _mm(T[:3, 3])
        return {"tissue_frame_mm": T.tolist(), "tcp_offset_mm": _mm(robot.tcp_offset_m)}


def _mm(v_m) -> list[float]:
    return [float(a) * 1e3 for a in v_m]


def _m(v_mm) -> tuple[float, ...]:
    return tuple(float(a) / 1000.0 for a in v_mm)


#: one IK table per workspace and placement, shared by problems that differ in limits (the last 8)
_TABLES: dict[tuple, Robot] = {}


def _ur5(grid_mm: np.ndarray, tissue_center_mm, tcp_offset_mm) -> Robot:
    from ..ur5 import UR5Robot, tissue_frame

    kwargs: dict[str, Any] = {}
    if tissue_center_mm is not None:
        kwargs["tissue_frame"] = tissue_frame(center_m=_m(tissue_center_mm))
    if tcp_offset_mm is not None:
        kwargs["tcp_offset_m"] = _m(tcp_offset_mm)
    return UR5Robot(grid_mm, **kwargs)
