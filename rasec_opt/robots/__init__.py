"""Robots: what it costs the robot to move the probe, registered by name.

A robot model is one module of this package: a :class:`RobotModel` subclass
decorated with :func:`register_robot`. It declares

- its ``name`` (the ``[robot] model`` of a problem file, ``--robot``),
- its ``[robot]`` keys (:class:`RobotKey`: name with its unit, kind, default,
  a renamed key it still reads), checked as every other key of a file,
- its metric: the joint whose angle the step limit N bounds (``n_joint``);
  :meth:`RobotModel.build` gives the robot object whose ``base_angle_deg`` is
  that joint's angle at points of the patch. Travel is the probe's path on the
  patch (mm, :func:`travel_mm`), rotation the wrapped change of that angle
  (deg, :func:`rotation_deg`), for every robot alike.

Importing the package imports every module in it, so a new robot is just a
new module (a robot of your own code registers the same way, before a problem
names it: ``examples/custom_robot_sensor.py``); problem files, presets and the command line ask this registry
(:func:`robot_names`, :func:`robot_model`) and name no robot themselves.
``tests/test_robot_contract.py`` runs its battery over every registered robot.
"""

import importlib
import pkgutil

from .base import (
    Robot,
    RobotKey,
    RobotModel,
    check_keys,
    default_robot,
    key_names,
    model_grid_cost,
    register_robot,
    robot_model,
    robot_names,
    rotation_deg,
    settings_for,
    travel_mm,
    unregister_robot,
)

for _mod in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    if _mod not in ("base", "config") and not _mod.startswith("_"):
        importlib.import_module(f"{__name__}.{_mod}")

from .config import RobotConfig  # after the models: its default model is the registered default
from .planar import PlanarRobot

__all__ = ["PlanarRobot", "Robot", "RobotConfig", "RobotKey", "RobotModel", "check_keys", "default_robot", "key_names",
           "model_grid_cost", "register_robot", "robot_model", "robot_names", "rotation_deg", "settings_for", "travel_mm",
           "unregister_robot"]
