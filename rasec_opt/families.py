"""Which solver family each shipped preset belongs to, and the robot model it runs on.

The README's summary table shows the best preset of each family, and the curves
figure draws one panel per family, so a reader compares a handful of lines at a
time instead of every preset at once. A preset the table does not name (a user's
own) falls in the family of the longest shipped name it starts with
(``grid_exact_fast`` -> the grid family), else in :data:`OTHER`.
"""

from __future__ import annotations

from functools import lru_cache

__all__ = ["FAMILIES", "OTHER", "family_of", "group_by_family", "is_ur5", "robot_of"]

#: family -> its shipped presets, in the order the table and the figures show them
FAMILIES: dict[str, tuple[str, ...]] = {
    "the paper's method (penalty form, Eq. 6)": ("rasec",),
    "acquisition baselines": ("ras", "random", "unc", "evr", "ei", "ils-ucb", "lse"),
    "hard limits on the grid (Eq. 1)": ("grid_exact", "grid_exact_hybrid", "grid_exact_ur5"),
    "hard limits over the UR5 joints": ("casadi_joint",),
    "region models": ("edge", "boundary", "bands", "bands_energy", "lattice", "lattice_energy"),
    "routed exploration under limits and budgets": ("route", "route_ur5"),
}

#: the family of a preset no shipped name matches
OTHER = "other presets"

_MEMBER = {p: fam for fam, ps in FAMILIES.items() for p in ps}


def family_of(preset: str) -> str:
    """The family of a preset name (see the module's rule for names not shipped)."""
    if preset in _MEMBER:
        return _MEMBER[preset]
    stems = [p for p in _MEMBER if preset.startswith(p)]
    return _MEMBER[max(stems, key=len)] if stems else OTHER


def group_by_family(presets: list[str]) -> dict[str, list[str]]:
    """``presets`` grouped by family: families in :data:`FAMILIES` order, :data:`OTHER` last;
    inside a family, the order given."""
    order = [*FAMILIES, OTHER]
    out: dict[str, list[str]] = {}
    for p in presets:
        out.setdefault(family_of(p), []).append(p)
    return {f: out[f] for f in order if f in out}


@lru_cache(maxsize=256)
def robot_of(preset: str) -> str:
    """The robot model a preset runs on: its file's ``[problem] robot``, else the default model
    (also for a name no preset file holds)."""
    from .presets import PresetError, load_preset
    from .robots import default_robot

    try:
        return load_preset(preset).problem.get("robot", default_robot())
    except PresetError:
        return default_robot()


def is_ur5(preset: str) -> bool:
    """True when a preset runs on a robot other than the default one (the UR5: its rotation is
    the shoulder-pan joint's, not the planar base bearing's)."""
    from .robots import default_robot

    return robot_of(preset) != default_robot()
