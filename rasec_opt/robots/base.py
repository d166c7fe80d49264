"""The robot registry: :class:`RobotModel`, :class:`RobotKey`, :func:`register_robot` and the metric (see :mod:`rasec_opt.robots`)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from decimal import Decimal
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

from ..bounds import GridCost
from ..inert import shown

if TYPE_CHECKING:
    import numpy as np


__all__ = ["Robot", "RobotKey", "RobotModel", "check_keys", "default_robot", "key_defaults", "key_names", "register_robot",
           "robot_model", "robot_names", "rotation_deg", "settings_for", "travel_mm", "unregister_robot"]


@runtime_checkable
class Robot(Protocol):
    """The robot object a :class:`RobotModel` builds for one problem (placement and patch)."""

    name: str

    def base_angle_deg(self, points_mm: np.ndarray) -> np.ndarray:
        """Angle β (deg) of the joint N limits, at each point (N x 2, mm) of the patch."""
        ...

    def joints_deg(self, points_mm: np.ndarray) -> np.ndarray | None:
        """Joint angles (deg) at points, for robots with joints; ``None`` otherwise."""
        ...


def rotation_deg(beta_a, beta_b):
    """|β_b − β_a| wrapped to [0, 180] degrees (elementwise): the rotation of a move."""
    import numpy as np

    d = np.abs(np.asarray(beta_b, dtype=float) - np.asarray(beta_a, dtype=float)) % 360.0
    return np.minimum(d, 360.0 - d)


def travel_mm(a_mm, b_mm):
    """Probe travel (mm) of a move between patch points (..., 2): the straight segment's length."""
    import numpy as np

    d = np.asarray(b_mm, dtype=float) - np.asarray(a_mm, dtype=float)
    return np.hypot(d[..., 0], d[..., 1])


_KINDS = {"number": 1, "pair": 2, "triple": 3}
#: the largest magnitude of a ``[robot]`` key (mm): past it the robot's geometry overflowed (a base
#: at 1e308 mm filled casadi_joint's NLP with NaN; a UR5 offset of 1e308 mm, numpy's overflow warnings)
MAX_ROBOT_MM = 1e6
_SHAPES = {"number": "a number", "pair": "[x, y]", "triple": "[x, y, z]"}


@dataclass(frozen=True)
class RobotKey:
    """One key of the ``[robot]`` table.

    ``name`` carries its unit (``base_mm``); ``kind`` is ``"number"``,
    ``"pair"`` ([x, y]) or ``"triple"`` ([x, y, z]); ``default`` is used when the key is absent
    (``None``: the robot's own default). ``renamed_from`` is an older name
    still read, with a ``FutureWarning``, its values multiplied by
    ``renamed_scale`` (e.g. metres to millimetres: 1000).
    """

    name: str
    kind: str
    default: float | tuple[float, ...] | None = None
    doc: str = ""
    renamed_from: str | None = None
    renamed_scale: float = 1.0

    def check(self, value: Any, where: str, error: type[Exception]) -> float | tuple[float, ...] | None:
        """The value as a float or a tuple of floats (``None`` stays ``None``), else ``error`` naming the key."""
        if value is None:
            return None
        n = _KINDS[self.kind]
        v = [value] if n == 1 else list(value) if isinstance(value, (list, tuple)) else None
        if v is None or len(v) != n or not all(isinstance(a, (int, float)) and not isinstance(a, bool)
                                                and abs(a) <= MAX_ROBOT_MM for a in v):  # NaN fails too
            count = "a number" if n == 1 else f"{n} numbers"
            raise error(f"{where}.{self.name}: expected {_SHAPES[self.kind]} ({count}, each at most "
                        f"{MAX_ROBOT_MM:g} mm in magnitude), got {shown(value)}")
        return float(v[0]) if n == 1 else tuple(float(a) for a in v)


class RobotModel:
    """A robot model: subclass it and decorate it with :func:`register_robot` (in a module of
    :mod:`rasec_opt.robots`, or in your own code before a problem names the model).

    Class attributes: ``name``; ``keys`` (its :class:`RobotKey` s); ``n_joint``
    (the joint N limits, as docs and tables name it); ``label`` (its name in
    sentences); ``reach_key`` (the key an unreachable patch is blamed on);
    ``has_joints`` (its robot object reports joint angles); ``default`` (the
    model of a problem that names none: exactly one); ``study_rotation_scale``
    (when set, the paper-table studies run this robot with N scaled by it);
    ``grid_bytes_per_point`` and ``grid_us_per_point`` (the memory its robot
    object holds per grid point and the microseconds per point of building it,
    once, for resource caps). ``unreachable_example`` holds keys that put
    the patch out of its reach (the contract battery checks the error), or
    ``None`` when every placement reaches it.
    """

    name: ClassVar[str]
    keys: ClassVar[tuple[RobotKey, ...]] = ()
    n_joint: ClassVar[str] = "base"
    label: ClassVar[str] = ""
    reach_key: ClassVar[str | None] = None
    has_joints: ClassVar[bool] = False
    default: ClassVar[bool] = False
    study_rotation_scale: ClassVar[float | None] = None
    grid_bytes_per_point: ClassVar[float] = 0.0
    grid_us_per_point: ClassVar[float] = 0.0
    unreachable_example: ClassVar[dict[str, Any] | None] = None

    @classmethod
    def build(cls, settings: dict[str, Any], grid_mm: np.ndarray, size_mm: tuple[float, float],
              spacing_mm: float) -> Robot:
        """The robot for a problem: ``settings`` are its checked keys (absent ones at their defaults),
        ``grid_mm`` the patch's candidate points (N x 2). Raises ``ValueError`` when it cannot reach the patch."""
        raise NotImplementedError(f"{cls.__qualname__}.build")

    @classmethod
    def run_json(cls, robot: Robot) -> dict[str, Any]:
        """Extra fields of the run JSON for this robot's placement (mm, deg); none by default."""
        return {}


