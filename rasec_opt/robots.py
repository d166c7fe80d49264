"""Robot models: where the base joint must turn to put the probe at a point.

Every model answers two questions about points of the tissue patch (mm):
``base_angle_deg`` (the base-joint angle β(x)) and ``joints_deg`` (the full
joint configuration, or ``None`` when the model has no joints). Base rotation
of a move is ``|β(x_t) − β(x_{t−1})|`` wrapped to [0°, 180°].

- :class:`PlanarRobot` — the paper's simulation: a base 50 mm from the sample
  centre, β = the bearing of the probe from the base.
- ``UR5Robot`` (:mod:`rasec_opt.ur5`) — the real UR5 kinematics (pinocchio),
  β = the shoulder-pan joint of a continuous inverse-kinematics solution.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from .bounds import GridCost

__all__ = ["PlanarRobot", "Robot", "model_grid_cost", "rotation_deg"]


@runtime_checkable
class Robot(Protocol):
    name: str

    def base_angle_deg(self, points_mm: np.ndarray) -> np.ndarray:
        """Base rotation angle β (deg) the robot has when probing each point (N x 2, mm)."""
        ...

    def joints_deg(self, points_mm: np.ndarray) -> np.ndarray | None:
        """Joint angles (deg) at a point, for robots with joints (UR5); ``None`` otherwise."""
        ...


def rotation_deg(beta_a, beta_b):
    """|β_b − β_a| wrapped to [0, 180] degrees (elementwise)."""
    d = np.abs(np.asarray(beta_b, dtype=float) - np.asarray(beta_a, dtype=float)) % 360.0
    return np.minimum(d, 360.0 - d)


@dataclass(frozen=True)
class PlanarRobot:
    """The paper's planar model: base at ``base_mm`` (default 50 mm below the centre).

    β(x) = atan2(y − b_y, x − b_x) in degrees. 1 mm sideways at 25-75 mm from
    the base turns it by 0.8-2.3°.
    """

    base_mm: tuple[float, float] = (0.0, -50.0)
    name: str = "planar"
    #: per grid point: the base angle cached on the grid (rasec_opt.bounds)
    grid_cost: ClassVar[GridCost] = GridCost(bytes_per_point=16, us_per_point=0.5)

    def base_angle_deg(self, points_mm: np.ndarray) -> np.ndarray:
        """Base angle β (deg) of the bearing from the base to each point (N x 2, mm)."""
        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        return np.degrees(np.arctan2(P[:, 1] - self.base_mm[1], P[:, 0] - self.base_mm[0]))

    def joints_deg(self, points_mm: np.ndarray) -> None:
        """The planar model has no joints: ``None``."""


def model_grid_cost(model: str) -> GridCost:
    """The per-point cost a robot model declares (its class's ``grid_cost``), without building it."""
    if model == "ur5":
        from .ur5.robot import UR5Robot

        return UR5Robot.grid_cost
    return PlanarRobot.grid_cost
