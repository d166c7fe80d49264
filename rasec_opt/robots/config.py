"""The ``[robot]`` table of a problem: the model's name, the start point and the model's keys."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..config import plain
from .base import check_keys, default_robot, key_defaults, key_names, settings_for

__all__ = ["RobotConfig"]


@dataclass(frozen=True)
class RobotConfig:
    """The ``[robot]`` table: which robot, where it stands and where an episode starts.

    ``model`` names a registered robot model (this package's:
    ``--robot`` of ``rasec-opt run --help`` lists them; or one your code registered) and ``start_mm`` is a point of the
    patch or ``"random"`` (a grid point drawn from the run's seed). The
    robot's own keys (``base_mm``, ``tissue_center_mm``, …, as each model
    declares them) are ``settings`` and read as attributes
    (``config.base_mm``: the value given, else the default the declaring model gives it). Build
    one with :meth:`make`. :attr:`Problem.robot` is the robot this describes.
    """

    model: str = default_robot()
    start_mm: tuple[float, float] | str = "random"
    settings: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        given = dict(self.settings)
        full = settings_for(self.model, given) if isinstance(self.model, str) else given
        # a key at None is a key not given: configs that say the same thing compare equal
        object.__setattr__(self, "settings", tuple(sorted((k, v) for k, v in full.items() if v is not None)))

    @classmethod
    def make(cls, model: str | None = None, start_mm: tuple[float, float] | str = "random",
             **keys: Any) -> RobotConfig:
        """A config from keys as a file gives them (``RobotConfig.make("ur5", tissue_center_mm=(400, 0, 0))``)."""
        return cls(default_robot() if model is None else model, start_mm, tuple(keys.items()))

    def __getattr__(self, key: str) -> Any:
        if key.startswith("_") or key == "settings":
            raise AttributeError(key)
        d = dict(object.__getattribute__(self, "settings"))
        if key in d:
            return d[key]
        default = key_defaults()
        if key in default:
            return default[key]
        raise AttributeError(f"RobotConfig has no key {key!r}")

    def as_dict(self) -> dict[str, Any]:
        """``model``, ``start_mm`` and the robot keys (those set), as a file gives them."""
        return {"model": self.model, "start_mm": self.start_mm,
                **{k: v for k, v in self.settings if v is not None}}

    def with_keys(self, where: str = "<robot>", error: type[Exception] = ValueError, **changes: Any) -> RobotConfig:
        """A copy with some keys changed (renamed keys read as in a file), checked (``error`` names ``where``)."""
        extra = sorted(set(changes) - {"model", "start_mm"} - set(key_names(renamed=True)))
        if extra:
            raise TypeError(f"with_overrides: robot_config has no key {extra[0]!r}")
        keys = {k: plain(v) for k, v in changes.items() if k not in ("model", "start_mm")}
        given = check_keys(keys, where, error)
        current = {k: v for k, v in self.settings if k not in given}
        return RobotConfig(changes.get("model", self.model), plain(changes.get("start_mm", self.start_mm)),
                           tuple({**current, **given}.items()))