_REGISTRY: dict[str, type[RobotModel]] = {}


def register_robot(cls: type[RobotModel]) -> type[RobotModel]:
    """Class decorator: register a :class:`RobotModel` under its ``name``; a second class with that name is refused."""
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        raise TypeError(f"{cls.__module__}.{cls.__qualname__}: a robot model needs a name")
    old = _REGISTRY.get(name)
    if old is not None and old is not cls:
        raise ValueError(f"robot {name!r}: {cls.__module__}.{cls.__qualname__} cannot register, "
                         f"{old.__module__}.{old.__qualname__} already has that name")
    taken = {k.name: m for m in _REGISTRY.values() if m is not cls for k in m.keys}
    for key in cls.keys:
        other = taken.get(key.name)
        if other is not None and _declared(other, key.name) != key:
            raise ValueError(f"robot {name!r}: key {key.name!r} of {cls.__module__}.{cls.__qualname__} differs "
                             f"from the same key of {other.__module__}.{other.__qualname__}")
    if cls.default and any(m.default for m in _REGISTRY.values() if m is not cls):
        raise ValueError(f"robot {name!r}: {cls.__qualname__} is a second default robot model")
    _REGISTRY[name] = cls
    return cls


def unregister_robot(name: str) -> None:
    """Remove a robot model (tests that register a toy robot clean up with this)."""
    _REGISTRY.pop(name, None)


def _declared(model: type[RobotModel], key: str) -> RobotKey:
    return next(k for k in model.keys if k.name == key)


def model_grid_cost(name: str) -> GridCost:
    """The per-point cost robot model ``name`` declares (``grid_bytes_per_point``,
    ``grid_us_per_point``), for :mod:`rasec_opt.bounds`, without building the robot."""
    m = robot_model(name)
    return GridCost(bytes_per_point=m.grid_bytes_per_point, us_per_point=m.grid_us_per_point)


def robot_names() -> list[str]:
    """The registered robot models, in the order they registered (the default first)."""
    return sorted(_REGISTRY, key=lambda n: not _REGISTRY[n].default)


def robot_model(name: str) -> type[RobotModel]:
    """The registered :class:`RobotModel` called ``name``; ``KeyError`` listing the names otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown robot {name!r}; expected one of {robot_names()}") from None


def default_robot() -> str:
    """The robot model of a problem that names none."""
    return next(n for n, m in _REGISTRY.items() if m.default)


def _all_keys() -> dict[str, RobotKey]:
    return {k.name: k for m in _REGISTRY.values() for k in m.keys}


def key_names(renamed: bool = False) -> list[str]:
    """Every ``[robot]`` key some registered robot declares (with ``renamed``: the old names too)."""
    keys = _all_keys()
    return sorted(set(keys) | ({k.renamed_from for k in keys.values() if k.renamed_from} if renamed else set()))


def key_defaults() -> dict[str, Any]:
    """Every declared ``[robot]`` key with its default (``None``: the model's own default)."""
    return {name: k.default for name, k in _all_keys().items()}


def _scaled(v: float | tuple[float, ...], scale: float) -> float | tuple[float, ...]:
    # a decimal shift of the written number: 0.42 m reads as 420.0 mm exactly, and back
    if isinstance(v, tuple):
        return tuple(float(Decimal(repr(a)) * Decimal(repr(scale))) for a in v)
    return float(Decimal(repr(v)) * Decimal(repr(scale)))


def check_keys(table: dict[str, Any], where: str, error: type[Exception], warn: bool = True) -> dict[str, Any]:
    """The robot keys of a ``[robot]`` table, checked: ``{key: tuple or None}``.

    Every registered robot's keys are accepted (a problem switched to another
    model by a flag or a preset keeps its file valid); keys of other models
    are kept and unused. A renamed key is read with a ``FutureWarning`` (when
    ``warn``) and converted; giving both the old and the new name is an error.
    Unknown keys are left to the caller's key check.
    """
    keys = _all_keys()
    out: dict[str, Any] = {}
    for k in keys.values():
        old = k.renamed_from
        if old is not None and old in table:
            if k.name in table:
                raise error(f"{where}.{old}: give {k.name} or the old name {old}, not both")
            if warn:
                warnings.warn(f"{where}.{old} is renamed {k.name} (the value times {k.renamed_scale:g}); the old "
                              "name still loads in this minor version and is refused from the next",
                              FutureWarning, stacklevel=3)
            v = RobotKey(old, k.kind).check(table[old], where, error)
            out[k.name] = None if v is None else k.check(_scaled(v, k.renamed_scale), where, error)
        elif k.name in table:
            out[k.name] = k.check(table[k.name], where, error)
    return out


def settings_for(model: str, given: dict[str, Any]) -> dict[str, Any]:
    """``given`` keys with the absent keys of ``model`` at their defaults (an unknown model: ``given``)."""
    m = _REGISTRY.get(model)
    base = {k.name: k.default for k in m.keys} if m is not None else {}
    return {**base, **given}
