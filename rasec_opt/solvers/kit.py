"""The solver kit: typed options declared once, and the context a solver is reset with.

A solver declares its options as a frozen dataclass derived from
:class:`SolverOptions`, each field made with :func:`option` (default, range,
one line of documentation)::

    @dataclass(frozen=True)
    class RasecOptions(SolverOptions):
        theta: float = option(0.5, "weight of |μ − h| against σ", ge=0, le=1)
        K_d: float = option(0.5, "travel penalty on Φ3", ge=0)

Everything else is derived from that declaration: validation (a bad value
raises :class:`OptionError` naming the option and the expected range — values
are never silently replaced), ``Solver.options()``, the preset check, the
CLI's ``-o KEY=VALUE`` parsing (:meth:`SolverOptions.parse`) and the option
lists in ``--help`` and in docs/solvers.md (:func:`options_markdown`).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from ..inert import shown
from ..screen import contacts_can_fail

__all__ = [
    "EnergyOptions",
    "OptionError",
    "SolverContext",
    "SolverOptions",
    "ThetaOptions",
    "option",
    "options_markdown",
    "options_text",
    "passthrough_option",
    "theta_option",
]


class OptionError(ValueError):
    """A solver option has a bad value; ``option`` is its name."""

    def __init__(self, option: str, message: str):
        super().__init__(f"option {option}: {message}")
        self.option = option

    @classmethod
    def unknown(cls, option: str, known: list[str]) -> OptionError:
        exc = cls(option, "")
        exc.args = (f"unknown option {shown(option)}; expected some of {known}",)
        return exc


@dataclass(frozen=True)
class SolverContext:
    """What a solver may know about an episode before it starts (never the truth).

    ``workspace`` the patch and its grid (:class:`~rasec_opt.problem.Workspace`),
    ``robot`` the robot model, ``kernel`` the GP kernel, ``level`` the level h
    (a number, or ``"adaptive"`` when it follows the data), ``n_probes`` the
    episode's planned probe count (``None``: unknown), ``contacts_can_fail``
    what the sensor's outlier policy means for a solver: a reading may be wrong
    (a slipped or lost contact; the planner screens readings), or every reading
    is taken as right (False).
    """

    workspace: Any
    robot: Any
    kernel: Any
    level: float | str
    n_probes: int | None = None
    contacts_can_fail: bool = False

    @classmethod
    def of(cls, problem: Any) -> SolverContext:
        """The context of a :class:`~rasec_opt.problem.Problem` (its phantom is left out)."""
        level = "adaptive" if problem.model.level == "adaptive" else float(problem.fixed_level())
        return cls(workspace=problem.workspace, robot=problem.robot, kernel=problem.kernel(), level=level,
                   n_probes=problem.n_probes, contacts_can_fail=contacts_can_fail(problem.model.outliers))


def option(default: Any, doc: str, *, ge: float | None = None, gt: float | None = None,
           le: float | None = None, lt: float | None = None, choices: tuple | None = None,
           at_most: str | None = None) -> Any:
    """A dataclass field for a solver option: default, one-line doc, range or choices.

    ``at_most`` names the option this one may not exceed (a ``min_*`` and its
    ``max_*``): a pair given the other way round is an :class:`OptionError`
    when the options are built, not a silent swap.
    """
    meta = {"doc": doc, "ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices, "at_most": at_most}
    if isinstance(default, (dict, list)):
        return field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    return field(default=default, metadata=meta)


def passthrough_option(doc: str, allowed: Any) -> Any:
    """A table option handed on to a native solver (empty by default): only the keys and
    value types of ``allowed`` (a :class:`~rasec_opt.solvers.passthrough.AllowList`) pass."""
    meta = {"doc": doc, "ge": None, "gt": None, "le": None, "lt": None, "choices": None, "allowed": allowed}
    return field(default_factory=dict, metadata=meta)


def _base_type(tp: Any) -> tuple[Any, bool]:
    """(the option's type, whether None is allowed) from its annotation."""
    args = typing.get_args(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        return rest[0], True
    return (typing.get_origin(tp) or tp), False


#: the largest magnitude of a numeric option with no bound of its own: weights, lengths and counts
#: past it overflowed the solvers' scores (``K_d = 1e308``: NaN in the NLP; ``y_scale = 1e308``,
#: ``xi = 1e308``: numpy's overflow warnings) or ran for ever (``starts = 1e9``)
OPTION_MAGNITUDE = 1e9
#: the smallest value of a float option that must be positive: dividing by 1e-308 overflowed
OPTION_TINY = 1e-12


def _limits(f: dataclasses.Field, tp: Any) -> tuple[tuple[float, bool], tuple[float, bool]]:
    """A numeric option's (lower, open?) and (upper, open?) bounds: its declared ones, with
    :data:`OPTION_MAGNITUDE` where none is declared and :data:`OPTION_TINY` for a float that
    must be > 0."""
    m = f.metadata
    if m["ge"] is not None:
        lo = (m["ge"], False)
    elif m["gt"] is not None:
        lo = (OPTION_TINY, False) if tp is float and m["gt"] == 0 else (m["gt"], True)
    else:
        lo = (-OPTION_MAGNITUDE, False)
    hi = (m["le"], False) if m["le"] is not None else (m["lt"], True) if m["lt"] is not None \
        else (OPTION_MAGNITUDE, False)
    return lo, hi


def _range_text(f: dataclasses.Field, tp: Any, optional: bool) -> str:
    m = f.metadata
    if m.get("choices"):
        text = "one of " + ", ".join(repr(c) for c in m["choices"])
    elif tp is bool:
        text = "true or false"
    elif tp is dict:
        allowed = m.get("allowed")
        text = f"a table of {allowed.solver} options (allow-listed)" if allowed else "a table (dict)"
    elif tp in (int, float):
        noun = "an integer" if tp is int else "a number"
        (lo, lo_open), (hi, hi_open) = _limits(f, tp)
        if m["le"] is not None or m["lt"] is not None:
            text = f"{noun} in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        elif tp is float and m["gt"] == 0:
            text = f"{noun} > 0 (at least {lo:g}, at most {hi:g})"
        elif lo > -OPTION_MAGNITUDE:
            text = f"{noun} {'>' if lo_open else '>='} {lo:g} (at most {hi:g})"
        else:
            text = f"{noun} (within ±{hi:g})"
    else:
        text = getattr(tp, "__name__", str(tp))
    if m.get("at_most"):
        text += f", at most {m['at_most']}"
    return text + (" or none" if optional else "")


def _check(f: dataclasses.Field, tp: Any, optional: bool, v: Any) -> Any:
    """``v`` validated and converted to the option's type, or OptionError."""
    if v is None and optional:
        return None
    m = f.metadata
    bad = OptionError(f.name, f"expected {_range_text(f, tp, optional)}, got {shown(v)}")
    if tp is bool:
        if not isinstance(v, bool):
            raise bad
        return v
    if tp is dict:
        if m.get("allowed") is not None:
            return m["allowed"].check(f.name, v)
        if not isinstance(v, dict) or not all(isinstance(k, str) for k in v):
            raise bad
        return copy.deepcopy(v)
    if tp in (int, float):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise bad
        if tp is int:
            if isinstance(v, float) and not (math.isfinite(v) and v == int(v)):
                raise bad
            v = int(v)
        else:
            v = float(v)
            if not math.isfinite(v):
                raise bad
        (lo, lo_open), (hi, hi_open) = _limits(f, tp)
        if not ((v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)):
            raise bad
        return v
    if tp is str:
        if not isinstance(v, str) or (m.get("choices") and v not in m["choices"]):
            raise bad
        return v
    raise TypeError(f"option {f.name}: unsupported option type {tp!r}")  # a kit bug, not user input


@dataclass(frozen=True)
class SolverOptions:
    """Base of every solver's options; the fields are validated on construction."""

    def __post_init__(self) -> None:
        specs = self.specs()
        for f, tp, optional in specs:
            object.__setattr__(self, f.name, _check(f, tp, optional, getattr(self, f.name)))
        for f, _, _ in specs:
            other = f.metadata.get("at_most")
            if other is None:
                continue
            lo, hi = getattr(self, f.name), getattr(self, other)
            if lo is not None and hi is not None and lo > hi:
                raise OptionError(f.name, f"expected at most {other} ({hi:g}), got {lo:g} "
                                          f"(a {f.name} above {other} describes nothing)")

    @classmethod
    def relations(cls) -> list[tuple[str, str]]:
        """(lower, upper) option pairs declared with ``at_most``: lower <= upper is required."""
        return [(f.name, f.metadata["at_most"]) for f in dataclasses.fields(cls) if f.metadata.get("at_most")]

    @classmethod
    def specs(cls) -> list[tuple[dataclasses.Field, Any, bool]]:
        """(field, type, None allowed) of every option, in declaration order."""
        hints = typing.get_type_hints(cls)
        out = []
        for f in dataclasses.fields(cls):
            tp, optional = _base_type(hints[f.name])
            out.append((f, tp, optional))
        return out

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def build(cls, values: dict[str, Any]) -> SolverOptions:
        """Options from a dict; an unknown name raises :class:`OptionError`."""
        known = cls.names()
        for k in values:
            if k not in known:
                raise OptionError.unknown(k, known)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Every option by name (JSON-able; a state file or preset rebuilds the same options)."""
        return {f.name: copy.deepcopy(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def parse(cls, key: str, text: str) -> Any:
        """The value of option ``key`` from command-line text (``-o key=text``), checked."""
        spec = {f.name: (f, tp, opt) for f, tp, opt in cls.specs()}
        if key not in spec:
            raise OptionError.unknown(key, cls.names())
        f, tp, optional = spec[key]
        t = text.strip()
        if optional and t.lower() in ("none", "null"):
            return None
        if tp is bool and t.lower() in ("true", "false"):
            value: Any = t.lower() == "true"
        elif tp in (int, float, dict):
            from ..config import DuplicateKeyError, json_loads

            try:
                value = json_loads(t)  # a key given twice is refused, not the last one kept
            except DuplicateKeyError as exc:
                raise OptionError(key, str(exc)) from None
            except (ValueError, RecursionError):  # not JSON, an integer past 4300 digits, nested too deeply
                raise OptionError(key, f"expected {_range_text(f, tp, optional)}, got {shown(t)}") from None
        else:
            value = t
        return _check(f, tp, optional, value)

    @classmethod
    def describe(cls) -> list[tuple[str, str, str, str]]:
        """(name, default, expected, doc) of every option."""
        rows = []
        for f, tp, optional in cls.specs():
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            rows.append((f.name, json.dumps(default), _range_text(f, tp, optional), f.metadata.get("doc", "")))
        return rows


def options_text(options_cls: type[SolverOptions]) -> str:
    """The options of one solver as plain text lines (``rasec-opt solvers``)."""
    rows = options_cls.describe()
    if not rows:
        return "  (no options)\n"
    w = max(len(f"{n} = {d}") for n, d, _, _ in rows)
    return "".join(f"  {f'{n} = {d}':<{w}}  {e}: {doc}\n" for n, d, e, doc in rows)


def options_markdown(options_cls: type[SolverOptions]) -> str:
    """The options of one solver as a Markdown table (docs/solvers.md)."""
    rows = options_cls.describe()
    if not rows:
        return "No options.\n"
    lines = ["| option | default | expected | meaning |", "|---|---|---|---|"]
    lines += [f"| `{n}` | `{d}` | {e} | {doc.replace('|', chr(92) + '|')} |" for n, d, e, doc in rows]
    return "\n".join(lines) + "\n"


def theta_option(default: float = 0.5) -> Any:
    """θ of Eq. 6: the weight of the boundary term |μ − h| against exploration σ."""
    return option(default, "θ: weight of the boundary term |μ − h| against exploration σ", ge=0, le=1)


@dataclass(frozen=True)
class ThetaOptions(SolverOptions):
    """θ of Eq. 6 alone."""

    theta: float = theta_option()


@dataclass(frozen=True)
class EnergyOptions(SolverOptions):
    """The energy penalties of Eq. 6 (off by default)."""

    K_d: float = option(0.0, "travel penalty: weight of Φ3 (Eq. 6)", ge=0)
    K_beta: float = option(0.0, "base-rotation penalty: weight of Φ4 (Eq. 6)", ge=0)

