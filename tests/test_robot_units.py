"""The UR5's placement keys are in millimetres; the old metre keys still read, with a FutureWarning."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from rasec_opt.planner import Planner
from rasec_opt.problem import ProblemError, problem_from_dict

DATA = Path(__file__).resolve().parent / "data"
PH = {"regions": [{"shape": "rect", "center_mm": [0, 0], "size_mm": [6, 2]}]}


def _ur5(**keys):
    return {"workspace": {"size_mm": [8, 8], "spacing_mm": 1.0}, "phantom": PH,
            "robot": {"model": "ur5", "start_mm": [0, 0], **keys}}


def test_the_mm_keys_place_the_ur5():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = problem_from_dict(_ur5(tissue_center_mm=[420, 50, 10], tcp_offset_mm=[0, 0, 120]), source="t.toml")
    r = p.robot
    assert r.tissue_frame[:3, 3].tolist() == [0.42, 0.05, 0.01]
    assert r.tcp_offset_m.tolist() == [0.0, 0.0, 0.12]


def test_the_old_metre_keys_warn_and_give_the_identical_problem():
    new = problem_from_dict(_ur5(tissue_center_mm=[420, 50, 10], tcp_offset_mm=[0, 0, 120]), source="t.toml")
    with pytest.warns(FutureWarning) as rec:
        old = problem_from_dict(_ur5(tissue_center_m=[0.42, 0.05, 0.01], tcp_offset_m=[0, 0, 0.12]), source="t.toml")
    texts = [str(w.message) for w in rec]
    assert any("tissue_center_m " in t and "tissue_center_mm" in t for t in texts)
    assert any("tcp_offset_m " in t and "tcp_offset_mm" in t for t in texts)
    assert old == new
    assert np.array_equal(old.robot.grid_joints_deg, new.robot.grid_joints_deg)
    with pytest.warns(FutureWarning, match="tissue_center_m"):
        flat = new.with_overrides(tissue_center_m=(0.42, 0.05, 0.01))
    assert flat == new


def test_a_config_switched_between_models_equals_one_loaded_so():
    ur5 = problem_from_dict(_ur5(), source="t.toml")
    planar = problem_from_dict({**_ur5(), "robot": {"model": "planar", "start_mm": [0, 0]}}, source="t.toml")
    assert ur5.with_overrides(robot_model="planar").robot_config == planar.robot_config
    assert ur5.robot_config.tissue_center_mm is None and dict(ur5.robot_config.settings) == {}
    assert ur5.robot_config.base_mm == planar.robot_config.base_mm == (0.0, -50.0)  # the declared default


@pytest.mark.parametrize("old, new", [("tissue_center_m", "tissue_center_mm"), ("tcp_offset_m", "tcp_offset_mm")])
def test_both_the_old_and_the_new_key_is_a_one_line_error(old, new):
    with pytest.raises(ProblemError) as exc:
        problem_from_dict(_ur5(**{old: [0.4, 0, 0.1], new: [400, 0, 100]}), source="t.toml")
    text = str(exc.value)
    assert text.startswith(f"t.toml: robot.{old}: ") and new in text and "\n" not in text


def test_an_old_state_file_in_metres_loads_and_replays_identically(tmp_path):
    """The file was written by the release that read metres; the expected values are that release's replay."""
    f = tmp_path / "s.json"
    shutil.copy(DATA / "state_ur5_metres.json", f)
    want = json.loads((DATA / "state_ur5_metres.expected.json").read_text())
    with pytest.warns(FutureWarning) as caught:
        pl = Planner.load(f, state_path=None)
    said = " ".join(str(w.message) for w in caught)
    assert "tissue_center_m " in said and "tcp_offset_m " in said  # each old key named once it loads
    assert pl.problem.robot_config.tissue_center_mm == (420.0, 50.0, 10.0)
    assert pl.probes.tolist() == want["probes"]
    assert [s.joints_deg[0] for s in pl.steps] == want["shoulder_pan_deg"]
    assert [s.rotation_deg for s in pl.steps] == want["rotation_deg"]
    for point in want["next"]:
        prop = pl.ask()
        assert prop.point_mm.tolist() == point
        pl.tell(prop.point_mm, 0.3)
    assert [s.joints_deg[0] for s in pl.steps[-3:]] == want["next_shoulder_pan_deg"]
    pl.save(tmp_path / "new.json")
    robot = json.loads((tmp_path / "new.json").read_text())["problem"]["robot"]
    assert robot["tissue_center_mm"] == [420.0, 50.0, 10.0] and "tissue_center_m" not in robot


def test_one_unreachable_point_is_one_line_in_mm():
    from rasec_opt.ur5 import UR5Robot, tissue_frame

    with pytest.raises(ValueError) as exc:
        UR5Robot(np.array([[0.0, 0.0]]), tissue_frame((3.0, 0.0, 0.0)))
    text = str(exc.value)
    assert "\n" not in text and "tissue origin [3000.0, 0.0, 0.0] mm" in text and "tcp offset [0.0, 0.0, 100.0] mm" in text
