"""The paper's planar robot: a base beside the patch, β = the bearing of the probe from it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .base import RobotKey, RobotModel, register_robot

if TYPE_CHECKING:
    import numpy as np


@dataclass(frozen=True)
class PlanarRobot:
    """The paper's planar model: base at ``base_mm`` (default 50 mm below the centre).

    β(x) = atan2(y − b_y, x − b_x) in degrees. 1 mm sideways at 25-75 mm from
    the base turns it by 0.8-2.3°.
    """

    base_mm: tuple[float, float] = (0.0, -50.0)
    name: str = "planar"

    def base_angle_deg(self, points_mm: np.ndarray) -> np.ndarray:
        """Base angle β (deg) of the bearing from the base to each point (N x 2, mm)."""
        import numpy as np

        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        return np.degrees(np.arctan2(P[:, 1] - self.base_mm[1], P[:, 0] - self.base_mm[0]))

    def joints_deg(self, points_mm: np.ndarray) -> None:
        """The planar model has no joints: ``None``."""


@register_robot
class Planar(RobotModel):
    """The paper's simulation: one base joint at ``base_mm`` (tissue-frame mm); N limits its bearing."""

    name = "planar"
    label = "planar robot"
    default = True
    n_joint = "base bearing"
    study_rotation_scale = 1.0
    grid_bytes_per_point = 16.0   # the base angle on the grid, and its copy in the step state
    grid_us_per_point = 0.5
    keys = (RobotKey("base_mm", "pair", (0.0, -50.0), "where the base joint stands (mm, tissue frame)"),)

    @classmethod
    def build(cls, settings: dict[str, Any], grid_mm: np.ndarray, size_mm: tuple[float, float],
              spacing_mm: float) -> PlanarRobot:
        """The planar robot: it reaches every point (a base inside the patch is allowed)."""
        return PlanarRobot(tuple(settings["base_mm"]))
