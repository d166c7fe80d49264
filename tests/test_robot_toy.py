"""A robot model a contributor writes, registered here and nowhere else, passes the robot battery.

The toy is a geared turntable: the probe hangs from an arm that pivots at
``pivot_mm`` and the joint N limits turns 2° per degree of bearing; the arm is
``arm_length_mm`` long (once given in metres, as ``arm_length_m``), so a pivot
far from the patch cannot reach it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pytest
from robot_battery import CHECKS, problem_dict

from rasec_opt.planner import Planner
from rasec_opt.problem import ProblemError, problem_from_dict
from rasec_opt.robots import RobotKey, RobotModel, register_robot, robot_names, unregister_robot


@dataclass(frozen=True)
class Turntable:
    pivot_mm: tuple[float, float]
    name: str = "toy_turntable"

    def base_angle_deg(self, points_mm: np.ndarray) -> np.ndarray:
        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        return 2.0 * np.degrees(np.arctan2(P[:, 1] - self.pivot_mm[1], P[:, 0] - self.pivot_mm[0]))

    def joints_deg(self, points_mm: np.ndarray) -> None:
        return None


class ToyTurntable(RobotModel):
    name = "toy_turntable"
    label = "turntable"
    n_joint = "turntable gear"
    reach_key = "pivot_mm"
    keys = (RobotKey("pivot_mm", "pair", (-40.0, 0.0), "the arm's pivot (mm)"),
            RobotKey("arm_length_mm", "number", 60.0, "the arm's reach (mm)", renamed_from="arm_length_m",
                     renamed_scale=1000.0))
    unreachable_example: ClassVar[dict[str, Any]] = {"pivot_mm": (500.0, 0.0)}

    @classmethod
    def build(cls, settings: dict[str, Any], grid_mm, size_mm, spacing_mm) -> Turntable:
        far = float(np.max(np.hypot(*(np.asarray(grid_mm) - settings["pivot_mm"]).T)))
        if far > settings["arm_length_mm"]:
            raise ValueError(f"the patch reaches {far:.1f} mm from the pivot; the arm is {settings['arm_length_mm']:g} mm")
        return Turntable(tuple(settings["pivot_mm"]))


@pytest.fixture(autouse=True, scope="module")
def toy():
    register_robot(ToyTurntable)
    yield
    unregister_robot("toy_turntable")


@pytest.mark.parametrize("check", sorted(CHECKS))
def test_the_toy_passes_the_battery(check, tmp_path):
    fn = CHECKS[check]
    fn("toy_turntable", tmp_path) if check == "resume" else fn("toy_turntable")


def test_the_toy_is_a_robot_of_problem_files_and_overrides():
    assert "toy_turntable" in robot_names()
    d = problem_dict("toy_turntable")
    d["robot"]["pivot_mm"] = [-30.0, 5.0]
    p = problem_from_dict(d, source="toy.toml")
    assert p.robot == Turntable((-30.0, 5.0)) and p.robot_config.pivot_mm == (-30.0, 5.0)
    assert p.robot_config.arm_length_mm == 60.0
    d["robot"]["arm_length_mm"] = 20.0
    with pytest.raises(ProblemError, match=r"^toy.toml: robot.pivot_mm: the turntable cannot reach the patch: "):
        _ = problem_from_dict(d, source="toy.toml").robot
    del d["robot"]["arm_length_mm"]
    planar = problem_from_dict(problem_dict(robot_names()[0]), source="toy.toml")
    q = planar.with_overrides(robot_model="toy_turntable", pivot_mm=(-30.0, 5.0))
    assert q.robot == p.robot
    pl = Planner(d, "grid_exact")
    for _ in range(2):
        prop = pl.ask()
        pl.tell(prop.point_mm, 0.0)
    beta = Turntable((-30.0, 5.0)).base_angle_deg(np.array([s.point_mm for s in pl.steps]))
    assert [s.base_deg for s in pl.steps] == beta.tolist()
