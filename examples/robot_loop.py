"""Drive the planner from your own robot loop (no phantom, no simulator)."""

import math
import tempfile
from pathlib import Path

from rasec_opt import Planner, PlannerError, SessionOptions

# The workspace as you set it up: a 50 x 50 mm patch on a 1 mm grid, the level
# h between hard and soft readings, your limits per step, where the probe is now.
workspace = {
    "workspace": {"size_mm": [50, 50], "spacing_mm": 1.0},
    "model": {"kernel": "SE-OU", "level": "adaptive"},
    "robot": {"model": "planar", "base_mm": [0, -50], "start_mm": [0, 0]},
    "constraints": {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0},
}


def palpate(point_mm):
    """Your hardware: move the probe to point_mm, press, return the reading.

    Stand-in: a soft band 6 mm wide around y = 8 mm; the robot lands up to
    0.2 mm off target (inside the patch), and the sensor drops one reading.
    """
    x = min(max(point_mm[0] + 0.2, -25.0), 25.0)
    y = min(max(point_mm[1] - 0.1, -25.0), 25.0)
    palpate.calls = getattr(palpate, "calls", 0) + 1
    if palpate.calls == 7:
        return (x, y), float("nan")
    return (x, y), 1.0 / (1.0 + math.exp(-(3.0 - abs(y - 8.0)) * 3.0))


state = Path(tempfile.mkdtemp()) / "session.json"
planner = Planner(workspace, solver="grid_exact", seed=0, session=SessionOptions(state_path=state), theta=0.5)
for _ in range(40):
    proposal = planner.ask()                   # proposal.point_mm, .joints_deg, .objective
    reached_mm, value = palpate(proposal.point_mm)
    try:
        planner.tell(reached_mm, value)        # the point actually probed
    except PlannerError as err:                # NaN reading, point outside the patch:
        print("skipped:", err)                 # nothing recorded; the next ask re-plans

# ... the session crashed? Resume from the file: no probe lost, same next proposals.
planner.close()                                # (a crashed process releases the file's lock itself)
planner = Planner.load(state)
estimate = planner.estimate()                  # mu, sigma, mask, p_soft, incision
best = estimate.incision.best
print(f"{planner.n} probes, {planner.travel_mm:.0f} mm travel, {planner.rotation_deg:.1f} deg base rotation")
print(f"cut at {best.cut_mm} mm (P(soft) {best.cut_confidence:.2f}, "
      f"{best.cut_clearance_mm:.0f} mm from the zone's edge, zone area {best.area_mm2:.0f} mm^2)")
