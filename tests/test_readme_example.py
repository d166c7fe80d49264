"""The README's robot-loop example is examples/robot_loop.py, and it runs."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Library: ask/tell on a real robot", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)
    assert len(blocks) == 1, "one python block in the section"
    return blocks[0]


def test_readme_example_is_the_example_file():
    assert readme_example() == (ROOT / "examples" / "robot_loop.py").read_text()


def test_readme_example_runs(capsys):
    g = runpy.run_path(str(ROOT / "examples" / "robot_loop.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "skipped: tell: value: expected a finite number, got nan" in out
    assert re.search(r"^39 probes, \d+ mm travel", out, flags=re.MULTILINE)
    planner, best = g["planner"], g["best"]
    # the resumed planner holds every accepted probe, and the cut is in the soft band
    assert planner.n == 39 and planner.state_path == g["state"]
    assert 5.0 <= best.cut_mm[1] <= 11.0 and best.cut_confidence > 0.6
    # every proposal kept the limits; the robot's landing error may push a step past them
    assert all(s.proposal["travel_mm"] <= 10.0 + 1e-9 and s.proposal["rotation_deg"] <= 5.0 + 1e-9
               for s in planner.steps)
    assert max(s.travel_mm for s in planner.steps) <= 10.0 + 0.5
