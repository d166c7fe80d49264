"""Your own robot model and sensor model, registered in your own code, in an ask/tell loop.

The robot: the probe on an arm around a turntable whose axis stands 60 mm beside the
patch; the limit N bounds the turntable's angle. The sensor: a hardness probe (stiff
tissue reads higher) whose lost contact reads exactly 0; such a reading stays on record
but out of the map.
"""

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from rasec_opt import Planner, RobotKey, RobotModel, Sensor, SessionOptions, register_robot
from rasec_opt.screened import PlainScreen


@dataclass(frozen=True)
class Turntable:
    """The robot object of one problem: the turntable's angle (deg) at patch points (N x 2, mm)."""

    pivot_mm: tuple[float, float]
    name: str = "turntable"

    def base_angle_deg(self, points_mm):
        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        return np.degrees(np.arctan2(P[:, 1] - self.pivot_mm[1], P[:, 0] - self.pivot_mm[0]))

    def joints_deg(self, points_mm):
        return None                                  # no joint angles to report


@register_robot                                      # now [robot] model = "turntable" is valid
class TurntableModel(RobotModel):
    name = "turntable"
    label = "turntable arm"
    n_joint = "turntable"
    keys = (RobotKey("pivot_mm", "pair", (-60.0, 0.0), "the turntable's axis (mm, tissue frame)"),)

    @classmethod
    def build(cls, settings, grid_mm, size_mm, spacing_mm):
        return Turntable(tuple(settings["pivot_mm"]))


class LostContactScreen(PlainScreen):
    """Which told readings the map uses: all but the lost contacts (a reading of exactly 0)."""

    def __init__(self, view):
        super().__init__(view)
        self.in_map = []                             # one entry per told reading

    @property
    def left_out(self):
        return np.flatnonzero(~np.array(self.in_map, dtype=bool))

    def tell(self, x, v):                            # v in softness orientation: -0.0 for a 0 reading
        if v == 0.0:
            self.in_map.append(False)
            return "left out: lost contact"
        self.gp.add(x, v)
        self.in_map.append(True)
        return ""

    def snapshot(self):                              # what a refused tell must put back
        return list(self.in_map)

    def restore(self, snap):
        self.in_map = snap


@dataclass(frozen=True)
class LostContactSensor(Sensor):
    name: ClassVar[str] = "lost_contact"             # recorded in the state file

    @property
    def contacts_can_fail(self):
        return True

    def new_screen(self, view):
        return LostContactScreen(view)


workspace = {
    "workspace": {"size_mm": [40, 40], "spacing_mm": 1.0},
    "model": {"level": "adaptive"},
    "robot": {"model": "turntable", "pivot_mm": [-60, 0], "start_mm": [0, 0]},
    "constraints": {"max_step_mm": 8.0, "max_base_rotation_deg": 6.0},
}
sensor = LostContactSensor(soft_when="low")          # hardness: soft tissue reads low


def palpate(point_mm, k):
    """Your hardware. Stand-in: hardness 2.0, 0.5 in a soft band around y = 5 mm; every 9th contact is lost."""
    if k % 9 == 8:
        return 0.0
    return 2.0 - 1.5 / (1.0 + math.exp(-(3.0 - abs(point_mm[1] - 5.0)) * 3.0))


state = Path(tempfile.mkdtemp()) / "session.json"
planner = Planner(workspace, "grid_exact", seed=0, sensor=sensor, session=SessionOptions(state_path=state))
for k in range(30):
    proposal = planner.ask()
    planner.tell(proposal.point_mm, palpate(proposal.point_mm, k))
planner.close()

planner = Planner.load(state, sensor=sensor)         # a state file never selects code: give the sensor again
best = planner.estimate().incision.best
print(f"{planner.n} probes, {planner.travel_mm:.0f} mm travel, {planner.rotation_deg:.1f} deg of turntable, "
      f"{len(planner.screen.left_out)} lost contacts left out; cut at {best.cut_mm} mm")
