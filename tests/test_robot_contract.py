"""Every registered robot model passes the robot battery (tests/robot_battery.py); the registry
refuses a second class under a taken name, and no module outside the robot models names a robot."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from robot_battery import CHECKS

from rasec_opt.robots import (
    RobotKey,
    RobotModel,
    register_robot,
    robot_model,
    robot_names,
    unregister_robot,
)

PKG = Path(__file__).resolve().parent.parent / "rasec_opt"
#: where robots may be named: the robot models, the UR5 kinematics, and the layer table (it names the `ur5` package)
ROBOT_HOMES = ("robots", "ur5")


@pytest.mark.parametrize("robot", robot_names())
@pytest.mark.parametrize("check", sorted(CHECKS))
def test_robot_battery(robot, check, tmp_path):
    fn = CHECKS[check]
    fn(robot, tmp_path) if check == "resume" else fn(robot)


def test_the_shipped_robots_are_registered_with_one_default():
    names = robot_names()
    assert {"planar", "ur5"} <= set(names)
    assert sum(robot_model(n).default for n in names) == 1 and robot_model(names[0]).default


def test_a_second_class_under_a_taken_name_is_refused_naming_both():
    class Again(RobotModel):
        name = "planar"

    with pytest.raises(ValueError) as exc:
        register_robot(Again)
    text = str(exc.value)
    assert "\n" not in text and "Again" in text and robot_model("planar").__qualname__ in text
    assert robot_model("planar") is not Again


def test_a_key_another_model_declares_differently_is_refused():
    class Clash(RobotModel):
        name = "clash_robot"
        keys = (RobotKey("base_mm", "triple", (0.0, 0.0, 0.0)),)

    with pytest.raises(ValueError, match="base_mm.*Clash.*differs"):
        register_robot(Clash)
    unregister_robot("clash_robot")
    assert "clash_robot" not in robot_names()


def _robot_literals(path: Path) -> list[str]:
    names = set(robot_names())
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    return [f"{path.relative_to(PKG.parent)}:{node.lineno}: {node.value!r}" for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names]


def test_no_module_outside_the_robot_models_names_a_robot():
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).parts
        if rel[0] in ROBOT_HOMES or rel == ("layers.py",):
            continue
        bad += _robot_literals(path)
    assert not bad, "robot names outside rasec_opt/robots/ (ask the registry instead):\n" + "\n".join(bad)


def test_the_literal_check_sees_a_robot_name():
    assert _robot_literals(PKG / "robots" / "planar.py")  # the check is not blind
