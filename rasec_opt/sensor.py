"""The sensor: what a reading means and how far it is trusted, in one object.

A :class:`Sensor` holds the readings model of a planner: the polarity
(``soft_when``: soft tissue reads high, or low as a hardness sensor's does),
the level h that separates the tissues (a number, ``"fixed"``: the phantom's
(λ+γ)/2, or ``"adaptive"``: the readings' mid-range), the model's noise σ_n
(sensor units) and the outlier policy (``outliers``: ``"off"`` takes every
reading as right; ``"reprobe"`` means contacts can fail, so readings are
screened, :mod:`rasec_opt.screen`). The planner turns each reading into
softness orientation once (:meth:`Sensor.softness`) and back for what it
reports (:meth:`Sensor.reading`); solvers see only what they need, through
their context: :attr:`Sensor.contacts_can_fail`.

A sensor makes the planner's one *screen object* (:meth:`Sensor.new_screen`):
the bookkeeping of which told readings the map uses. A new sensor model is a
subclass with its own ``name`` that returns its own screen object (the
protocol of :class:`~rasec_opt.screened.PlainScreen`); pass an instance as
``Planner(..., sensor=MySensor())`` and again to :meth:`Planner.load`
(a state file records a non-default sensor's name and refuses to resume
without it: files are data, never code).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

from .inert import shown
from .screen import OUTLIER_MODES, Screen, contacts_can_fail
from .screened import PlainScreen, ReprobeScreen

__all__ = ["DEFAULT_SENSOR", "Sensor"]

#: the name of the sensor model a problem file describes (not recorded in state files)
DEFAULT_SENSOR = "default"


@dataclass(frozen=True)
class Sensor:
    """The readings model: polarity, level, noise and outlier policy (see the module docstring).

    Every key left None is the problem's own (its ``[model]`` table); the planner's sensor has
    them all filled in.

    Parameters
    ----------
    soft_when : "high" or "low"
        Soft tissue reads high (softness) or low (hardness, e.g. a stiffness sensor).
    level : float, "fixed" or "adaptive"
        The level h in the sensor's units (``"fixed"``: the phantom's (λ+γ)/2;
        ``"adaptive"``: the mid-range of the readings).
    noise_std : float
        The model's reading noise σ_n, sensor units (>= 0).
    outliers : "off" or "reprobe"
        ``"reprobe"``: contacts can fail; suspect readings are pressed again and
        readings their neighbours contradict are left out of the map.
    rules : Screen
        The thresholds of the screen (:class:`~rasec_opt.screen.Screen`) under ``"reprobe"``.
    """

    soft_when: str | None = None
    level: float | str | None = None
    noise_std: float | None = None
    outliers: str | None = None
    rules: Screen = field(default_factory=Screen)

    #: the sensor model's name; a state file records it unless it is the default
    name: ClassVar[str] = DEFAULT_SENSOR

    @classmethod
    def of(cls, model: Any) -> Sensor:
        """The sensor a problem's ``[model]`` table describes."""
        return cls(soft_when=model.soft_when, level=model.level, noise_std=model.noise_std,
                   outliers=model.outliers)

    def model_keys(self) -> dict[str, Any]:
        """The keys this sensor sets in a problem's ``[model]`` table (what a state file records)."""
        keys = {"soft_when": self.soft_when, "level": self.level, "noise_std": self.noise_std,
                "outliers": self.outliers}
        return {k: v for k, v in keys.items() if v is not None}

    def of_model(self, model: Any) -> Sensor:
        """This sensor with every key taken from a problem's ``[model]`` (the planner's sensor)."""
        return replace(self, soft_when=model.soft_when, level=model.level, noise_std=model.noise_std,
                       outliers=model.outliers)

    @property
    def sign(self) -> float:
        """+1 when soft reads high, -1 when it reads low: reading × sign = softness orientation."""
        return -1.0 if self.soft_when == "low" else 1.0

    @property
    def contacts_can_fail(self) -> bool:
        """A reading may be wrong (a slipped or lost contact): what solvers see of the outlier policy."""
        return contacts_can_fail(self.outliers or "off")

    def softness(self, value: float) -> float:
        """A reading in softness orientation (higher is softer)."""
        return self.sign * value

    def reading(self, softness: float) -> Any:
        """A value in softness orientation back in the sensor's units (arrays too)."""
        return self.sign * softness

    def new_screen(self, view: Any) -> PlainScreen:
        """The screen object of one planner session over its map ``view``
        (:class:`~rasec_opt.planner_map.PlannerMap`)."""
        if self.outliers not in OUTLIER_MODES:
            raise ValueError(f"outliers: expected one of {list(OUTLIER_MODES)}, got {shown(self.outliers)}")
        return ReprobeScreen(view, self.rules) if self.outliers == "reprobe" else PlainScreen(view)
